//! Declarative experiments: bad files fail before any work with the key named, and results are
//! byte-identical for a seed with one thread and with two.

use std::path::{Path, PathBuf};

use raig_bench::experiment::Experiment;

fn dir(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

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
            "filter,n,run,start_frame,start_s,gyros,heading_error_deg,signed_error_deg"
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
}
