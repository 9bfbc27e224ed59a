//! `raig tune`: bad specs are refused naming the key; tuning never ends worse than it started
//! on the data it optimises, and gives the same result whatever the thread count.

mod common;

use raig_bench::tune::{Objective, TuneSpec, Tuning};
use raig_core::Seconds;
use raig_core::config::{FilterConfig, from_toml_str};
use raig_sim::{SimConfig, Simulator};

fn spec_error(text: &str) -> String {
    TuneSpec::from_toml(text, "t.toml").unwrap_err().to_string()
}

#[test]
fn bad_specs_are_refused_naming_the_key() {
    let unknown = spec_error("[parameters]\n\"motion.peek\" = [1.0, 10.0]\n");
    assert!(unknown.contains("parameters.motion.peek"), "{unknown}");
    let empty = spec_error("[parameters]\n\"motion.peak\" = [5.0, 5.0]\n");
    assert!(
        empty.contains("parameters.motion.peak") && empty.contains("low < high"),
        "{empty}"
    );
    let outside = spec_error("[parameters]\n\"motion.peak\" = [-1.0, 10.0]\n");
    assert!(
        outside.contains("parameters.motion.peak") && outside.contains("expected a positive"),
        "{outside}"
    );
    let key = spec_error("objective = \"likelihood\"\nsegmnt = \"1min\"\n");
    assert!(key.contains("t.toml") && key.contains("line 2"), "{key}");
    let objective = spec_error("objective = \"best\"\n");
    assert!(objective.contains("likelihood"), "{objective}");
    let kalman = spec_error(
        "[filter]\ntype = \"kalman\"\n[parameters]\n\"q_rate_dps2_per_s\" = [0.01, 1e5]\n",
    );
    assert!(
        kalman.contains("objective") && kalman.contains("heading"),
        "{kalman}"
    );
    let student = spec_error("[filter]\ntype = \"hmm\"\nnoise = { type = \"student-t\" }\n");
    assert!(
        student.contains("evidence") && student.contains("Gaussian"),
        "{student}"
    );
}

/// A short simulated servo recording of `n` gyros.
fn servo(n: usize, seconds: f64, seed: u64) -> raig_core::Recording {
    let config = SimConfig::preset("paper-servo").unwrap().with_overrides(
        Some(Seconds(seconds)),
        Some(seed),
        Some(n),
    );
    Simulator::new(config).unwrap().into_recording().unwrap()
}

fn small_spec(objective: Objective) -> TuneSpec {
    TuneSpec {
        objective,
        segment: Seconds(60.0),
        warmup: Seconds(10.0),
        max_iterations: 6,
        parameters: [
            ("motion.peak".to_string(), [1.0, 1000.0]),
            ("bias.smoothing_s".to_string(), [0.5, 60.0]),
        ]
        .into(),
        ..TuneSpec::default()
    }
}

/// On the segments it optimises, the tuned config is never worse than the given one (the
/// given point is a vertex of the first simplex); the report and the tuned config are the
/// same on 1 and 2 threads; the tuned TOML loads as a filter config without the scoring.
#[test]
fn tuning_never_ends_worse_and_does_not_depend_on_the_thread_count() {
    let recording = servo(4, 330.0, 5);
    for objective in [Objective::Likelihood, Objective::Heading] {
        let spec = small_spec(objective);
        spec.validate("spec").unwrap();
        let run = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| {
                    let tuning = Tuning::new(&recording, &spec, "spec", None).unwrap();
                    let (report, config) = tuning.run().unwrap();
                    (report, toml::to_string(&config).unwrap())
                })
        };
        let (report, text) = run(1);
        println!("{objective:?}: {report:?}");
        assert_eq!(report.segments, [2, 2]);
        assert!(
            report.train_after <= report.train_before,
            "{objective:?}: {} -> {}",
            report.train_after,
            report.train_before
        );
        assert!(report.held_out_after.is_finite() && report.held_out_before.is_finite());
        assert_eq!(run(2), (report.clone(), text.clone()));
        let loaded: Box<dyn FilterConfig> = from_toml_str(&text, "tuned").unwrap();
        assert!(!text.contains("evidence"), "{text}");
        let peak = report
            .parameters
            .iter()
            .find(|p| p.key == "motion.peak")
            .unwrap();
        assert!(text.contains(&format!("peak = {:?}", peak.tuned)), "{text}");
        loaded.validate().unwrap();
    }
}

