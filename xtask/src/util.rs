//! What every xtask task shares: the project root, running a command with its output checked
//! and timed, release builds of raig's binaries, and the peers' Python.

use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{Context, bail, ensure};
use serde_json::Value;

/// The project root (xtask lives one level below it).
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("xtask sits in the workspace root")
        .to_path_buf()
}

pub fn run(cmd: &mut Command) -> anyhow::Result<String> {
    let mut shown = format!("{cmd:?}");
    if shown.len() > 400 {
        shown.truncate(400);
        shown.push_str(" ...");
    }
    let out = cmd
        .output()
        .with_context(|| format!("cannot start {shown}"))?;
    if !out.status.success() {
        bail!(
            "{shown} failed ({}):\n{}{}",
            out.status,
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
    }
    Ok(String::from_utf8_lossy(&out.stdout).into_owned())
}

/// Create the peer venv if needed and return its python.
pub fn peer_python() -> anyhow::Result<PathBuf> {
    venv_python("target/peer-venv", "xtask/peers/requirements.txt")
}

/// Create the venv `venv` (relative to the root) from `requirements` if it is missing or was
/// made from other requirements, and return its python.
pub fn venv_python(venv: &str, requirements: &str) -> anyhow::Result<PathBuf> {
    let root = root();
    let venv = root.join(venv);
    let python = venv.join("bin/python");
    let requirements = root.join(requirements);
    let stamp = venv.join(".raig-requirements");
    let wanted = std::fs::read_to_string(&requirements)
        .with_context(|| requirements.display().to_string())?;
    if std::fs::read_to_string(&stamp).ok().as_deref() != Some(wanted.as_str()) {
        eprintln!(
            "xtask: installing {} into {} ...",
            requirements.display(),
            venv.display()
        );
        run(Command::new("python3").args(["-m", "venv"]).arg(&venv))?;
        run(Command::new(&python)
            .args([
                "-m",
                "pip",
                "install",
                "--quiet",
                "--disable-pip-version-check",
                "-r",
            ])
            .arg(&requirements))?;
        std::fs::write(&stamp, wanted)?;
    }
    Ok(python)
}

/// Build the binary `bin` of the workspace (raig-cli's `raig`, `raig-peer`, `raig-fuzz`) in
/// release mode and return its path.
pub fn build_release_bin(bin: &str) -> anyhow::Result<PathBuf> {
    let package = match bin {
        "raig" => "raig-cli",
        other => other,
    };
    build_release_target(package, "--bin", bin)
}

/// Build `package`'s binary or example (`kind` `--bin` or `--example`) `name` in release;
/// its path.
pub fn build_release_target(package: &str, kind: &str, name: &str) -> anyhow::Result<PathBuf> {
    let root = root();
    eprintln!("xtask: building {name} (release) ...");
    run(Command::new(env!("CARGO")).current_dir(&root).args([
        "build",
        "--release",
        "--quiet",
        "-p",
        package,
        kind,
        name,
    ]))?;
    let folder = if kind == "--example" {
        "target/release/examples"
    } else {
        "target/release"
    };
    Ok(root.join(folder).join(name))
}

pub fn build_release() -> anyhow::Result<PathBuf> {
    build_release_bin("raig-peer")
}

pub fn floats(v: &Value, key: &str) -> anyhow::Result<Vec<f64>> {
    v[key]
        .as_array()
        .with_context(|| format!("missing `{key}`"))?
        .iter()
        .map(|x| {
            x.as_f64()
                .with_context(|| format!("`{key}` holds a non-number"))
        })
        .collect()
}

/// Run `cmd` to completion, polling its peak resident set (`VmHWM` in `/proc/PID/status`,
/// a high-water mark, so the last reading is the peak up to the last few milliseconds):
/// (wall seconds, peak RSS in MB, stderr).
pub fn run_measured(cmd: &mut Command) -> anyhow::Result<(f64, f64, String)> {
    let start = std::time::Instant::now();
    let mut child = cmd
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()?;
    let mut stderr_pipe = child.stderr.take().expect("piped");
    let collect = std::thread::spawn(move || {
        let mut text = String::new();
        let _ = std::io::Read::read_to_string(&mut stderr_pipe, &mut text);
        text
    });
    let status_path = format!("/proc/{}/status", child.id());
    let mut peak_kb = 0.0f64;
    let status = loop {
        if let Ok(text) = std::fs::read_to_string(&status_path)
            && let Some(line) = text.lines().find(|l| l.starts_with("VmHWM:"))
            && let Some(kb) = line.split_whitespace().nth(1).and_then(|v| v.parse().ok())
        {
            peak_kb = peak_kb.max(kb);
        }
        if let Some(status) = child.try_wait()? {
            break status;
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    };
    let stderr = collect.join().unwrap_or_default();
    ensure!(status.success(), "{cmd:?} failed: {stderr}");
    Ok((start.elapsed().as_secs_f64(), peak_kb / 1024.0, stderr))
}
