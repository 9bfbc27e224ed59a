//! Helpers the raig-cli integration tests share: running the `raig` binary, scratch folders
//! and the real recordings in `shared/data`.

#![allow(dead_code)]

use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use raig_core::Recording;
use raig_io::{ColumnSelection, read_csv};

/// Run `raig` with `args`: (success, stdout, stderr).
pub fn raig<S: AsRef<OsStr>>(args: &[S]) -> (bool, String, String) {
    raig_in(None, args)
}

/// [`raig`] in the working directory `dir` (the current one when `None`); prints how long it
/// took (shown with `--nocapture`).
pub fn raig_in<S: AsRef<OsStr>>(dir: Option<&Path>, args: &[S]) -> (bool, String, String) {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_raig"));
    cmd.args(args);
    if let Some(d) = dir {
        cmd.current_dir(d);
    }
    let start = Instant::now();
    let out = cmd.output().expect("the raig binary runs");
    let words: Vec<String> = args
        .iter()
        .map(|a| a.as_ref().to_string_lossy().into_owned())
        .collect();
    println!(
        "raig {} took {:.3} s",
        words.join(" "),
        start.elapsed().as_secs_f64()
    );
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// A scratch folder under the target directory (kept between runs).
pub fn temp_dir(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A scratch folder emptied first.
pub fn fresh_dir(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[path = "../../../raig-io/tests/support/shared_data.rs"]
mod shared_data_dir;
pub use shared_data_dir::shared_data;

/// The MIMU4444 array's experiment `exp`.
pub fn mimu(exp: u32) -> PathBuf {
    shared_data().join(format!("real/mimu4444-array/exp{exp}.csv"))
}

/// The MIMU4444 gyros of one board axis (`x`, `y`, `z`; the files are in the board frame) of
/// the recording at `path`, in deg/s (16.4 counts per deg/s), calibrated on the first 20 s
/// (the first hold ends near 23 s).
pub fn mimu_axis_calibrated(path: &Path, axis: &str) -> (Recording, raig_filters::Calibration) {
    let selection = ColumnSelection {
        gyros: vec![format!("imu*_g{axis}")],
        scale: 1.0 / 16.4,
        ..ColumnSelection::default()
    };
    let (rec, _) = read_csv(path, &selection).unwrap();
    let cal = raig_filters::Calibration::from_recording(
        &rec,
        &raig_filters::CalibrationConfig {
            period: raig_core::Seconds(20.0),
            ..raig_filters::CalibrationConfig::default()
        },
    )
    .unwrap();
    (rec, cal)
}

/// The ADIS16405 static session.
pub fn adis() -> PathBuf {
    shared_data().join("real/adis16405-static/session1.csv")
}

/// Static holds of the MIMU4444 file, found as the data README says (by
/// `raig_fuse::score::find_holds`, the measure `raig score --measure gravity` uses): 1-s blocks
/// where every axis of the 8-IMU mean gyro spreads (standard deviation) less than 0.3 deg/s
/// and the mean accelerometer less than 0.01 g. Returns frame ranges of runs of at least 5
/// such blocks.
pub fn static_holds(path: &Path) -> Vec<std::ops::Range<usize>> {
    let load = |pattern: &str, scale: f64| {
        let selection = ColumnSelection {
            gyros: vec![pattern.into()],
            scale,
            ..ColumnSelection::default()
        };
        read_csv(path, &selection).unwrap().0
    };
    // Columns come in file order imu0_x, imu0_y, imu0_z, imu1_x...: axis = i % 3.
    let axis_means = |rec: &Recording| -> Vec<[f64; 3]> {
        rec.frames()
            .map(|f| {
                let imus = (f.rates_dps.len() / 3) as f64;
                [0, 1, 2].map(|axis| f.rates_dps.iter().skip(axis).step_by(3).sum::<f64>() / imus)
            })
            .collect()
    };
    let gyro = load("imu*_g?", 1.0 / 16.4);
    let accel = load("imu*_a?", 1.0 / 2048.0);
    let thresholds = raig_fuse::score::HoldThresholds {
        min_blocks: 5,
        ..Default::default()
    };
    raig_fuse::score::find_holds(
        gyro.time_s(),
        &axis_means(&gyro),
        &axis_means(&accel),
        &thresholds,
    )
    .into_iter()
    .map(|h| h.first..h.last + 1)
    .collect()
}

/// `raig score`'s flags for the MIMU4444 board's gravity measure: its accelerometers and gyros
/// by glob, their count scales (2048 per g, 16.4 per deg/s) and the gyros' full scale.
pub const MIMU_GRAVITY_FLAGS: [&str; 11] = [
    "gravity",
    "--accel",
    "imu*_a{axis}",
    "--accel-scale",
    "0.00048828125",
    "--gyro",
    "imu*_g{axis}",
    "--gyro-scale",
    "0.06097560975609756",
    "--full-scale",
    "2000",
];

/// MIMU4444 file `exp` through `filter` (`raig filter` with the board's array file, 3 axes, a
/// 20-s calibration) into `dir`, then `raig score` with [`MIMU_GRAVITY_FLAGS`]: the estimate's
/// path, the score's stdout and its JSON `result.score`.
pub fn mimu_gravity_score(
    exp: u32,
    filter: &str,
    dir: &Path,
) -> (PathBuf, String, serde_json::Value) {
    mimu_gravity_score_of(exp, filter, &["--filter", filter], dir)
}

/// [`mimu_gravity_score`] with the filter chosen by `filter_args` (`--filter NAME`, `--config
/// FILE`...), its files in `dir` named after `label`.
pub fn mimu_gravity_score_of(
    exp: u32,
    label: &str,
    filter_args: &[&str],
    dir: &Path,
) -> (PathBuf, String, serde_json::Value) {
    let m = mimu(exp);
    let out = dir.join(format!("exp{exp}-{label}.csv"));
    fuse_xyz(&m, "mimu4444-board", filter_args, &out);
    let json = dir.join(format!("exp{exp}-{label}.json"));
    let mut args = vec![
        "score",
        out.to_str().unwrap(),
        "--recording",
        m.to_str().unwrap(),
        "--measure",
    ];
    args.extend(MIMU_GRAVITY_FLAGS);
    args.extend(["--json", json.to_str().unwrap()]);
    let (ok, stdout, stderr) = raig(&args);
    assert!(ok, "{stderr}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    (out, stdout, v["result"]["score"].clone())
}

/// `raig filter INPUT --array ARRAY --axes xyz --calibration 20s FILTER_ARGS -o OUT` (the
/// array file by its name under `arrays/`), asserting it succeeds: its stderr.
pub fn fuse_xyz(input: &Path, array: &str, filter_args: &[&str], out: &Path) -> String {
    let array = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../arrays/{array}.toml"));
    fuse_xyz_at(input, &array, filter_args, out)
}

/// [`fuse_xyz`] with the array file at `array`.
pub fn fuse_xyz_at(input: &Path, array: &Path, filter_args: &[&str], out: &Path) -> String {
    let mut args = vec![
        "filter",
        input.to_str().unwrap(),
        "--array",
        array.to_str().unwrap(),
        "--axes",
        "xyz",
        "--calibration",
        "20s",
    ];
    args.extend(filter_args);
    args.extend(["-o", out.to_str().unwrap()]);
    let (ok, _, stderr) = raig(&args);
    assert!(ok, "{stderr}");
    stderr
}

/// `raig score ESTIMATE --recording INPUT SCORE_ARGS --json JSON`, asserting it succeeds: the
/// JSON's `result.score`.
pub fn score_json(
    estimate: &Path,
    input: &Path,
    score_args: &[&str],
    json: &Path,
) -> serde_json::Value {
    let mut args = vec![
        "score",
        estimate.to_str().unwrap(),
        "--recording",
        input.to_str().unwrap(),
    ];
    args.extend(score_args);
    args.extend(["--json", json.to_str().unwrap()]);
    let (ok, _, stderr) = raig(&args);
    assert!(ok, "{stderr}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(json).unwrap()).unwrap();
    v["result"]["score"].clone()
}
