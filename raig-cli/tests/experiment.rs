//! Declarative experiments: bad files fail before any work with the key named, results are
//! byte-identical for a seed with one thread and with two, and the sensor identification
//! (`raig identify`) passes and fails as it should.

use std::path::{Path, PathBuf};

use raig_bench::experiment::Experiment;

mod common;
use common::fresh_dir as dir;

const SMALL: &str = r#"
name = "small"
title = "a small comparison"
baseline = "mean"

[data]
type = "simulator"
preset = "paper-servo"
duration = "20min"
seed = 3
n_gyros = 8

[protocol]
period = "2min"
runs = 6
n = [1, 4, 8]
calibration = "20s"
seed = 5

[[filters]]
label = "mean"
config = { type = "mean" }

[[filters]]
label = "raig"
config = { type = "hmm" }

[[filters]]
label = "kalman"
config = { type = "kalman", gain = "steady-state", correlation = { type = "empirical" } }

[[filters]]
label = "zupt"
config = { type = "zupt-mean" }

[[claims]]
kind = "reduction"
paper = "45%"
filter = "raig"
against = "mean"
n_min = 4
at_least = 0.3

[[claims]]
kind = "flattening"
paper = "flat"
filter = "mean"
from_n = 4
to_n = 8
max_improvement = 0.5
"#;

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

fn run_with_threads(
    file: &Path,
    out: &Path,
    threads: usize,
) -> raig_bench::experiment::ExperimentOutput {
    raig_filters::link_registered_configs();
    let experiment = Experiment::load(file, false, out).unwrap();
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(|| experiment.run())
        .unwrap()
}

#[test]
fn results_are_byte_identical_with_one_thread_and_two() {
    let d = dir("exp-determinism");
    let file = write(&d, "small.toml", SMALL);
    let one = run_with_threads(&file, &d.join("one"), 1);
    let two = run_with_threads(&file, &d.join("two"), 2);
    for name in ["results.csv", "summary.csv"] {
        let a = std::fs::read(d.join("one").join(name)).unwrap();
        let b = std::fs::read(d.join("two").join(name)).unwrap();
        assert!(!a.is_empty());
        assert_eq!(a, b, "{name} differs between 1 and 2 threads");
    }
    assert_eq!(one.summary, two.summary);
    // One row per (filter, n, run), a header, diagnostics columns.
    let results = std::fs::read_to_string(d.join("one/results.csv")).unwrap();
    let mut lines = results.lines();
    let header = lines.next().unwrap();
    assert!(
        header.starts_with(
            "filter,n,run,start_frame,start_s,gyros,heading_change_deg,heading_error_deg,signed_error_deg"
        )
    );
    assert!(header.contains("diag_steps"), "{header}");
    assert_eq!(lines.count(), 4 * 3 * 6);
    assert_eq!(one.summary.len(), 4 * 3);
    for row in &one.summary {
        assert_eq!(row.runs, 6);
        assert!(row.mean_abs_error_deg.is_finite() && row.mean_abs_error_deg >= 0.0);
        if row.filter == "mean" {
            assert_eq!(row.reduction_vs_baseline, 0.0);
        }
    }
    assert_eq!(one.claims.len(), 2);
    for name in ["summary.json", "REPORT.md", "small.png"] {
        assert!(d.join("one").join(name).is_file(), "{name} missing");
    }
    assert!(!d.join("one/results.partial.csv").exists());
    let report = std::fs::read_to_string(d.join("one/REPORT.md")).unwrap();
    assert!(report.contains("| raig | 4 | 6 |"), "{report}");
    assert!(report.contains("```toml"), "the config is in the report");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("one/summary.json")).unwrap())
            .unwrap();
    assert_eq!(json["summary"].as_array().unwrap().len(), 12);
}

