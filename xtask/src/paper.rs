//! The paper's tasks: `cargo xtask reproduce` (every published result, the report), `identify`
//! (the simulator's parameters from the recordings) and `fuzz` (the input fuzzer).

use std::path::Path;
use std::process::Command;

use anyhow::{Context, ensure};

use crate::util::{build_release_bin, root};

/// Build `raig` (release) and run `raig <task> --experiments experiments/paper --out <out>`
/// (`--quick` when asked, then `extra`) from the repository root; the progress bars and the
/// result lines go straight to the terminal.
fn paper_task(
    task: &str,
    quick: bool,
    out: &Path,
    extra: &[&std::ffi::OsStr],
) -> anyhow::Result<()> {
    let root = root();
    let raig = build_release_bin("raig")?;
    let out = if out.is_absolute() {
        out.to_path_buf()
    } else {
        root.join(out)
    };
    let mut cmd = Command::new(raig);
    cmd.current_dir(&root)
        .arg(task)
        .arg("--experiments")
        .arg(root.join("experiments/paper"))
        .arg("--out")
        .arg(&out);
    if quick {
        cmd.arg("--quick");
    }
    cmd.args(extra);
    let status = cmd.status().context("cannot start target/release/raig")?;
    ensure!(status.success(), "raig {task} failed ({status})");
    Ok(())
}

/// `cargo xtask reproduce`: `raig reproduce` with the paper's experiment files.
pub fn reproduce(quick: bool, out: &Path, update_readme: bool) -> anyhow::Result<()> {
    let readme = root().join("README.md");
    let extra: Vec<&std::ffi::OsStr> = if update_readme {
        vec!["--update-readme".as_ref(), readme.as_os_str()]
    } else {
        Vec::new()
    };
    paper_task("reproduce", quick, out, &extra)
}

/// `cargo xtask identify`: `raig identify` with the paper's experiment files; it fails when a
/// sensor target is out of tolerance.
pub fn identify(quick: bool, out: &Path) -> anyhow::Result<()> {
    paper_task("identify", quick, out, &[])
}

/// `cargo xtask fuzz --minutes N`: the fuzz harness in release mode for `minutes`.
pub fn fuzz(minutes: f64, seed: u64) -> anyhow::Result<()> {
    ensure!(
        minutes.is_finite() && minutes > 0.0,
        "--minutes: expected a positive number, found {minutes}"
    );
    let fuzzer = build_release_bin("raig-fuzz")?;
    let status = Command::new(fuzzer)
        .arg("--seconds")
        .arg((minutes * 60.0).to_string())
        .arg("--seed")
        .arg(seed.to_string())
        .status()
        .context("cannot start target/release/raig-fuzz")?;
    ensure!(status.success(), "the fuzz harness failed ({status})");
    Ok(())
}
