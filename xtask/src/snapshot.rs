//! `cargo xtask snapshot`: run a fixed set of `raig` commands (simulate, every filter, smoothing,
//! streaming, three axes, the noise tools, training, tuning, real recordings, every experiment
//! and the quick reproduction) into one folder, and compare two such folders byte for byte.
//! A refactoring that must not change behaviour is checked by a snapshot before and after.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{Context, bail};

use crate::util::root;

/// One command of the snapshot: a label (the stdout file's name) and raig's arguments, where
/// `{out}` is the snapshot folder and `{data}` the shared recordings.
struct Step {
    label: &'static str,
    args: &'static str,
}

const STEPS: &[Step] = &[
    Step {
        label: "sim-static",
        args: "simulate --preset paper-static --duration 20min --seed 3 --gyros 12 -o {out}/static.csv",
    },
    Step {
        label: "sim-servo",
        args: "simulate --preset paper-servo --duration 6min --seed 4 --gyros 16 -o {out}/servo.csv",
    },
    Step {
        label: "sim-servo-npy",
        args: "simulate --preset paper-servo --duration 3min --seed 5 --gyros 8 -o {out}/servo.npy",
    },
    Step {
        label: "sim-body",
        args: "simulate --body ground-robot --imus 4 --mountings mixed --duration 3min --seed 6 -o {out}/body.csv",
    },
    Step {
        label: "sim-print-config",
        args: "simulate --preset paper-servo --print-config",
    },
    Step {
        label: "info",
        args: "info {out}/servo.csv --json",
    },
    Step {
        label: "info-npy",
        args: "info {out}/servo.npy",
    },
    Step {
        label: "filter-mean",
        args: "filter {out}/servo.csv --filter mean -o {out}/f-mean.csv",
    },
    Step {
        label: "filter-hmm",
        args: "filter {out}/servo.csv --filter hmm -o {out}/f-hmm.csv",
    },
    Step {
        label: "filter-hmm-uninf",
        args: "filter {out}/servo.csv --filter hmm-uninformative -o {out}/f-hmmu.csv",
    },
    Step {
        label: "filter-kalman",
        args: "filter {out}/servo.csv --filter kalman -o {out}/f-kalman.csv",
    },
    Step {
        label: "filter-kalman-emp",
        args: "filter {out}/servo.csv --filter kalman-empirical -o {out}/f-kalman-emp.csv",
    },
    Step {
        label: "filter-kalman-steady",
        args: "filter {out}/servo.csv --filter kalman-steady -o {out}/f-kalman-steady.csv",
    },
    Step {
        label: "filter-olc",
        args: "filter {out}/servo.csv --filter olc -o {out}/f-olc.csv",
    },
    Step {
        label: "filter-zupt",
        args: "filter {out}/servo.csv --filter zupt-mean -o {out}/f-zupt.csv",
    },
    Step {
        label: "filter-npy",
        args: "filter {out}/servo.npy --filter hmm -o {out}/f-npy.csv",
    },
    Step {
        label: "filter-interval",
        args: "filter {out}/servo.csv --filter hmm --sampling interval-mean --set motion.peak=0.5 -o {out}/f-interval.csv",
    },
    Step {
        label: "smooth-fixed",
        args: "filter {out}/servo.csv --filter hmm --smooth fixed-interval -o {out}/s-fixed.csv",
    },
    Step {
        label: "smooth-lag",
        args: "filter {out}/servo.csv --filter hmm --smooth lag:2s -o {out}/s-lag.csv",
    },
    Step {
        label: "smooth-viterbi",
        args: "filter {out}/servo.csv --filter hmm --smooth viterbi -o {out}/s-viterbi.csv",
    },
    Step {
        label: "stream-hmm",
        args: "filter {out}/servo.csv --filter hmm --stream -o {out}/st-hmm.csv",
    },
    Step {
        label: "stream-kalman",
        args: "filter {out}/servo.csv --filter kalman --stream -o {out}/st-kalman.csv",
    },
    Step {
        label: "axes-xyz",
        args: "filter {out}/body.csv --array {out}/body.array.toml --axes xyz --filter hmm -o {out}/xyz.csv",
    },
    Step {
        label: "axes-z-mean",
        args: "filter {out}/body.csv --array {out}/body.array.toml --filter mean -o {out}/body-z.csv",
    },
    Step {
        label: "config-hmm",
        args: "config hmm",
    },
    Step {
        label: "config-kalman",
        args: "config kalman",
    },
    Step {
        label: "config-olc",
        args: "config olc",
    },
    Step {
        label: "config-zupt",
        args: "config zupt-mean",
    },
    Step {
        label: "allan",
        args: "allan {out}/static.csv --taus decade -o {out}/allan.csv --plot {out}/allan.png",
    },
    Step {
        label: "noise",
        args: "noise {out}/static.csv --json --kalibr {out}/imu.yaml --kalman-config {out}/kalman.toml",
    },
    Step {
        label: "correlate",
        args: "correlate {out}/static.csv",
    },
    Step {
        label: "scaling",
        args: "scaling {out}/static.csv",
    },
    Step {
        label: "train",
        args: "train-motion {out}/servo.csv -o {out}/motion.json --plot {out}/motion.png",
    },
    Step {
        label: "filter-learned",
        args: "filter {out}/servo.csv --filter hmm --motion learned:{out}/motion.json -o {out}/f-learned.csv",
    },
    Step {
        label: "tune",
        args: "tune {out}/servo.csv --report {out}/tune.json -o {out}/tuned.toml",
    },
    Step {
        label: "filter-tuned",
        args: "filter {out}/servo.csv --config {out}/tuned.toml -o {out}/f-tuned.csv",
    },
    Step {
        label: "array-check",
        args: "array check {root}/arrays/mimu4444-board.toml {data}/mimu4444-array/exp2.csv",
    },
    Step {
        label: "real-mimu-hmm",
        args: "filter {data}/mimu4444-array/exp2.csv --array {root}/arrays/mimu4444-board.toml --calibration 20s --filter hmm -o {out}/mimu-hmm.csv",
    },
    Step {
        label: "real-mimu-kalman",
        args: "filter {data}/mimu4444-array/exp2.csv --array {root}/arrays/mimu4444-board.toml --calibration 20s --filter kalman -o {out}/mimu-kalman.csv",
    },
    Step {
        label: "real-adis-noise",
        args: "noise {data}/adis16405-static/session1.csv --json",
    },
    Step {
        label: "exp-fig8",
        args: "experiment {root}/experiments/paper/fig8.toml --quick -o {out}/exp-fig8",
    },
    Step {
        label: "exp-fig9",
        args: "experiment {root}/experiments/paper/fig9.toml --quick -o {out}/exp-fig9",
    },
    Step {
        label: "exp-sensitivity",
        args: "experiment {root}/experiments/paper/sensitivity.toml --quick -o {out}/exp-sensitivity",
    },
    Step {
        label: "exp-smoothing",
        args: "experiment {root}/experiments/smoothing/smoothing.toml --quick -o {out}/exp-smoothing",
    },
    Step {
        label: "exp-noscale",
        args: "experiment {root}/experiments/smoothing/no-scale-factor.toml --quick -o {out}/exp-noscale",
    },
    Step {
        label: "reproduce",
        args: "reproduce --quick --experiments {root}/experiments/paper --out {out}/reproduce",
    },
];