#[test]
fn bad_experiments_fail_before_any_work_naming_the_key() {
    let d = dir("exp-errors");
    let cases: Vec<(String, &str)> = vec![
        (SMALL.replace("baseline = \"mean\"", "baseline = \"mean\"\nwobble = 1"), "wobble"),
        (
            SMALL.replace("config = { type = \"mean\" }", "config = { type = \"mean\", window = 3 }"),
            "window",
        ),
        (SMALL.replace("period = \"2min\"", "period = \"30min\""), "protocol"),
        (SMALL.replace("n = [1, 4, 8]", "n = [1, 4, 9]"), "protocol.n"),
        (SMALL.replace("n = [1, 4, 8]", "n = [0, 4]"), "protocol.n"),
        (SMALL.replace("runs = 6", "runs = 0"), "protocol.runs"),
        (SMALL.replace("baseline = \"mean\"", "baseline = \"median\""), "baseline"),
        (SMALL.replace("against = \"mean\"", "against = \"avg\""), "claims[0].against"),
        (SMALL.replace("label = \"zupt\"", "label = \"mean\""), "used twice"),
        (SMALL.replace("seed = 5", "seed = 5\nsampling = \"sometimes\""), "protocol.sampling"),
        (SMALL.replace("preset = \"paper-servo\"", "preset = \"paper-moon\""), "data.preset"),
        (SMALL.replace("to_n = 8", "to_n = 7"), "claims[1].to_n"),
        (
            SMALL.replace(
                "config = { type = \"hmm\" }",
                "config = { type = \"hmm\", motion = { type = \"learned\", path = \"nowhere.json\" } }",
            ),
            "motion.path",
        ),
        (
            SMALL.replace(
                "config = { type = \"hmm\" }",
                "config = { type = \"hmm\", noise = { type = \"gaussian\", sigma_dps = -1.0 } }",
            ),
            "sigma_dps",
        ),
        (
            SMALL.replace(
                "[data]\ntype = \"simulator\"",
                "[data]\ntype = \"recording\"\npath = \"missing.csv\"\ntruth_heading = \"h\"\n[unused]\ntype = \"simulator\"",
            ),
            "unused",
        ),
    ];
    let robot = |extra: &str| {
        SMALL.replace(
            "[data]\ntype = \"simulator\"\npreset = \"paper-servo\"\nduration = \"20min\"\nseed = 3\nn_gyros = 8",
            &format!("[data]\ntype = \"ground-robot\"\nduration = \"20min\"\nimus = 8\n{extra}"),
        )
    };
    let mut cases = cases;
    cases.extend([
        (robot("drive_wander_dps = -0.5"), "data.drive_wander_dps"),
        (
            robot("odometry_noise_dps = -0.5"),
            "data.odometry_noise_dps",
        ),
        (
            robot("encoder_counts_per_rev = 0"),
            "data.encoder_counts_per_rev",
        ),
        (
            robot("drive_wander_time_s = 0.0"),
            "data.drive_wander_time_s",
        ),
        (robot("set = { \"sensor.nope\" = 1.0 }"), "data.set"),
        (
            robot("set = { \"motion.hold_jitter_deg\" = 1.0 }"),
            "motion.hold_jitter_deg",
        ),
        (
            robot("set = { \"sensor.scale_factor_error_sd\" = -0.1 }"),
            "scale_factor_error_sd",
        ),
    ]);
    for (i, (text, needle)) in cases.iter().enumerate() {
        let file = write(&d, &format!("bad{i}.toml"), text);
        let err = Experiment::load(&file, false, &d.join("out"))
            .err()
            .unwrap_or_else(|| panic!("case {i} ({needle}) loaded"));
        let message = err.to_string();
        assert!(
            message.contains(&format!("bad{i}.toml")),
            "case {i}: {message}"
        );
        assert!(
            message.contains(needle),
            "case {i}: expected `{needle}` in: {message}"
        );
    }
    // A recording that does not exist is named.
    let text = SMALL.replace(
        "[data]\ntype = \"simulator\"\npreset = \"paper-servo\"\nduration = \"20min\"\nseed = 3\nn_gyros = 8",
        "[data]\ntype = \"recording\"\npath = \"missing.csv\"\ntruth_heading = \"truth_heading_deg\"",
    );
    let file = write(&d, "missing.toml", &text);
    let err = Experiment::load(&file, false, &d.join("out")).unwrap_err();
    assert!(err.to_string().contains("missing.csv"), "{err}");
    // Nothing was written.
    assert!(!d.join("out").exists());
}

#[test]
fn quick_overrides_apply() {
    let d = dir("exp-quick");
    let text = format!("{SMALL}\n[quick]\nruns = 2\nn = [4, 8]\nperiod = \"1min\"\n");
    let file = write(&d, "q.toml", &text);
    let e = Experiment::load(&file, true, &d.join("out")).unwrap();
    assert_eq!(e.file.protocol.runs, 2);
    assert_eq!(e.file.protocol.n, vec![4, 8]);
    assert_eq!(e.file.protocol.period.as_secs(), 60.0);
    let e = Experiment::load(&file, false, &d.join("out")).unwrap();
    assert_eq!(e.file.protocol.runs, 6);
    // A sweep's values too; a file without a sweep refuses them, naming the key.
    let text = format!(
        "{SWEEP}
[quick]
sweep_x = [1.0]
sweep_series = [0.0]
"
    );
    let file = write(&d, "sq.toml", &text);
    let e = Experiment::load(&file, true, &d.join("out")).unwrap();
    assert_eq!(e.sweep_points().len(), 1);
    assert_eq!(e.sweep_points()[0].x, 1.0);
    let text = format!(
        "{SMALL}
[quick]
sweep_x = [1.0]
"
    );
    let file = write(&d, "nq.toml", &text);
    let err = Experiment::load(&file, true, &d.join("out")).unwrap_err();
    assert!(err.to_string().contains("quick.sweep_x"), "{err}");
}