#[test]
fn the_heading_objective_needs_truth_and_the_log_two_segments() {
    let recording = servo(2, 200.0, 6);
    let spec = small_spec(Objective::Likelihood);
    let short = Tuning::new(
        &recording,
        &TuneSpec {
            segment: Seconds(120.0),
            ..spec.clone()
        },
        "spec",
        None,
    )
    .err()
    .unwrap()
    .to_string();
    assert!(short.contains("at least 2"), "{short}");
    let mut truthless = raig_core::Recording::with_capacity(
        recording.gyro_names().to_vec(),
        recording.metadata().clone(),
        recording.len(),
    )
    .unwrap();
    for f in recording.frames() {
        truthless
            .push_frame(f.time_s, f.rates_dps, None, None)
            .unwrap();
    }
    let heading = Tuning::new(&truthless, &small_spec(Objective::Heading), "spec", None)
        .err()
        .unwrap()
        .to_string();
    assert!(heading.contains("--truth-heading"), "{heading}");
}

/// The command end to end: a simulated log, a small spec, the surface of two parameters (PNG
/// and the report's grid), a tuned config that `raig filter` runs.
#[test]
fn raig_tune_writes_a_config_a_report_and_a_surface() {
    let dir = common::fresh_dir("tune-cli");
    let csv = dir.join("servo.csv");
    let p = |name: &str| dir.join(name).display().to_string();
    let (ok, _, err) = common::raig(&[
        "simulate",
        "--duration",
        "330s",
        "--gyros",
        "3",
        "--seed",
        "4",
        "-o",
        &p("servo.csv"),
    ]);
    assert!(ok, "{err}");
    std::fs::write(
        dir.join("spec.toml"),
        "segment = \"1min\"\nwarmup = \"10s\"\nmax_iterations = 3\n[parameters]\n\"motion.peak\" = [1.0, 1000.0]\n\"bias.smoothing_s\" = [0.5, 60.0]\n",
    )
    .unwrap();
    let (ok, out, err) = common::raig(&[
        "tune",
        &csv.display().to_string(),
        "--gyros",
        "g*",
        "--spec",
        &p("spec.toml"),
        "--surface",
        "motion.peak,bias.smoothing_s",
        "--surface-points",
        "3",
        "--surface-png",
        &p("surface.png"),
        "--report",
        &p("report.json"),
        "-o",
        &p("tuned.toml"),
    ]);
    assert!(ok, "{err}");
    assert!(out.contains("held out"), "{out}");
    let png = std::fs::read(dir.join("surface.png")).unwrap();
    assert_eq!(&png[..4], b"\x89PNG");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    let values = report["surface"]["values"].as_array().unwrap();
    assert_eq!(values.len(), 9);
    assert!(values.iter().all(|v| v.as_f64().unwrap().is_finite()));
    assert_eq!(report["surface"]["xs"][0].as_f64(), Some(1.0));
    assert_eq!(report["surface"]["xs"][2].as_f64(), Some(1000.0));
    let (ok, _, err) = common::raig(&[
        "filter",
        &csv.display().to_string(),
        "--gyros",
        "g*",
        "--config",
        &p("tuned.toml"),
        "-o",
        &p("out.csv"),
    ]);
    assert!(ok, "{err}");
}

/// The Kalman filter's process noises are tuned by the heading error (the likelihood is the
/// RAIG filter's): from the config `raig noise --kalman-config` writes, q_rate and the rate
/// random walk move inside their bounds, the training error does not grow, and the tuned
/// config runs.
#[test]
fn the_kalman_filter_is_tuned_by_the_heading_error() {
    let recording = servo(4, 330.0, 5);
    let spec = TuneSpec::from_toml(
        "objective = \"heading\"\nsegment = \"1min\"\nwarmup = \"10s\"\nmax_iterations = 6\n[filter]\ntype = \"kalman\"\nq_rate_dps2_per_s = 1000.0\n[filter.bias]\ntype = \"rate-random-walk\"\nrrw_deg_per_h_per_sqrt_h = 24.0\n[parameters]\n\"q_rate_dps2_per_s\" = [0.01, 100000.0]\n\"bias.rrw_deg_per_h_per_sqrt_h\" = [1.0, 10000.0]\n",
        "kalman.toml",
    )
    .unwrap();
    let (report, config) = Tuning::new(&recording, &spec, "kalman.toml", None)
        .unwrap()
        .run()
        .unwrap();
    assert!(report.train_after <= report.train_before, "{report:?}");
    for p in &report.parameters {
        assert!(p.low <= p.tuned && p.tuned <= p.high, "{p:?}");
    }
    let text = toml::to_string(&config).unwrap();
    assert!(text.starts_with("type = \"kalman\""), "{text}");
    let q = report
        .parameters
        .iter()
        .find(|p| p.key == "q_rate_dps2_per_s")
        .unwrap();
    assert!(
        text.contains(&format!("q_rate_dps2_per_s = {:?}", q.tuned)),
        "{text}"
    );
}