/// Build the `raig` binary (dev profile) and run every step into `out`.
pub fn take(out: &Path, only: Option<&str>) -> anyhow::Result<()> {
    let root = root();
    eprintln!("xtask: building raig ...");
    let status = Command::new(env!("CARGO"))
        .current_dir(&root)
        .args(["build", "--quiet", "--bin", "raig"])
        .status()?;
    if !status.success() {
        bail!("cargo build --bin raig failed");
    }
    let raig = root.join("target/debug/raig");
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let out = out.canonicalize()?;
    let data = root.join("../shared/data/real");
    for step in STEPS {
        if only.is_some_and(|o| !step.label.starts_with(o)) {
            continue;
        }
        let line = step
            .args
            .replace("{out}", &out.display().to_string())
            .replace("{root}", &root.display().to_string())
            .replace("{data}", &data.display().to_string());
        eprintln!("xtask: [{}] raig {line}", step.label);
        let started = std::time::Instant::now();
        let output = Command::new(&raig).args(line.split_whitespace()).output()?;
        if !output.status.success() {
            bail!(
                "[{}] raig {line} failed ({}):\n{}",
                step.label,
                output.status,
                String::from_utf8_lossy(&output.stderr)
            );
        }
        // Output file paths in stdout and stderr are the snapshot folder's; made relative so that
        // two folders compare.
        let folder = out.display().to_string();
        let clean = |bytes: &[u8]| String::from_utf8_lossy(bytes).replace(&folder, "{out}");
        std::fs::write(
            out.join(format!("{}.stdout", step.label)),
            clean(&output.stdout),
        )?;
        std::fs::write(
            out.join(format!("{}.stderr", step.label)),
            clean(&output.stderr),
        )?;
        eprintln!("xtask:   {:.1} s", started.elapsed().as_secs_f64());
    }
    Ok(())
}