/// A 4-gyro recording at 128 Hz (exact binary time steps): `still_s` still (truth rate exactly
/// 0), then a turning platform; biases, noise and a truth heading (trapezoid of the truth rate).
fn turning_csv(path: &Path, still_s: f64, moving_s: f64, extra_frames: usize) {
    let dt = 1.0 / 128.0;
    let frames = ((still_s + moving_s) / dt) as usize + extra_frames;
    let biases = [0.3, -0.2, 0.05, 0.4];
    let mut text = String::from("t_s,g0,g1,g2,g3,truth_rate_dps,truth_heading_deg\n");
    let mut state = 0x2545_F491_4F6C_DD1D_u64;
    let mut noise = || {
        // xorshift64*, mapped to a roughly Gaussian sum of uniforms (deg/s).
        let mut sum = 0.0;
        for _ in 0..4 {
            state ^= state >> 12;
            state ^= state << 25;
            state ^= state >> 27;
            sum += (state.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64;
        }
        0.1 * (sum - 2.0)
    };
    let rate_at = |t: f64| {
        if t < still_s {
            0.0
        } else {
            40.0 * (0.7 * (t - still_s)).sin()
        }
    };
    let mut heading = 0.0;
    for k in 0..frames {
        let t = k as f64 * dt;
        let truth = rate_at(t);
        if k > 0 {
            heading += 0.5 * (rate_at(t - dt) + truth) * dt;
        }
        text.push_str(&format!("{t}"));
        for b in biases {
            text.push_str(&format!(",{}", truth + b + noise()));
        }
        text.push_str(&format!(",{truth},{heading}\n"));
    }
    std::fs::write(path, text).unwrap();
}

/// The last value of column `name` in the CSV at `path`, as written.
fn column_values(path: &Path, name: &str) -> Vec<(String, String)> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = header.iter().position(|h| *h == name).unwrap();
    lines
        .map(|l| {
            let fields: Vec<&str> = l.split(',').collect();
            (fields[0].to_string(), fields[col].to_string())
        })
        .collect()
}

#[test]
fn raig_filter_and_raig_experiment_give_bit_identical_headings_for_the_same_frames() {
    let d = dir("exp-identity");
    // The experiment's one sequential run takes frames 0..3840 to calibrate and 3840..11520 to
    // integrate; it needs one frame more in the file. `raig filter` gets exactly those frames.
    let (still_s, moving_s) = (30.0, 60.0);
    turning_csv(&d.join("rec.csv"), still_s, moving_s, 1);
    turning_csv(&d.join("run.csv"), still_s, moving_s, 0);
    let filters = [
        ("mean", "type = \"mean\""),
        ("hmm", "type = \"hmm\""),
        ("kalman", "type = \"kalman\""),
        ("zupt", "type = \"zupt-mean\""),
    ];
    for sampling in ["instantaneous", "interval-mean"] {
        let mut toml = format!(
            r#"
name = "identity"
[data]
type = "recording"
path = "rec.csv"
gyros = ["g*"]
truth_rate = "truth_rate_dps"
truth_heading = "truth_heading_deg"
[protocol]
period = "{moving_s}s"
calibration = "{still_s}s"
runs = 1
n = [4]
segments = "sequential"
gyro_subsets = "first"
sampling = "{sampling}"
"#
        );
        for (label, config) in filters {
            toml.push_str(&format!(
                "[[filters]]\nlabel = \"{label}\"\n[filters.config]\n{config}\n"
            ));
        }
        let file = write(&d, "identity.toml", &toml);
        let out = d.join(format!("out-{sampling}"));
        run_with_threads(&file, &out, 2);
        let results = std::fs::read_to_string(out.join("results.csv")).unwrap();
        let header: Vec<&str> = results.lines().next().unwrap().split(',').collect();
        let change_col = header
            .iter()
            .position(|h| *h == "heading_change_deg")
            .unwrap();
        for (label, config) in filters {
            let config_path = write(&d, &format!("{label}.toml"), config);
            let output = d.join(format!("{label}-{sampling}.csv"));
            let status = std::process::Command::new(env!("CARGO_BIN_EXE_raig"))
                .arg("filter")
                .arg(d.join("run.csv"))
                .args(["--gyros", "g*", "--truth-rate", "truth_rate_dps"])
                .args(["--truth-heading", "truth_heading_deg", "--config"])
                .arg(&config_path)
                .args([
                    "--calibration",
                    &format!("{still_s}s"),
                    "--after-calibration",
                ])
                .args(["--sampling", sampling, "-o"])
                .arg(&output)
                .output()
                .unwrap();
            assert!(
                status.status.success(),
                "{}",
                String::from_utf8_lossy(&status.stderr)
            );
            let headings = column_values(&output, "heading_deg");
            assert_eq!(headings.len(), (moving_s * 128.0) as usize, "{label}");
            assert_eq!(
                headings[0].0.parse::<f64>().unwrap(),
                still_s,
                "the first fused frame"
            );
            let from_filter: f64 = headings.last().unwrap().1.parse().unwrap();
            let row = results
                .lines()
                .find(|l| l.starts_with(&format!("{label},")))
                .unwrap();
            let from_experiment: f64 = row.split(',').nth(change_col).unwrap().parse().unwrap();
            assert!(from_filter.abs() > 1.0, "{label}: the platform turned");
            assert_eq!(
                from_filter.to_bits(),
                from_experiment.to_bits(),
                "{label} ({sampling}): raig filter {from_filter} deg, raig experiment {from_experiment} deg"
            );
        }
    }
}

