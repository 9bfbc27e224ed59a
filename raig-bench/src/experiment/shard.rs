//! Runs that shard: `--shard K/N` runs every N-th (n, run) case from the K-th (a deterministic
//! slice, so a batch-scheduler array job of N tasks covers every case once), writing its rows
//! and a `shard.json`; [`merge`] checks that the shards are one experiment's, complete and
//! distinct, and writes the same `results.csv`, `summary.*`, figure and report as an unsharded
//! run, byte for byte.

use std::path::{Path, PathBuf};
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use super::error::{ExperimentError, write_error};
use super::load::Experiment;
use super::output::{ExperimentOutput, create_output_dir};
use super::results::read_results;

/// The K-th of N shards (1 <= K <= N), written `K/N`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// K, from 1.
    pub index: usize,
    /// N.
    pub count: usize,
}

impl Shard {
    /// Whether this shard runs case number `case` (from 0).
    pub fn takes(&self, case: usize) -> bool {
        case % self.count == self.index - 1
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl FromStr for Shard {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, String> {
        let expected = "expected K/N with whole numbers 1 <= K <= N, e.g. 2/8 (a Slurm array job: --shard $((SLURM_ARRAY_TASK_ID+1))/$SLURM_ARRAY_TASK_COUNT)";
        let (k, n) = text
            .split_once('/')
            .ok_or_else(|| format!("shard `{text}`: {expected}"))?;
        let parse = |s: &str| s.trim().parse::<usize>();
        match (parse(k), parse(n)) {
            (Ok(index), Ok(count)) if index >= 1 && index <= count => Ok(Self { index, count }),
            _ => Err(format!("shard `{text}`: {expected}")),
        }
    }
}

/// What a shard's folder says of it (`shard.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShardManifest {
    /// The experiment's name.
    pub experiment: String,
    /// The experiment file, absolute.
    pub path: PathBuf,
    /// Its text (a merge refuses shards of different texts).
    pub text: String,
    /// Whether `--quick` applied.
    pub quick: bool,
    /// Which shard.
    pub shard: Shard,
    /// Result rows written.
    pub rows: usize,
    /// Files the `[[learn]]` entries wrote (copied by the merge).
    pub learned: Vec<String>,
}

impl ShardManifest {
    pub(super) fn new(
        experiment: &Experiment,
        shard: Shard,
        rows: usize,
        learned: Vec<String>,
    ) -> Self {
        Self {
            experiment: experiment.file.name.clone(),
            path: std::path::absolute(&experiment.path).unwrap_or_else(|_| experiment.path.clone()),
            text: experiment.text.clone(),
            quick: experiment.quick,
            shard,
            rows,
            learned,
        }
    }

    pub(super) fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a manifest serialises")
    }

    fn read(dir: &Path) -> Result<Self, ExperimentError> {
        let path = dir.join("shard.json");
        let text = std::fs::read_to_string(&path).map_err(|source| ExperimentError::Read {
            path: format!(
                "{} (is it the output folder of `raig experiment --shard`?)",
                path.display()
            ),
            source,
        })?;
        serde_json::from_str(&text).map_err(|e| ExperimentError::Invalid {
            path: path.display().to_string(),
            message: e.to_string(),
        })
    }
}

/// Whether `a` and `b` name one folder (through symlinks or another spelling).
fn same_folder(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    }
}

/// Merge the shard folders `dirs` into `out_dir`: every shard of one experiment (same file
/// text and `--quick`), each once. Writes what an unsharded run writes.
pub fn merge(dirs: &[PathBuf], out_dir: &Path) -> Result<ExperimentOutput, ExperimentError> {
    let refuse = |path: &Path, message: String| ExperimentError::Invalid {
        path: path.display().to_string(),
        message,
    };
    let first_dir = dirs
        .first()
        .ok_or_else(|| refuse(out_dir, "merge: expected at least one shard folder".into()))?;
    // The output must be none of the shards: writing it would overwrite a shard's results.
    for dir in dirs {
        if same_folder(dir, out_dir) {
            return Err(refuse(
                out_dir,
                format!(
                    "merge: the output folder is the shard folder {}; give a new folder with -o (merging writes results.csv there, which would overwrite the shard's)",
                    dir.display()
                ),
            ));
        }
    }
    let manifests = dirs
        .iter()
        .map(|d| ShardManifest::read(d))
        .collect::<Result<Vec<_>, _>>()?;
    let first = &manifests[0];
    let count = first.shard.count;
    let mut seen = vec![None; count];
    for (dir, m) in dirs.iter().zip(&manifests) {
        if m.text != first.text || m.quick != first.quick || m.experiment != first.experiment {
            let mut differs = Vec::new();
            if m.experiment != first.experiment {
                differs.push(format!(
                    "the name (`{}` against `{}`)",
                    m.experiment, first.experiment
                ));
            }
            if m.quick != first.quick {
                differs.push("--quick (given for one, not for the other)".to_string());
            }
            if m.text != first.text {
                let line = m
                    .text
                    .lines()
                    .zip(first.text.lines())
                    .position(|(a, b)| a != b)
                    .unwrap_or_else(|| m.text.lines().count().min(first.text.lines().count()));
                differs.push(format!(
                    "the experiment file's text (first difference on line {})",
                    line + 1
                ));
            }
            return Err(refuse(
                dir,
                format!(
                    "shard of a different experiment: `{}` ({}) and {} differ in {}",
                    m.experiment,
                    m.path.display(),
                    first_dir.display(),
                    differs.join(", ")
                ),
            ));
        }
        if m.shard.count != count {
            return Err(refuse(
                dir,
                format!(
                    "shard {} of a split into {count}: the shards disagree on N",
                    m.shard
                ),
            ));
        }
        if let Some(other) = seen[m.shard.index - 1].replace(dir) {
            return Err(refuse(
                dir,
                format!("shard {} given twice (also {})", m.shard, other.display()),
            ));
        }
    }
    let missing: Vec<String> = (1..=count)
        .filter(|k| seen[k - 1].is_none())
        .map(|k| format!("{k}/{count}"))
        .collect();
    if !missing.is_empty() {
        return Err(refuse(
            out_dir,
            format!("merge: missing shard(s) {}", missing.join(", ")),
        ));
    }
    let current = std::fs::read_to_string(&first.path).unwrap_or_default();
    if current != first.text {
        return Err(refuse(
            &first.path,
            "the experiment file changed (or moved) since the shards ran; merge needs the file they ran".into(),
        ));
    }
    let experiment = Experiment::load(&first.path, first.quick, out_dir)?;
    create_output_dir(out_dir)?;
    let mut rows = Vec::new();
    for (dir, m) in dirs.iter().zip(&manifests) {
        let path = dir.join("results.csv");
        let shard_rows = read_results(&path).map_err(|m| refuse(&path, m))?;
        if shard_rows.len() != m.rows {
            return Err(refuse(
                &path,
                format!("{} rows, shard.json says {}", shard_rows.len(), m.rows),
            ));
        }
        rows.extend(shard_rows);
    }
    let mut figures = Vec::new();
    for name in &first.learned {
        let from = first_dir.join(name);
        let to = out_dir.join(name);
        if from != to {
            std::fs::copy(&from, &to).map_err(|e| write_error(&to, e))?;
        }
        if name.ends_with(".png") {
            figures.push(name.clone());
        }
    }
    experiment.finish(rows, figures, 0.0)
}