fn files(dir: &Path) -> anyhow::Result<BTreeSet<PathBuf>> {
    let mut found = BTreeSet::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in
            std::fs::read_dir(&d).with_context(|| format!("cannot read {}", d.display()))?
        {
            let path = entry?.path();
            if path.is_dir() {
                stack.push(path);
            } else {
                found.insert(path.strip_prefix(dir)?.to_path_buf());
            }
        }
    }
    Ok(found)
}

/// What a run prints of its own wall time ("600 cases in 363.0 s", "wall time 65 s"): the
/// only bytes that may differ between two snapshots of the same behaviour.
const WALL_TIME_MARKERS: &[&str] = &["cases in ", "points in ", "wall time "];

/// A file's bytes with the snapshot folder's own path written `{out}` (outputs name their
/// inputs, e.g. `trained_from`) and wall times masked; other files as they are.
fn normalised(file: &Path, folder: &Path) -> anyhow::Result<Vec<u8>> {
    let bytes = std::fs::read(file).with_context(|| format!("cannot read {}", file.display()))?;
    let Ok(text) = String::from_utf8(bytes.clone()) else {
        return Ok(bytes);
    };
    let folder = folder.canonicalize()?.display().to_string();
    let text = text.replace(&folder, "{out}");
    let mut out = String::with_capacity(text.len());
    for line in text.split_inclusive('\n') {
        let mut line = line.to_string();
        for marker in WALL_TIME_MARKERS {
            if let Some(at) = line.find(marker) {
                let start = at + marker.len();
                let end = line[start..]
                    .find(|c: char| !(c.is_ascii_digit() || c == '.'))
                    .map_or(line.len(), |e| start + e);
                if end > start {
                    line.replace_range(start..end, "<wall time>");
                }
            }
        }
        out.push_str(&line);
    }
    Ok(out.into_bytes())
}

/// Compare two snapshot folders byte for byte (after [`normalised`]); every difference is
/// listed, and any fails.
pub fn compare(a: &Path, b: &Path) -> anyhow::Result<()> {
    let (fa, fb) = (files(a)?, files(b)?);
    let mut differ = Vec::new();
    for only in fa.symmetric_difference(&fb) {
        differ.push(format!("only in one folder: {}", only.display()));
    }
    let mut same = 0;
    for path in fa.intersection(&fb) {
        if normalised(&a.join(path), a)? == normalised(&b.join(path), b)? {
            same += 1;
        } else {
            differ.push(format!("differs: {}", path.display()));
        }
    }
    println!("{same} files identical, {} differences", differ.len());
    for line in &differ {
        println!("  {line}");
    }
    if differ.is_empty() {
        Ok(())
    } else {
        bail!("{} and {} differ", a.display(), b.display())
    }
}