/// Run `raig`: (success, stderr).
fn raig(args: &[&std::ffi::OsStr]) -> (bool, String) {
    let (ok, _, stderr) = common::raig(args);
    (ok, stderr)
}

#[test]
fn three_shards_merged_write_the_same_bytes_as_one_run() {
    let d = dir("exp-shards");
    let text = SMALL
        .replace("runs = 6", "runs = 4")
        .replace("n = [1, 4, 8]", "n = [1, 4]")
        .replace("to_n = 8", "to_n = 4")
        .replace("from_n = 4", "from_n = 1");
    let file = write(&d, "small.toml", &text);
    let os = |s: &str| std::ffi::OsString::from(s);
    let (ok, err) = raig(&[
        os("experiment").as_os_str(),
        file.as_os_str(),
        os("-o").as_os_str(),
        d.join("whole").as_os_str(),
    ]);
    assert!(ok, "{err}");
    let mut shards = Vec::new();
    for k in 1..=3 {
        let out = d.join(format!("shard{k}"));
        let (ok, err) = raig(&[
            os("experiment").as_os_str(),
            file.as_os_str(),
            os("--shard").as_os_str(),
            os(&format!("{k}/3")).as_os_str(),
            os("-o").as_os_str(),
            out.as_os_str(),
        ]);
        assert!(ok, "{err}");
        assert!(out.join("shard.json").is_file());
        shards.push(out);
    }
    // 2 gyro counts x 4 runs = 8 cases, dealt 3, 3, 2 to the shards, 4 filters each.
    let rows = |dir: &Path| {
        std::fs::read_to_string(dir.join("results.csv"))
            .unwrap()
            .lines()
            .count()
            - 1
    };
    assert_eq!(
        shards.iter().map(|s| rows(s)).collect::<Vec<_>>(),
        [12, 12, 8]
    );
    // Merge in a shuffled order.
    let mut args = vec![os("experiment"), os("merge")];
    for k in [2, 3, 1] {
        args.push(shards[k - 1].clone().into_os_string());
    }
    args.extend([os("-o"), d.join("merged").into_os_string()]);
    let refs: Vec<&std::ffi::OsStr> = args.iter().map(|a| a.as_os_str()).collect();
    let (ok, err) = raig(&refs);
    assert!(ok, "{err}");
    for name in [
        "results.csv",
        "summary.csv",
        "summary.json",
        "REPORT.md",
        "small.png",
    ] {
        let a = std::fs::read(d.join("whole").join(name)).unwrap();
        let b = std::fs::read(d.join("merged").join(name)).unwrap();
        assert!(!a.is_empty(), "{name}");
        assert!(
            a == b,
            "{name} differs between the run and the merged shards"
        );
    }

    // Bad shard specs.
    for spec in ["0/3", "4/3", "a/b", "3", "1/0"] {
        let (ok, err) = raig(&[
            os("experiment").as_os_str(),
            file.as_os_str(),
            os("--shard").as_os_str(),
            os(spec).as_os_str(),
            os("-o").as_os_str(),
            d.join("bad").as_os_str(),
        ]);
        assert!(!ok, "--shard {spec} was accepted");
        assert!(
            err.contains(&format!("shard `{spec}`")) && err.contains("expected K/N"),
            "{spec}: {err}"
        );
    }
    // Shards of different experiments, a shard twice, a missing shard.
    let other = write(&d, "other.toml", &text.replace("seed = 5", "seed = 6"));
    let (ok, err) = raig(&[
        os("experiment").as_os_str(),
        other.as_os_str(),
        os("--shard").as_os_str(),
        os("1/3").as_os_str(),
        os("-o").as_os_str(),
        d.join("other1").as_os_str(),
    ]);
    assert!(ok, "{err}");
    let merge = |dirs: &[PathBuf]| {
        let mut args = vec![os("experiment"), os("merge")];
        args.extend(dirs.iter().map(|p| p.clone().into_os_string()));
        args.extend([os("-o"), d.join("bad-merge").into_os_string()]);
        let refs: Vec<&std::ffi::OsStr> = args.iter().map(|a| a.as_os_str()).collect();
        raig(&refs)
    };
    let (ok, err) = merge(&[d.join("other1"), shards[1].clone(), shards[2].clone()]);
    assert!(
        !ok && err.contains("shard of a different experiment"),
        "{err}"
    );
    let (ok, err) = merge(&[shards[0].clone(), shards[0].clone(), shards[2].clone()]);
    assert!(!ok && err.contains("given twice"), "{err}");
    let (ok, err) = merge(&[shards[0].clone(), shards[2].clone()]);
    assert!(!ok && err.contains("missing shard(s) 2/3"), "{err}");
    let (ok, err) = merge(std::slice::from_ref(&d));
    assert!(!ok && err.contains("shard.json"), "{err}");
}

