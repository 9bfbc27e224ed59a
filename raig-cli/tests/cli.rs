//! End-to-end tests of the `raig` command and the library paths behind it, on the real
//! recordings in `shared/data` and on small generated files.

use std::path::Path;

use raig_core::{RateFilter, RateSampling, Recording};
use raig_filters::{Calibration, MeanFilter, run_filter};
use raig_io::{ColumnSelection, read_csv};

mod common;
use common::{adis, mimu, raig, static_holds, temp_dir};

fn read_columns(path: &Path, columns: &[&str]) -> Vec<Vec<f64>> {
    let selection = ColumnSelection {
        gyros: columns.iter().map(|c| c.to_string()).collect(),
        ..ColumnSelection::default()
    };
    let (rec, _) = read_csv(path, &selection).unwrap();
    (0..rec.n_gyros())
        .map(|i| rec.gyro_rates_dps(i).collect())
        .collect()
}

#[test]
fn info_describes_both_real_recordings() {
    let m = mimu(1);
    let (ok, stdout, stderr) = raig(&[
        "info",
        m.to_str().unwrap(),
        "--gyros",
        "imu*_gz",
        "--scale",
        "0.06097561",
    ]);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("rows         37439"), "{stdout}");
    assert!(stdout.contains("62.5000 Hz"), "{stdout}");
    assert!(stdout.contains("imu7_gz"), "{stdout}");

    let a = adis();
    let (ok, stdout, stderr) = raig(&["info", a.to_str().unwrap(), "--gyros", "gz_dps", "--json"]);
    assert!(ok, "{stderr}");
    let json: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(json["rows"], 1_000_000);
    assert!((json["sample_rate_hz"].as_f64().unwrap() - 100.0).abs() < 1e-6);
    assert_eq!(json["gyros"][0]["name"], "gz_dps");
}