/// Still gyros whose noise is 0.1 deg/s over the 10-s calibration, 0.05 on the training
/// segments and 0.2 on the held-out ones (20-s segments after a 2-s warm-up, alternating):
/// the noise scale that fits training (about 0.5) is worse held out than the given 1. `raig
/// tune` says so, exits non-zero and writes no config, but the report; with `--force` it
/// writes the config and warns.
#[test]
fn a_config_worse_held_out_is_not_written_unless_forced() {
    let dir = common::fresh_dir("tune-worse");
    let mut state = 7u64;
    let mut uniform = move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((state >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    };
    let mut csv = String::from("t_s,g0,g1,g2\n");
    for k in 0..4750 {
        let t = k as f64 * 0.02;
        let sigma = if t < 10.0 {
            0.1
        } else if t < 12.0 || ((t - 12.0) / 20.0).floor() as i64 % 2 == 0 {
            0.05
        } else {
            0.2
        };
        csv.push_str(&format!("{t:.2}"));
        for _ in 0..3 {
            // Box-Muller.
            let (u, v) = (uniform(), uniform());
            let z = (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos();
            csv.push_str(&format!(",{:.6}", sigma * z));
        }
        csv.push('\n');
    }
    std::fs::write(dir.join("still.csv"), csv).unwrap();
    std::fs::write(
        dir.join("spec.toml"),
        "calibration = \"10s\"\nsegment = \"20s\"\nwarmup = \"2s\"\nmax_iterations = 20\n[parameters]\n\"noise.sigma_scale\" = [0.25, 4.0]\n",
    )
    .unwrap();
    let p = |name: &str| dir.join(name).display().to_string();
    let tune = |force: bool| {
        let mut args = vec![
            "tune".to_string(),
            p("still.csv"),
            "--gyros".into(),
            "g*".into(),
            "--spec".into(),
            p("spec.toml"),
            "--report".into(),
            p("report.json"),
            "-o".into(),
            p("tuned.toml"),
        ];
        if force {
            args.push("--force".into());
        }
        common::raig(&args)
    };
    let (ok, _, err) = tune(false);
    assert!(!ok, "{err}");
    assert!(
        err.contains("worse than the given one on the held-out segments")
            && err.contains("not written (--force writes it anyway)"),
        "{err}"
    );
    assert!(!dir.join("tuned.toml").exists());
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    let r = &report["report"];
    assert!(
        r["held_out_after"].as_f64() > r["held_out_before"].as_f64(),
        "{r}"
    );
    assert!(
        r["train_after"].as_f64() < r["train_before"].as_f64(),
        "{r}"
    );
    let (ok, _, err) = tune(true);
    assert!(ok, "{err}");
    assert!(err.contains("WARNING: the tuned config is worse"), "{err}");
    assert!(dir.join("tuned.toml").exists());
}

/// exp1's first move starts at about 24 s: the default spec's 30-s calibration is not
/// stationary, which is an error for `raig tune` (as it is a warning for `raig filter`).
#[test]
fn a_calibration_that_moves_is_an_error_for_tune() {
    let dir = common::fresh_dir("tune-moving-calibration");
    let out = dir.join("tuned.toml");
    let (ok, _, err) = common::raig(&[
        "tune",
        common::mimu(1).to_str().unwrap(),
        "--gyros",
        "imu*_gz",
        "--scale",
        "0.06097561",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(!ok);
    assert!(
        err.contains("does not look stationary") && err.contains("(30 s now)"),
        "{err}"
    );
    assert!(!out.exists());
}