/// The static analyses' claims live in `experiments/paper/static.toml`: all seven load and
/// validate, and a claim on an unknown quantity or without a condition is refused by key.
#[test]
fn the_static_claims_are_data_and_are_validated_on_load() {
    let repo = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let file = repo.join("experiments/paper/static.toml");
    let spec = raig_bench::reproduce::load_static(&file, false).unwrap();
    let figures: Vec<&str> = spec.claims.iter().map(|c| c.figure.as_str()).collect();
    assert_eq!(
        figures,
        [
            "Fig. 2", "Fig. 4", "Fig. 5", "Fig. 5", "Fig. 5", "Fig. 6", "Fig. 6"
        ]
    );
    let text = std::fs::read_to_string(&file).unwrap();
    let d = dir("static-claims");
    for (bad, needle) in [
        (
            text.replace(
                "quantity = \"tau_at_minimum_s\", min",
                "quantity = \"tau_min_s\", min",
            ),
            "claims[4].checks[0].quantity: unknown quantity `tau_min_s`",
        ),
        (
            text.replace(
                "checks = [{ quantity = \"arw_worst_deviation\", max = 0.10 }]",
                "checks = [{ quantity = \"arw_worst_deviation\" }]",
            ),
            "claims[5].checks[0]: expected a condition",
        ),
        (
            text.replace("figure = \"Fig. 2\"", "figure = \"Fig. 3\""),
            "claims[0].figure: unknown figure `Fig. 3`",
        ),
        (
            text.replace(
                "raig = \"slope {bias_spread_slope:.2}\"",
                "raig = \"slope {slope}\"",
            ),
            "claims[0].raig",
        ),
        (
            text.replace("bootstrap_draws = 200", "bootstrap_draws = 5"),
            "bootstrap_draws: expected at least 20",
        ),
    ] {
        assert_ne!(bad, text, "{needle}: the replacement did not apply");
        let path = write(&d, "static.toml", &bad);
        let err = raig_bench::reproduce::load_static(&path, false).unwrap_err();
        assert!(err.to_string().contains(needle), "{needle}: {err}");
    }
}

/// SMALL with a `[[tune]]` of the RAIG filter on separate data and a filter that runs it.
fn small_tuned() -> String {
    SMALL.replace(
        "[[filters]]\nlabel = \"mean\"",
        r#"[[tune]]
output = "raig-tuned.toml"
spec = { segment = "1min", warmup = "10s", max_iterations = 4, parameters = { "motion.peak" = [1.0, 1000.0], "bias.smoothing_s" = [0.5, 60.0] } }
[tune.data]
type = "simulator"
preset = "paper-servo"
duration = "6min"
seed = 11
n_gyros = 4

[[filters]]
label = "raig tuned"
tuned = "raig-tuned.toml"

[[filters]]
label = "mean""#,
    )
}

/// Two experiments sharing a `TuneCache` (as `raig reproduce` shares one between Figs. 8 and 9)
/// tune an identical `[[tune]]` step once, and write what an experiment tuning on its own
/// writes; a step that differs in its spec is tuned again.
#[test]
fn experiments_sharing_a_tune_cache_tune_an_identical_step_once() {
    let d = dir("exp-tune-cache");
    let file = write(&d, "tuned.toml", &small_tuned());
    let cache = raig_bench::experiment::TuneCache::default();
    for out in ["a", "b"] {
        let mut experiment = Experiment::load(&file, false, &d.join(out)).unwrap();
        experiment.share_tuning(&cache);
        experiment.run().unwrap();
        assert_eq!(cache.len(), 1, "after {out}");
    }
    Experiment::load(&file, false, &d.join("alone"))
        .unwrap()
        .run()
        .unwrap();
    let read = |out: &str, name: &str| std::fs::read_to_string(d.join(out).join(name)).unwrap();
    for name in ["raig-tuned.toml", "raig-tuned.report.json", "results.csv"] {
        assert_eq!(read("a", name), read("b", name), "{name}");
        assert_eq!(read("a", name), read("alone", name), "{name}");
    }
    let other = write(
        &d,
        "other.toml",
        &small_tuned().replace("max_iterations = 4", "max_iterations = 2"),
    );
    let mut experiment = Experiment::load(&other, false, &d.join("other")).unwrap();
    experiment.share_tuning(&cache);
    experiment.run().unwrap();
    assert_eq!(cache.len(), 2);
    assert_ne!(
        read("other", "raig-tuned.report.json"),
        read("a", "raig-tuned.report.json")
    );
}

