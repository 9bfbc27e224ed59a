//! Helpers the raig-bench integration tests share: running the `raig` binary, scratch folders
//! and the real recordings in `shared/data`.

#![allow(dead_code)]

use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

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

/// The ADIS16405 static session.
pub fn adis() -> PathBuf {
    shared_data().join("real/adis16405-static/session1.csv")
}