#[test]
fn filter_mean_runs_on_both_real_recordings() {
    let dir = temp_dir("filter_mean");
    let out = dir.join("mimu.csv");
    let m = mimu(1);
    let (ok, _, stderr) = raig(&[
        "filter",
        m.to_str().unwrap(),
        "--gyros",
        "imu*_gz",
        "--scale",
        "0.06097561",
        "--calibration",
        "20s",
        "--filter",
        "mean",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{stderr}");
    let header = std::fs::read_to_string(&out).unwrap();
    assert!(header.starts_with("t_s,rate_dps,heading_deg,rate_std_dps\n"));
    let cols = read_columns(&out, &["rate_dps", "heading_deg"]);
    assert_eq!(cols[0].len(), 37_439);

    let out = dir.join("adis.csv");
    let a = adis();
    let (ok, _, stderr) = raig(&[
        "filter",
        a.to_str().unwrap(),
        "--gyros",
        "gz_dps",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{stderr}");
    let cols = read_columns(&out, &["rate_dps"]);
    assert_eq!(cols[0].len(), 1_000_000);
    // A static gyro after calibration: the mean rate over the record is near zero (the
    // calibration removes the -0.29 deg/s bias; what remains is drift).
    let mean = cols[0].iter().sum::<f64>() / cols[0].len() as f64;
    assert!(mean.abs() < 0.05, "mean rate {mean} deg/s");
}

#[test]
fn filter_errors_name_the_problem() {
    let m = mimu(1);
    let input = m.to_str().unwrap();
    let cases: [(&[&str], &str); 4] = [
        (&["--gyros", "gyro*"], "`gyro*` matches no column"),
        (
            &["--gyros", "imu*_gz", "--filter", "magic"],
            "unknown filter `magic`",
        ),
        (&["--calibration", "soon"], "expected a duration"),
        (
            &["--gyros", "imu*_gz", "--calibration", "2h"],
            "longer than the recording",
        ),
    ];
    for (flags, expected) in cases {
        let mut args = vec!["filter", input];
        args.extend_from_slice(flags);
        args.extend(["-o", "/dev/null"]);
        let (ok, _, stderr) = raig(&args);
        assert!(!ok, "{flags:?} should fail");
        assert!(stderr.contains(expected), "{flags:?}: {stderr}");
    }
}

#[test]
fn filter_reads_a_config_file_and_reports_bad_keys() {
    let dir = temp_dir("filter_config");
    let good = dir.join("mean.toml");
    std::fs::write(&good, "type = \"mean\"\n[bias]\ntype = \"calibrated\"\n").unwrap();
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "type = \"mean\"\nsmoothing = 3\n").unwrap();
    let m = mimu(1);
    let out = dir.join("out.csv");
    let base = [
        m.to_str().unwrap(),
        "--gyros",
        "imu*_gz",
        "--calibration",
        "20s",
    ];
    let mut args = vec!["filter"];
    args.extend(base);
    args.extend([
        "--config",
        good.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    let (ok, _, stderr) = raig(&args);
    assert!(ok, "{stderr}");
    let mut args = vec!["filter"];
    args.extend(base);
    args.extend([
        "--config",
        bad.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    let (ok, _, stderr) = raig(&args);
    assert!(!ok);
    assert!(
        stderr.contains("bad.toml") && stderr.contains("smoothing"),
        "{stderr}"
    );
}

#[test]
fn calibration_on_a_moving_start_warns() {
    let m = mimu(1);
    // 30 s runs past the first hold (0 to ~23 s) into the first rotation.
    let (ok, _, stderr) = raig(&[
        "filter",
        m.to_str().unwrap(),
        "--gyros",
        "imu*_gz",
        "--scale",
        "0.06097561",
        "--calibration",
        "30s",
        "-o",
        temp_dir("moving").join("o.csv").to_str().unwrap(),
    ]);
    assert!(ok, "{stderr}");
    assert!(stderr.contains("does not look stationary"), "{stderr}");
}

/// The foundation issue's acceptance: on a MIMU4444 static hold the mean-filter rate is within
/// 0.05 deg/s of zero after calibration (20 s, inside the first hold). Checked on every hold of
/// both files: the hold-averaged rate, which is what a bias error shows as.
#[test]
fn mean_filter_is_near_zero_on_mimu4444_static_holds() {
    for exp in [1, 2] {
        let path = mimu(exp);
        let holds = static_holds(&path);
        assert!(
            holds.len() >= 15,
            "exp{exp}: found only {} holds",
            holds.len()
        );
        let (rec, cal) = common::mimu_axis_calibrated(&path, "z");
        assert!(cal.warnings.is_empty(), "{:?}", cal.warnings);
        let mut filter = MeanFilter::new(rec.n_gyros());
        assert_eq!(filter.name(), "mean");
        let out = run_filter(&mut filter, &rec, &cal.initial, RateSampling::Instantaneous).unwrap();
        let mut worst: f64 = 0.0;
        for hold in &holds {
            let part = &out.rate_dps[hold.clone()];
            let mean = part.iter().sum::<f64>() / part.len() as f64;
            eprintln!(
                "exp{exp} hold {:7.2}-{:7.2} s: mean rate {mean:+.4} deg/s",
                rec.time_s()[hold.start],
                rec.time_s()[hold.end - 1]
            );
            worst = worst.max(mean.abs());
        }
        assert!(worst < 0.05, "exp{exp}: worst hold-mean rate {worst} deg/s");
    }
}

/// The ADIS16405 static session: the data README expects an angle random walk of about
/// 2.4 deg/sqrt(h) and an Allan-deviation floor of about 26 deg/h near tau = 100 s (x axis).
#[test]
fn noise_terms_of_the_adis16405_match_the_data_readme() {
    let a = adis();
    let (ok, stdout, stderr) = raig(&["noise", a.to_str().unwrap(), "--gyros", "gx_dps", "--json"]);
    assert!(ok, "{stderr}");
    let json: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let terms = &json[0]["terms"];
    let arw = terms["arw_deg_per_sqrt_h"]["value"].as_f64().unwrap();
    let floor = terms["bias_stability_deg_per_h"].as_f64().unwrap();
    let tau = terms["tau_at_minimum_s"].as_f64().unwrap();
    eprintln!("ADIS16405 x: ARW {arw:.3} deg/sqrt(h), floor {floor:.2} deg/h at {tau:.0} s");
    assert!((arw / 2.4 - 1.0).abs() < 0.10, "ARW {arw}");
    assert!((floor / 26.0 - 1.0).abs() < 0.15, "floor {floor}");
    assert!((30.0..=300.0).contains(&tau), "floor at {tau} s");
}

/// `raig noise --kalman-config` turns the gyros' ARW and RRW (their medians, as `--json`
/// reports them) into a Kalman config that `raig filter` runs: `sigma_dps = N / 60 / sqrt(dt)`
/// and the rate random walk as the bias model's.
#[test]
fn noise_terms_become_a_kalman_config() {
    let a = adis();
    let dir = temp_dir("kalman-from-noise");
    let config = dir.join("kalman.toml");
    let (ok, stdout, stderr) = raig(&[
        "noise",
        a.to_str().unwrap(),
        "--gyros",
        "g*_dps",
        "--json",
        "--kalman-config",
        config.to_str().unwrap(),
    ]);
    assert!(ok, "{stderr}");
    let json: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let median = |key: &str, fit_key: &str| {
        let mut v: Vec<f64> = json
            .as_array()
            .unwrap()
            .iter()
            .filter(|g| g["gyro"] != "mean")
            .filter_map(|g| {
                g["terms"][key]["value"]
                    .as_f64()
                    .or(g["terms"]["fit"][fit_key].as_f64())
            })
            .filter(|x| *x > 0.0)
            .collect();
        v.sort_by(f64::total_cmp);
        let m = v.len() / 2;
        if v.len() % 2 == 1 {
            v[m]
        } else {
            0.5 * (v[m - 1] + v[m])
        }
    };
    let arw = median("arw_deg_per_sqrt_h", "arw_deg_per_sqrt_h");
    let rrw = median("rrw_deg_per_h_per_sqrt_h", "rrw_deg_per_h_per_sqrt_h");
    let text = std::fs::read_to_string(&config).unwrap();
    let table: toml::Table = toml::from_str(&text).unwrap();
    let sigma = table["sigma_dps"].as_float().unwrap();
    assert!(
        (sigma - arw / 60.0 / 0.1).abs() < 1e-12,
        "{sigma} vs ARW {arw}\n{text}"
    );
    assert_eq!(
        table["bias"]["rrw_deg_per_h_per_sqrt_h"].as_float(),
        Some(rrw),
        "{text}"
    );
    let out = dir.join("kalman.csv");
    let (ok, _, stderr) = raig(&[
        "filter",
        a.to_str().unwrap(),
        "--gyros",
        "g*_dps",
        "--config",
        config.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{stderr}");
}

#[test]
fn allan_writes_csv_and_plot_and_refuses_uneven_time() {
    let dir = temp_dir("allan");
    let csv = dir.join("allan.csv");
    let png = dir.join("allan.png");
    let m = mimu(1);
    let (ok, _, stderr) = raig(&[
        "allan",
        m.to_str().unwrap(),
        "--gyros",
        "imu*_gz",
        "--scale",
        "0.06097561",
        "-o",
        csv.to_str().unwrap(),
        "--plot",
        png.to_str().unwrap(),
    ]);
    assert!(ok, "{stderr}");
    let text = std::fs::read_to_string(&csv).unwrap();
    let header = text.lines().next().unwrap();
    assert!(
        header.starts_with("gyro,tau_s,m,n_terms,oadev,oadev_lo,oadev_hi,oadev_n_terms,adev"),
        "{header}"
    );
    assert!(
        text.lines().any(|l| l.starts_with("mean,")),
        "the all-gyro mean is included"
    );
    assert!(
        !text.contains("NaN") && !text.contains("inf"),
        "no non-finite values"
    );
    let png_bytes = std::fs::read(&png).unwrap();
    assert!(png_bytes.starts_with(b"\x89PNG") && png_bytes.len() > 10_000);

    let uneven = dir.join("uneven.csv");
    std::fs::write(
        &uneven,
        "t_s,g0\n0,1\n0.01,2\n0.02,1\n0.05,3\n0.06,1\n0.07,2\n",
    )
    .unwrap();
    let (ok, _, stderr) = raig(&["allan", uneven.to_str().unwrap()]);
    assert!(!ok);
    assert!(
        stderr.contains("not uniform") && stderr.contains("tolerance 5%"),
        "{stderr}"
    );
}

/// Issue 5's real-data check: during the static holds of the MIMU4444 file the RAIG filter's
/// estimated rate has a lower RMS than the mean filter's (it knows that still is likely).
#[test]
fn hmm_is_quieter_than_the_mean_filter_on_mimu4444_static_holds() {
    let path = mimu(1);
    let holds = static_holds(&path);
    let (rec, cal) = common::mimu_axis_calibrated(&path, "z");
    let context = raig_core::BuildContext::new(rec.n_gyros(), cal.initial.sample_period_s);
    let rms_over_holds = |config: &dyn raig_core::FilterConfig| {
        let mut filter = config.build(&context).unwrap();
        let out = run_filter(&mut filter, &rec, &cal.initial, RateSampling::Instantaneous).unwrap();
        let (mut sum, mut count) = (0.0, 0usize);
        for hold in &holds {
            for r in &out.rate_dps[hold.clone()] {
                sum += r * r;
                count += 1;
            }
        }
        (sum / count as f64).sqrt()
    };
    let mean = rms_over_holds(&raig_filters::MeanFilterConfig::default());
    let hmm = rms_over_holds(&raig_filters::HmmFilterConfig::default());
    eprintln!(
        "MIMU4444 exp1 static holds: RMS rate, mean filter {mean:.4} deg/s, RAIG filter {hmm:.4} deg/s"
    );
    assert!(hmm < mean, "RAIG {hmm} vs mean {mean}");
    // The baselines on the same holds. The zero-rate-gated mean re-estimates the biases that
    // shift from hold to hold (g-sensitivity), which the data's README says pays here; the
    // Kalman filter and the OLC calibrate once, like the mean filter.
    let zupt = rms_over_holds(&raig_filters::ZuptMeanConfig::default());
    let kalman = rms_over_holds(&raig_filters::KalmanFilterConfig::default());
    let olc = rms_over_holds(&raig_filters::OlcFilterConfig::default());
    eprintln!(
        "MIMU4444 exp1 static holds: RMS rate, zupt-mean {zupt:.4}, kalman {kalman:.4}, olc {olc:.4} deg/s"
    );
    assert!(zupt < mean, "zupt-mean {zupt} vs mean {mean}");
    assert!(kalman.is_finite() && olc.is_finite());
}

/// During the static holds of `exp1.csv` the true heading does not change; the filters that
/// calibrate once (mean, Kalman, OLC) drift through them by about 13 deg while the ones that
/// re-estimate biases when still (hmm, zupt-mean) drift less (the data README: "a filter that
/// re-estimates biases while still gains here"). This test measures that truth-free error for
/// every filter with the README's flags (the rests and the drift as `raig score --measure
/// rest-drift` finds them), prints every final heading and checks the ordering.
///
/// The faults issue also asked that the RAIG filter end within 3 deg of the Kalman filter. That
/// is no longer checked: the final heading comes after 100 s of hand motion in which the gyros
/// saturate and no filter measures the rotation. At the last hold before it (490 s) the two
/// were already 7.9 deg apart. A fault-monitor change that moved every filter's heading at
/// that hold by at most 0.2 deg moved the final one by 12.7 deg for hmm and 4.3 deg for the
/// Kalman filter (hmm 183.55, Kalman 172.46).
#[test]
fn on_exp1_static_holds_the_bias_estimating_filters_drift_least() {
    let path = mimu(1);
    // The rests as `raig score --measure rest-drift` finds them, with the board's columns.
    let columns = raig_fuse::score::GravityColumns {
        accel: "imu*_a{axis}".into(),
        accel_scale: 1.0 / 2048.0,
        gyro: "imu*_g{axis}".into(),
        gyro_scale: 1.0 / 16.4,
        thresholds: raig_fuse::score::HoldThresholds::default(),
        full_scale_dps: None,
    };
    let table =
        raig_io::read_numeric_columns(&path, |name| name == "t_s" || columns.wants(name)).unwrap();
    let reference = columns.reference(&table).unwrap();
    let selection = ColumnSelection {
        gyros: vec!["imu*_gz".into()],
        scale: 0.06097561,
        ..ColumnSelection::default()
    };
    let (recording, _) = read_csv(&path, &selection).unwrap();
    let mut drift = std::collections::BTreeMap::new();
    for name in ["mean", "hmm", "kalman", "olc", "zupt-mean"] {
        let config = raig_fuse::FilterChoice {
            name,
            ..Default::default()
        }
        .config()
        .unwrap();
        let fused = raig_fuse::fuse(
            config.as_ref(),
            &recording,
            raig_core::Seconds(20.0),
            RateSampling::Instantaneous,
            None,
        )
        .unwrap();
        // Heading change inside each rest (its true change is zero), summed.
        let d = reference
            .rest_drift(&fused.output.time_s, &fused.output.heading_deg)
            .unwrap();
        println!(
            "{name:10} final heading {:8.3} deg, drift over the {} rests {:7.3} deg",
            d.final_heading_deg, d.rests, d.drift_deg
        );
        assert!(d.final_heading_deg.is_finite(), "{name}: {d:?}");
        assert!(d.rests >= 20, "{name}: the README's 20 holds: {d:?}");
        drift.insert(name, d.drift_deg.abs());
    }
    for calibrate_once in ["mean", "kalman", "olc"] {
        for re_estimating in ["hmm", "zupt-mean"] {
            assert!(
                drift[re_estimating] < 0.7 * drift[calibrate_once],
                "{re_estimating} {} against {calibrate_once} {}",
                drift[re_estimating],
                drift[calibrate_once]
            );
        }
    }
}

/// `raig score --measure rest-drift` on `raig filter`'s output is the drift the library
/// computes from the same heading column (the worked example's table comes from the command).
#[test]
fn rest_drift_from_the_command_is_the_librarys() {
    let dir = temp_dir("rest-drift");
    let path = mimu(1);
    let out = dir.join("z-zupt.csv");
    let json = dir.join("z-zupt.json");
    let (ok, _, err) = raig(&[
        "filter",
        path.to_str().unwrap(),
        "--gyros",
        "imu*_gz",
        "--scale",
        "0.06097561",
        "--filter",
        "zupt-mean",
        "--calibration",
        "20s",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let mut args = vec![
        "score",
        out.to_str().unwrap(),
        "--recording",
        path.to_str().unwrap(),
        "--measure",
        "rest-drift",
    ];
    args.extend(&common::MIMU_GRAVITY_FLAGS[1..]);
    args.extend(["--json", json.to_str().unwrap()]);
    let (ok, stdout, err) = raig(&args);
    assert!(ok, "{err}");
    assert!(stdout.contains("heading drift through"), "{stdout}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let s = &v["result"]["score"];
    let columns = raig_fuse::score::GravityColumns {
        accel: "imu*_a{axis}".into(),
        accel_scale: 0.00048828125,
        gyro: "imu*_g{axis}".into(),
        gyro_scale: 0.06097560975609756,
        thresholds: raig_fuse::score::HoldThresholds::default(),
        full_scale_dps: Some(2000.0),
    };
    let table =
        raig_io::read_numeric_columns(&path, |name| name == "t_s" || columns.wants(name)).unwrap();
    let estimate =
        raig_io::read_numeric_columns(&out, |name| name == "t_s" || name == "heading_deg").unwrap();
    let d = columns
        .reference(&table)
        .unwrap()
        .rest_drift(
            estimate.get("t_s").unwrap(),
            estimate.get("heading_deg").unwrap(),
        )
        .unwrap();
    assert_eq!(s["rests"].as_u64().unwrap() as usize, d.rests);
    assert!(
        (s["drift_deg"].as_f64().unwrap() - d.drift_deg).abs() < 1e-12,
        "{s}"
    );
    assert!(d.abs_drift_deg >= d.drift_deg.abs());
    assert_eq!(d.per_rest.len(), d.rests);
}

/// The full-scale line on stderr states the saturation margin the filter uses (not a fixed
/// 1%), and says when fault handling is off and saturated readings are used as they are.
#[test]
fn the_full_scale_message_states_the_margin_in_use() {
    let dir = temp_dir("full-scale-message");
    let input = mimu(1);
    let out = dir.join("fused.csv");
    for (setting, expected) in [
        (None, "readings within 1% of it are treated as saturated"),
        (
            Some("faults.saturation_margin=0.002"),
            "readings within 0.2% of it are treated as saturated",
        ),
        (
            Some("faults.enabled=false"),
            "fault handling is off, saturated readings are used as they are",
        ),
    ] {
        let mut args = vec![
            "filter",
            input.to_str().unwrap(),
            "--gyros",
            "imu*_gz",
            "--scale",
            "0.06097561",
            "--filter",
            "mean",
            "--calibration",
            "20s",
            "--full-scale",
            "2000",
            "-o",
            out.to_str().unwrap(),
        ];
        if let Some(s) = setting {
            args.extend(["--set", s]);
        }
        let (ok, _, stderr) = raig(&args);
        assert!(ok, "{stderr}");
        let line = stderr
            .lines()
            .find(|l| l.starts_with("full scale 2000 deg/s (--full-scale)"))
            .unwrap_or_else(|| panic!("no full-scale line: {stderr}"));
        assert!(line.ends_with(expected), "{setting:?}: {line}");
    }
}

/// `raig noise`, `raig scaling` and the reproduction's Fig. 5 read the same ARW (OADEV at 1 s)
/// and bias stability (OADEV minimum) off the same recording: one definition of each.
#[test]
fn noise_scaling_and_the_report_agree_on_arw_and_bias_stability() {
    let dir = temp_dir("noise-agreement");
    let mut config = raig_sim::SimConfig::preset("paper-static").unwrap();
    config.duration = raig_core::Seconds(3600.0);
    config.n_gyros = 1;
    config.log_rate_hz = 10.0;
    let rec = raig_sim::simulate(config).unwrap();
    let path = dir.join("static1.csv");
    raig_io::write_csv(&path, &rec).unwrap();
    // The report's computation, on the recording as read back from the file.
    let (read, _) = read_csv(
        &path,
        &ColumnSelection {
            gyros: vec!["g*".into()],
            ..ColumnSelection::default()
        },
    )
    .unwrap();
    let series: Vec<Vec<f64>> = vec![read.gyro_rates_dps(0).collect()];
    let tau0 = raig_models::allan::deviation::uniform_sample_period(
        read.time_s(),
        raig_models::allan::deviation::DEFAULT_JITTER_TOLERANCE,
    )
    .unwrap();
    let fig5 = raig_bench::reproduce::fig5(&series, tau0, read.duration_s()).unwrap();
    let report = (fig5.arw_deg_per_sqrt_h, fig5.bias_stability_deg_per_h);

    let p = path.to_str().unwrap();
    let (ok, stdout, stderr) = raig(&["noise", p, "--gyros", "g*", "--json"]);
    assert!(ok, "{stderr}");
    let json: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let terms = &json[0]["terms"];
    let noise = (
        terms["adev_at_1s_deg_per_sqrt_h"].as_f64().unwrap(),
        terms["bias_stability_deg_per_h"].as_f64().unwrap(),
    );

    let out = dir.join("scaling.csv");
    let (ok, _, stderr) = raig(&[
        "scaling",
        p,
        "--gyros",
        "g*",
        "--draws",
        "3",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{stderr}");
    let text = std::fs::read_to_string(&out).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let row: Vec<f64> = text
        .lines()
        .nth(1)
        .unwrap()
        .split(',')
        .map(|f| f.parse().unwrap())
        .collect();
    let col = |name: &str| row[header.iter().position(|h| *h == name).unwrap()];
    assert_eq!(col("n"), 1.0);
    let scaling = (col("arw_deg_per_sqrt_h"), col("bias_stability_deg_per_h"));

    eprintln!("ARW and bias stability: report {report:?}, noise {noise:?}, scaling {scaling:?}");
    assert!((0.15..0.35).contains(&report.0), "ARW {}", report.0);
    assert_eq!(noise, report, "raig noise and the report");
    for (what, a, b) in [
        ("scaling ARW", scaling.0, report.0),
        ("scaling bias stability", scaling.1, report.1),
    ] {
        // The scaling averages its 3 (identical) draws: equal up to rounding.
        assert!(
            (a - b).abs() <= 1e-12 * b.abs(),
            "{what}: {a} against the report's {b}"
        );
    }
}

/// Every alias the Kalman config documents works with `--set` (the serialised default already
/// carries the long name), and setting both names of one key is refused.
#[test]
fn set_accepts_every_documented_alias() {
    for (alias, long) in [
        ("sigma", "sigma_dps"),
        ("q_rate", "q_rate_dps2_per_s"),
        ("q_bias", "q_bias_dps2_per_s"),
        ("p_rate", "p_rate_dps2"),
        ("p_bias", "p_bias_dps2"),
    ] {
        let (ok, stdout, stderr) = raig(&["config", "kalman", "--set", &format!("{alias}=7")]);
        assert!(ok, "--set {alias}=7: {stderr}");
        assert!(
            stdout.lines().any(|l| l.trim() == format!("{long} = 7.0")),
            "--set {alias}=7 should set {long}: {stdout}"
        );
        let (ok, _, stderr) = raig(&[
            "config",
            "kalman",
            "--set",
            &format!("{alias}=7"),
            "--set",
            &format!("{long}=8"),
        ]);
        assert!(!ok, "{alias} and {long} both set were accepted");
        assert!(stderr.contains(long), "{stderr}");
    }
}

/// Flags that would silently drop one another are refused with a message.
#[test]
fn conflicting_filter_flags_are_refused() {
    let dir = temp_dir("conflicts");
    let config = dir.join("mean.toml");
    std::fs::write(&config, "type = \"mean\"\n").unwrap();
    let out = dir.join("out.csv");
    let input = mimu(1);
    let (i, c, o) = (
        input.to_str().unwrap(),
        config.to_str().unwrap(),
        out.to_str().unwrap(),
    );
    let g = ["--gyros", "imu*_gz"];
    for (args, needle) in [
        (
            vec!["--filter", "hmm-uninformative", "--motion", "zero-velocity"],
            "--motion conflicts with --filter hmm-uninformative",
        ),
        (
            vec!["--filter", "kalman", "--motion", "uninformative"],
            "--motion applies to the hmm filter",
        ),
        (
            vec!["--filter", "kalman", "--config", c],
            "cannot be used with",
        ),
        (
            vec!["--motion", "uninformative", "--config", c],
            "cannot be used with",
        ),
    ] {
        let mut all = vec!["filter", i];
        all.extend(g);
        all.extend(args.iter().copied());
        all.extend(["-o", o]);
        let (ok, _, stderr) = raig(&all);
        assert!(!ok, "{args:?} was accepted");
        assert!(stderr.contains(needle), "{args:?}: {stderr}");
    }
}

#[path = "../../raig-filters/tests/support/structured_vs_dense.rs"]
mod structured_vs_dense;

/// The structured Kalman recursion equals the dense Joseph form to 1e-9 (rate, rate variance,
/// final covariance) with an empirical correlation from a real calibration: the MIMU4444's
/// first 20 s (its first 1, 2 and all 8 z gyros, pooled noise level), over the next 2000
/// frames (holds and rotations), default priors; and from the simulated paper array at n = 72.
#[test]
fn structured_kalman_equals_dense_on_real_and_simulated_calibrations() {
    let columns = ColumnSelection {
        gyros: vec!["imu*_gz".into()],
        scale: 0.06097561,
        ..ColumnSelection::default()
    };
    let (mimu, _) = read_csv(&mimu(1), &columns).unwrap();
    let mut simulated = raig_sim::SimConfig::preset("paper-servo").unwrap();
    simulated.duration = raig_core::Seconds(40.0);
    let simulated = raig_sim::simulate(simulated).unwrap();
    assert_eq!(simulated.n_gyros(), 72);
    let cases: Vec<(Recording, usize)> = vec![
        (mimu.select_gyros(&[0]).unwrap(), 1250),
        (mimu.select_gyros(&[0, 1]).unwrap(), 1250),
        (mimu.clone(), 1250),
        (simulated, 2000),
    ];
    let config = "noise_level = \"pooled\"\ncorrelation = { type = \"empirical\" }";
    for (recording, calibration_frames) in cases {
        let n = recording.n_gyros();
        let calibration = Calibration::from_segment(
            &recording,
            0..calibration_frames,
            raig_filters::CalibrationReference::Stationary,
        )
        .unwrap();
        let readings: Vec<Vec<f64>> = (calibration_frames..calibration_frames + 2000)
            .map(|k| recording.frame(k).rates_dps.to_vec())
            .collect();
        let dt = calibration.initial.sample_period_s;
        let a =
            structured_vs_dense::structured_vs_dense(config, &calibration.initial, &readings, dt);
        assert_eq!(a.steps, 2000);
        assert!(
            a.rate <= 1e-9 && a.variance <= 1e-9 && a.covariance <= 1e-9,
            "n = {n}: {a:?}"
        );
    }
}

/// `raig filter` says which Kalman algorithm ran: dense for the MIMU4444's per-gyro noise
/// levels, structured with `noise_level = "pooled"` (until the fault monitor leaves a gyro out),
/// and `algorithm = "structured"` with per-gyro levels is refused, naming `noise_level`.
#[test]
fn raig_filter_says_which_kalman_algorithm_ran() {
    let dir = temp_dir("kalman_algorithm");
    let m = mimu(1);
    let out = dir.join("kalman.csv");
    let run = |set: Option<&str>| {
        let mut args = vec![
            "filter",
            m.to_str().unwrap(),
            "--gyros",
            "imu*_gz",
            "--scale",
            "0.06097561",
            "--calibration",
            "20s",
            "--filter",
            "kalman",
            "-o",
            out.to_str().unwrap(),
        ];
        args.extend(set.map(|s| ["--set", s]).iter().flatten());
        let (ok, _, stderr) = raig(&args);
        (ok, stderr)
    };
    let (ok, dense) = run(None);
    assert!(
        ok && dense.contains("kalman: the dense Joseph form ran"),
        "{dense}"
    );
    let (ok, pooled) = run(Some("noise_level=\"pooled\""));
    assert!(
        ok && pooled.contains("kalman: the structured O(n) algorithm ran"),
        "{pooled}"
    );
    let (ok, refused) = run(Some("algorithm=\"structured\""));
    assert!(!ok && refused.contains("noise_level"), "{refused}");
}

/// A recording from `raig simulate` carries its truth: `raig filter` finds the truth columns
/// without flags (none of them is read as a gyro) and states its final heading error, which
/// is the output's last heading minus the truth's change over the same frames.
#[test]
fn filter_states_the_heading_error_against_a_simulated_truth() {
    let dir = temp_dir("filter-truth");
    let input = dir.join("servo.csv");
    let out = dir.join("fused.csv");
    let (ok, _, stderr) = raig(&[
        "simulate",
        "--duration",
        "2min",
        "--seed",
        "4",
        "--gyros",
        "5",
        "-o",
        input.to_str().unwrap(),
    ]);
    assert!(ok, "{stderr}");
    for after_calibration in [false, true] {
        let mut args = vec!["filter", input.to_str().unwrap(), "--filter", "mean"];
        if after_calibration {
            args.push("--after-calibration");
        }
        args.extend(["-o", out.to_str().unwrap()]);
        let (ok, _, stderr) = raig(&args);
        assert!(ok, "{stderr}");
        let summary = stderr
            .lines()
            .find(|l| l.contains("final heading"))
            .unwrap_or_else(|| panic!("no summary: {stderr}"));
        assert!(summary.contains("5 gyros"), "{summary}");
        let number_after = |key: &str| -> f64 {
            let rest =
                &summary[summary.find(key).unwrap_or_else(|| panic!("{summary}")) + key.len()..];
            rest.split_whitespace().next().unwrap().parse().unwrap()
        };
        let (heading, truth, error) = (
            number_after("final heading "),
            number_after("(truth "),
            number_after("error "),
        );
        let truth_file = read_columns(&input, &["truth_heading_deg"]).remove(0);
        let fused = read_columns(&out, &["heading_deg"]).remove(0);
        let first = truth_file.len() - fused.len();
        assert_eq!(first == 0, !after_calibration);
        let change = truth_file.last().unwrap() - truth_file[first];
        assert!((truth - change).abs() < 1e-4, "{truth} against {change}");
        assert!((heading - fused.last().unwrap()).abs() < 1e-4, "{summary}");
        assert!((error - (heading - truth)).abs() < 2e-4, "{summary}");
        assert!(error.abs() < 5.0, "a 2-minute mean of 5 gyros: {summary}");
    }
    // The truth rate without a flag too: a motion model learns from it.
    let model = dir.join("motion.json");
    let (ok, _, stderr) = raig(&[
        "train-motion",
        input.to_str().unwrap(),
        "-o",
        model.to_str().unwrap(),
    ]);
    assert!(ok, "{stderr}");
    assert!(model.exists());
    // A file without one: the message names the file and the flag.
    let (ok, _, stderr) = raig(&[
        "train-motion",
        out.to_str().unwrap(),
        "--gyros",
        "rate_dps",
        "-o",
        model.to_str().unwrap(),
    ]);
    assert!(!ok);
    assert!(
        stderr.contains(out.to_str().unwrap())
            && stderr.contains("no truth rate")
            && stderr.contains("--truth-rate COL"),
        "{stderr}"
    );
}

/// `raig score --measure orientation` on BROAD trial 04: its own truth, written as an
/// estimate, scores zero over every sample in motion with a tracked truth; the same in a
/// frame turned by 30 deg scores zero once aligned and 30 deg unaligned.
#[test]
fn score_orientation_on_broad() {
    let broad =
        common::shared_data().join("real/broad/04_undisturbed_slow_rotation_with_breaks_A.csv.gz");
    let dir = temp_dir("score");
    let table = raig_io::read_numeric_columns(&broad, |n| {
        n == "t_s" || n == "moving" || n.starts_with("truth_q")
    })
    .unwrap();
    let column = |n: &str| table.get(n).unwrap();
    let (t, moving) = (column("t_s"), column("moving"));
    let q: Vec<[f64; 4]> = (0..t.len())
        .map(|k| ["truth_qw", "truth_qx", "truth_qy", "truth_qz"].map(|n| column(n)[k]))
        .collect();
    let first = (0..t.len())
        .find(|&k| moving[k] == 1.0 && q[k].iter().all(|v| v.is_finite()))
        .unwrap();
    let expected = (first..t.len())
        .filter(|&k| moving[k] == 1.0 && q[k].iter().all(|v| v.is_finite()))
        .count();
    let half = 15f64.to_radians();
    let turned = [half.cos(), 0.0, half.sin(), 0.0]; // 30 deg about y, the estimate's frame
    let write = |name: &str, offset: [f64; 4]| {
        let path = dir.join(name);
        let mut text = String::from("t_s,q_w,q_x,q_y,q_z\n");
        for k in 0..t.len() {
            let e = raig_core::attitude::multiply(offset, q[k]);
            text.push_str(&format!("{},{},{},{},{}\n", t[k], e[0], e[1], e[2], e[3]));
        }
        std::fs::write(&path, text).unwrap();
        path
    };
    let score = |estimate: &Path, extra: &[&str]| {
        let json = dir.join("score.json");
        let mut args = vec![
            "score",
            estimate.to_str().unwrap(),
            "--recording",
            broad.to_str().unwrap(),
            "--measure",
            "orientation",
            "--json",
            json.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        let (ok, stdout, stderr) = raig(&args);
        assert!(ok, "{stderr}");
        assert!(stdout.contains("orientation over"), "{stdout}");
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        v["result"]["score"].clone()
    };
    let own = score(&write("own.csv", [1.0, 0.0, 0.0, 0.0]), &[]);
    assert_eq!(own["samples"], expected);
    assert_eq!(own["aligned_at_s"], t[first]);
    assert!(own["rmse_total_deg"].as_f64().unwrap() < 1e-6, "{own}");
    let offset = write("turned.csv", raig_core::attitude::conjugate(turned));
    let aligned = score(&offset, &[]);
    assert!(
        aligned["rmse_total_deg"].as_f64().unwrap() < 1e-6,
        "{aligned}"
    );
    let unaligned = score(&offset, &["--align", "none"]);
    assert!(
        (unaligned["rmse_total_deg"].as_f64().unwrap() - 30.0).abs() < 1e-6,
        "{unaligned}"
    );
}

/// `raig score --measure gravity` on the MIMU4444's exp1 through the mean filter: a gravity
/// error for every move between the rests it finds; and an estimate scored against another
/// recording is refused by its first foreign row.
#[test]
fn score_gravity_on_exp1_and_a_foreign_recording() {
    let broad =
        common::shared_data().join("real/broad/04_undisturbed_slow_rotation_with_breaks_A.csv.gz");
    let dir = temp_dir("score-gravity");
    let (out, stdout, score) = common::mimu_gravity_score(1, "mean", &dir);
    let s = &score;
    let moves = s["moves"].as_array().unwrap();
    assert_eq!(
        moves.len() + 1,
        s["holds"].as_u64().unwrap() as usize,
        "{stdout}"
    );
    // The README's 20 orientations: 19 moves between them (and the hold after the hand
    // motion, when found, one more).
    assert!(moves.len() >= 19, "{stdout}");
    // The moves with a gyro at full scale are the one through the final hand motion (the
    // only move of more than 20 s): reported, not averaged.
    for m in moves {
        let long = m["to_s"].as_f64().unwrap() - m["from_s"].as_f64().unwrap() > 20.0;
        assert_eq!(m["saturated"].as_bool().unwrap(), long, "{m}");
    }
    assert_eq!(s["saturated_moves"].as_u64().unwrap(), 1, "{stdout}");
    assert!(
        stdout.contains("(1 more with a gyro at full scale, left out)"),
        "{stdout}"
    );
    let errors: Vec<f64> = moves
        .iter()
        .filter(|m| !m["saturated"].as_bool().unwrap())
        .map(|m| m["error_deg"].as_f64().unwrap())
        .collect();
    assert!(
        errors.iter().all(|e| e.is_finite() && *e >= 0.0),
        "{errors:?}"
    );
    let mean = errors.iter().sum::<f64>() / errors.len() as f64;
    assert!((s["mean_error_deg"].as_f64().unwrap() - mean).abs() < 1e-12);

    // An estimate of another recording: the first row whose time is not the recording's.
    let (ok, _, stderr) = raig(&[
        "score",
        out.to_str().unwrap(),
        "--recording",
        broad.to_str().unwrap(),
        "--measure",
        "orientation",
    ]);
    assert!(!ok);
    assert!(
        stderr.contains("has no row of the same time in the recording"),
        "{stderr}"
    );
}