#[test]
fn a_tuned_filter_runs_what_raig_tune_chooses_on_its_own_data() {
    let d = dir("exp-tune");
    let file = write(&d, "tuned.toml", &small_tuned());
    let out = run_with_threads(&file, &d.join("out"), 2);
    // The tuning the experiment ran is `raig tune`'s, on the `[[tune]]` data.
    let config = raig_sim::SimConfig::preset("paper-servo")
        .unwrap()
        .with_overrides(Some(raig_core::Seconds(360.0)), Some(11), Some(4));
    let recording = raig_sim::Simulator::new(config)
        .unwrap()
        .into_recording()
        .unwrap();
    let spec = raig_bench::tune::TuneSpec::from_toml(
        "segment = \"1min\"\nwarmup = \"10s\"\nmax_iterations = 4\n[parameters]\n\"motion.peak\" = [1.0, 1000.0]\n\"bias.smoothing_s\" = [0.5, 60.0]\n",
        "spec",
    )
    .unwrap();
    let (report, tuned) = raig_bench::tune::Tuning::new(&recording, &spec, "spec", None)
        .unwrap()
        .run()
        .unwrap();
    let written = std::fs::read_to_string(d.join("out/raig-tuned.toml")).unwrap();
    assert_eq!(written, toml::to_string(&tuned).unwrap());
    assert_eq!(out.tuned.len(), 1);
    assert_eq!(out.tuned[0].label, "raig tuned");
    assert_eq!(out.tuned[0].report, report);
    assert!(report.train_after <= report.train_before, "{report:?}");
    // It is compared like any filter: rows at every n, a line in the report.
    let rows: Vec<_> = out
        .summary
        .iter()
        .filter(|r| r.filter == "raig tuned")
        .collect();
    assert_eq!(rows.len(), 3);
    assert!(
        rows.iter()
            .all(|r| r.runs == 6 && r.mean_abs_error_deg.is_finite())
    );
    let md = std::fs::read_to_string(d.join("out/REPORT.md")).unwrap();
    assert!(
        md.contains("`raig tuned` runs `raig-tuned.toml`") && md.contains("motion.peak 10 ->"),
        "{md}"
    );
    // Refused on load, naming the key: both a config and `tuned`, an unknown output, a bad
    // spec key, an output that is not a plain .toml name.
    let cases = [
        (
            small_tuned().replace(
                "tuned = \"raig-tuned.toml\"",
                "tuned = \"raig-tuned.toml\"\nconfig = { type = \"mean\" }",
            ),
            "exactly one of `config`",
        ),
        (
            small_tuned().replace("tuned = \"raig-tuned.toml\"", "tuned = \"other.toml\""),
            "filters[0] (`raig tuned`).tuned",
        ),
        (
            small_tuned().replace("max_iterations = 4", "max_iterations = 4, segmnt = 1"),
            "tune[0].spec",
        ),
        (
            small_tuned().replace(
                "\"motion.peak\" = [1.0, 1000.0]",
                "\"motion.peak\" = [5.0, 1.0]",
            ),
            "parameters.motion.peak",
        ),
        (
            small_tuned().replace("output = \"raig-tuned.toml\"", "output = \"a/b.toml\""),
            "tune[0].output",
        ),
    ];
    for (i, (text, needle)) in cases.iter().enumerate() {
        let file = write(&d, &format!("bad{i}.toml"), text);
        let err = Experiment::load(&file, false, &d.join("bad"))
            .err()
            .unwrap_or_else(|| panic!("case {i} ({needle}) loaded"));
        assert!(err.to_string().contains(needle), "case {i}: {err}");
    }
}

/// Every experiment file the repository ships loads and validates (its data, filters, claims
/// and `[[tune]]` specs), so a README command that runs one does not fail on its first line.
#[test]
fn the_shipped_experiment_files_load() {
    raig_filters::link_registered_configs();
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../experiments");
    let d = dir("exp-shipped");
    for name in [
        "paper/fig8.toml",
        "paper/fig9.toml",
        "smoothing/smoothing.toml",
        "smoothing/no-scale-factor.toml",
        "paper/sensitivity.toml",
        "robot/inputs.toml",
        "robot/inputs-uncalibrated.toml",
    ] {
        let experiment = Experiment::load(&root.join(name), false, &d.join("out"))
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(!experiment.filters.is_empty(), "{name}");
    }
}

