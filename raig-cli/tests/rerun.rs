//! Inspection with rerun: with the `rerun` feature, `raig filter --rerun` writes a non-empty
//! `.rrd` of the RAIG filter's window posteriors (`.ci/run` runs it: `cargo test -p raig-cli
//! --features rerun --test rerun --profile rerun-ci`); without it (`cargo test --workspace`),
//! the flag is refused with the way to get it.

use std::path::{Path, PathBuf};
use std::process::Command;

fn raig(args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_raig"))
        .args(args)
        .output()
        .expect("the raig binary runs");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn small_recording(name: &str) -> (PathBuf, PathBuf) {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    std::fs::create_dir_all(&dir).unwrap();
    let csv = dir.join("servo.csv");
    let (ok, stderr) = raig(&[
        "simulate",
        "--preset",
        "paper-servo",
        "--duration",
        "15s",
        "--gyros",
        "4",
        "-o",
        csv.to_str().unwrap(),
    ]);
    assert!(ok, "{stderr}");
    (dir, csv)
}

/// `raig filter CSV --filter hmm ... --rerun RRD -o OUT`.
fn filter_with_rerun(csv: &Path, rrd: &Path, out: &Path) -> (bool, String) {
    raig(&[
        "filter",
        csv.to_str().unwrap(),
        "--truth-rate",
        "truth_rate_dps",
        "--filter",
        "hmm",
        "--calibration",
        "5s",
        "--rerun",
        rrd.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ])
}

#[cfg(feature = "rerun")]
#[test]
fn filter_writes_a_rerun_recording() {
    let (dir, csv) = small_recording("rerun-on");
    let rrd = dir.join("posterior.rrd");
    let out = dir.join("out.csv");
    let (ok, stderr) = filter_with_rerun(&csv, &rrd, &out);
    assert!(ok, "{stderr}");
    let bytes = std::fs::read(&rrd).unwrap();
    // 1500 frames, each with a 128-bar chart of f64: far more than a header.
    assert!(bytes.len() > 100_000, "{} bytes", bytes.len());
    assert!(out.is_file());
}

#[cfg(not(feature = "rerun"))]
#[test]
fn without_the_feature_the_flag_is_refused_with_advice() {
    let (dir, csv) = small_recording("rerun-off");
    let rrd = dir.join("posterior.rrd");
    let (ok, stderr) = filter_with_rerun(&csv, &rrd, &dir.join("out.csv"));
    assert!(!ok);
    assert!(stderr.contains("--features rerun"), "{stderr}");
    assert!(!rrd.exists());
}