const SWEEP: &str = r#"
name = "sweep"
baseline = "mean"

[data]
type = "simulator"
preset = "paper-servo"
duration = "12min"
seed = 3
n_gyros = 4

[protocol]
period = "3min"
runs = 4
n = [4]
calibration = "20s"
seed = 5

[[filters]]
label = "mean"
config = { type = "mean" }

[[filters]]
label = "zupt"
config = { type = "zupt-mean" }

[sweep.x]
label = "stop (s)"
keys = ["motion.dwell_min_s", "motion.dwell_max_s"]
values = [0.0, 3.0]

[sweep.series]
label = "jitter (deg)"
keys = ["motion.hold_jitter_deg"]
values = [0.0, 0.01]

[[sweep.marks]]
label = "paper"
reduction = 0.45
"#;

/// A sweep point is the experiment with the point's keys set by hand (`data.set`): the same
/// errors, and the sweep's reduction and interval are the paired ones of those runs.
#[test]
fn a_sweep_point_is_the_experiment_with_its_keys_set() {
    raig_filters::link_registered_configs();
    let d = dir("exp-sweep");
    let file = write(&d, "sweep.toml", SWEEP);
    let experiment = Experiment::load(&file, false, &d.join("out")).unwrap();
    assert_eq!(experiment.sweep_points().len(), 4);
    let output = experiment.run_sweep().unwrap();
    assert_eq!(
        output.rows.len(),
        4,
        "one row per point for the one non-baseline filter"
    );
    for name in [
        "sweep.csv",
        "sweep.json",
        "REPORT.md",
        "sweep-n4-1.png",
        "sweep-n4-2.png",
    ] {
        assert!(d.join("out").join(name).is_file(), "{name} missing");
    }
    let csv = std::fs::read_to_string(d.join("out/sweep.csv")).unwrap();
    assert!(
        csv.starts_with("series_value,x_value,filter,n,runs,mean_abs_error_deg"),
        "{csv}"
    );
    assert_eq!(csv.lines().count(), 5);
    // The point (jitter 0.01, stop 3 s) by hand.
    let by_hand = SWEEP
        .split("[sweep.x]")
        .next()
        .unwrap()
        .replace(
            "n_gyros = 4\n",
            "n_gyros = 4\nset = { \"motion.dwell_min_s\" = 3.0, \"motion.dwell_max_s\" = 3.0, \"motion.hold_jitter_deg\" = 0.01 }\n",
        );
    let hand_file = write(&d, "hand.toml", &by_hand);
    let hand = run_with_threads(&hand_file, &d.join("hand"), 2);
    let row = output
        .rows
        .iter()
        .find(|r| r.x_value == 3.0 && r.series_value == 0.01)
        .unwrap();
    let zupt = hand.summary.iter().find(|r| r.filter == "zupt").unwrap();
    let mean = hand.summary.iter().find(|r| r.filter == "mean").unwrap();
    assert_eq!(row.mean_abs_error_deg, zupt.mean_abs_error_deg);
    assert_eq!(row.baseline_mean_abs_error_deg, mean.mean_abs_error_deg);
    assert!((row.reduction - zupt.reduction_vs_baseline).abs() < 1e-12);
    assert!(row.reduction_low <= row.reduction && row.reduction <= row.reduction_high);
    assert_eq!(row.runs, 4);
    // The same point's results file is the hand-made run's, byte for byte.
    assert_eq!(
        std::fs::read(d.join("out/points/03/results.csv")).unwrap(),
        std::fs::read(d.join("hand/results.csv")).unwrap()
    );
    let report = std::fs::read_to_string(d.join("out/REPORT.md")).unwrap();
    assert!(report.contains("| jitter (deg) | stop (s) |"), "{report}");
}

#[test]
fn bad_sweeps_fail_on_load_naming_the_key_and_point() {
    raig_filters::link_registered_configs();
    let d = dir("exp-sweep-errors");
    let cases: Vec<(String, &[&str])> = vec![
        (
            SWEEP.replace("\"motion.hold_jitter_deg\"]", "\"motion.hold_jiter_deg\"]"),
            &["sweep: at the point", "motion.hold_jiter_deg"],
        ),
        (
            SWEEP.replace("values = [0.0, 0.01]", "values = [0.0, -0.01]"),
            &["motion.hold_jitter_deg = -0.01", "hold_jitter_deg"],
        ),
        (SWEEP.replace("values = [0.0, 3.0]", "values = []"), &["sweep.x.values"]),
        (
            SWEEP.replace("keys = [\"motion.hold_jitter_deg\"]", "keys = []"),
            &["sweep.series.keys"],
        ),
        (
            SWEEP.replace("keys = [\"motion.hold_jitter_deg\"]", "keys = [\"motion.dwell_min_s\"]"),
            &["sweep.series.keys", "swept by sweep.x"],
        ),
        (
            SWEEP.replace("[[sweep.marks]]", "[[claims]]\nkind = \"reduction\"\npaper = \"p\"\nfilter = \"zupt\"\nagainst = \"mean\"\nat_least = 0.3\n\n[[sweep.marks]]"),
            &["sweep:", "claims"],
        ),
        (
            SWEEP.replace("n_gyros = 4\n", "n_gyros = 4\nset = { \"motion.nope\" = 1.0 }\n"),
            &["data.set", "nope"],
        ),
        (SWEEP.replace("reduction = 0.45", "reduction = nan"), &["sweep.marks[0].reduction"]),
    ];
    for (i, (text, needles)) in cases.iter().enumerate() {
        let file = write(&d, &format!("bad{i}.toml"), text);
        let err = Experiment::load(&file, false, &d.join("out"))
            .err()
            .unwrap_or_else(|| panic!("case {i} ({needles:?}) loaded"));
        let message = err.to_string();
        for needle in *needles {
            assert!(
                message.contains(needle),
                "case {i}: expected `{needle}` in: {message}"
            );
        }
    }
    assert!(!d.join("out").exists());
}

/// The default parameters of every named filter (the RAIG filter's and the baselines', which
/// the reproduction runs) as TOML, against `tests/golden/default-configs.toml`: a change to a
/// default shows here. `RAIG_UPDATE_GOLDEN=1` rewrites the file.
#[test]
fn the_filters_default_parameters_are_the_golden_ones() {
    raig_filters::link_registered_configs();
    let mut text = String::new();
    for f in raig_fuse::registry::FILTERS {
        let config = (f.config)();
        text.push_str(&format!(
            "# {}\n{}\n",
            f.name,
            raig_core::config::to_toml_string(&config).unwrap()
        ));
    }
    let golden = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden/default-configs.toml");
    if std::env::var_os("RAIG_UPDATE_GOLDEN").is_some() {
        std::fs::write(&golden, &text).unwrap();
    }
    let expected = std::fs::read_to_string(&golden).unwrap();
    assert!(text.contains("# hmm\n") && text.contains("# mean\n"));
    assert_eq!(text, expected, "a filter's defaults changed");
}

/// `raig identify --quick` prints every sensor target beside the paper's value and passes on
/// the paper's files; a target moved out of reach (Fig. 5's ARW asked to be 0.5 deg/sqrt(h))
/// makes it exit non-zero, naming that target.
#[test]
fn identify_prints_each_target_and_fails_when_one_is_out_of_tolerance() {
    let repo = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let d = dir("identify");
    let files = ["static.toml", "fig8.toml", "fig9.toml"];
    let texts: Vec<String> = files
        .iter()
        .map(|f| std::fs::read_to_string(repo.join("experiments/paper").join(f)).unwrap())
        .collect();
    for (f, t) in files.iter().zip(&texts) {
        write(&d, f, t);
    }
    let run = |out: &str| {
        common::raig(&[
            "identify",
            "--quick",
            "--experiments",
            d.to_str().unwrap(),
            "--out",
            d.join(out).to_str().unwrap(),
        ])
    };
    let (ok, stdout, stderr) = run("good");
    assert!(ok, "{stdout}\n{stderr}");
    // Nine targets, each with the paper's value on the line after it.
    let targets = stdout.lines().filter(|l| l.starts_with("Fig. ")).count();
    assert_eq!(targets, 9, "{stdout}");
    assert_eq!(stdout.matches("\n        paper: ").count(), 9, "{stdout}");
    assert!(stdout.contains("paper: 0.23 deg/sqrt(h)"), "{stdout}");
    let report = std::fs::read_to_string(d.join("good/IDENTIFY.md")).unwrap();
    assert!(report.contains("`temperature.thermal_time_s`"), "{report}");

    let moved = texts[0].replace(
        "quantity = \"arw_deg_per_sqrt_h\", target = 0.23,",
        "quantity = \"arw_deg_per_sqrt_h\", target = 0.5,",
    );
    assert_ne!(moved, texts[0], "the replacement did not apply");
    write(&d, "static.toml", &moved);
    let (ok, stdout, stderr) = run("moved");
    assert!(!ok, "{stdout}");
    assert!(
        stderr.contains("1 sensor target(s) out of tolerance")
            && stderr.contains("Fig. 5 mean angle random walk"),
        "{stderr}"
    );
}
