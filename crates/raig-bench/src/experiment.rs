//! Declarative experiments: a TOML file names the data (a simulator preset or a recording),
//! the protocol (period, runs, gyro counts, segments, calibration, seed), motion models to learn
//! first, the filters to compare (label + full filter config) and the claims to check; the
//! runner executes every (n, run, filter) case in parallel and writes `results.csv`,
//! `summary.csv`, `summary.json`, a PNG and `REPORT.md`.
//!
//! Everything that can be checked is checked before any work starts: unknown keys, missing
//! files, filters that do not build for a gyro count, runs that do not fit in the data.

use std::collections::{BTreeMap, BTreeSet};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};
use raig_core::config::{BuildContext, FilterConfig};
use raig_core::{RateSampling, Recording, Seconds};
use raig_io::ColumnSelection;
use raig_io::sim::SimConfig;
use raig_models::LearnedMotion;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::plot::{Figure, Series, Style, learned_motion_map};
use crate::protocol::{
    Protocol, ProtocolError, RunResult, SegmentChoice, SubsetChoice, check_fits, run_case_group,
};

/// Why an experiment cannot be loaded or run. Messages name the file and the key.
#[derive(Debug, Error)]
pub enum ExperimentError {
    /// The file cannot be read.
    #[error("{path}: cannot read: {source}")]
    Read {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The file does not parse or a value is wrong; `key` names where.
    #[error("{path}: {message}")]
    Invalid {
        /// The file.
        path: String,
        /// What is wrong, with the key.
        message: String,
    },
    /// A run failed.
    #[error("{path}: {source}")]
    Protocol {
        /// The file.
        path: String,
        /// The cause.
        source: ProtocolError,
    },
    /// Output could not be written.
    #[error("{path}: cannot write: {message}")]
    Write {
        /// The output file.
        path: String,
        /// The cause.
        message: String,
    },
}

/// Where an experiment's data comes from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "kebab-case", deny_unknown_fields)]
pub enum DataSource {
    /// The built-in simulator of the paper's testbed.
    Simulator {
        /// A preset (`paper-servo`, `paper-static`); default `paper-servo`.
        #[serde(default = "default_preset")]
        preset: String,
        /// A full simulator config file (TOML, as `raig simulate --print-config` writes)
        /// instead of the preset; relative to the experiment file.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        config: Option<PathBuf>,
        /// Length of the recording.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        duration: Option<Seconds>,
        /// Simulator seed.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        seed: Option<u64>,
        /// Gyros simulated.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        n_gyros: Option<usize>,
        /// Logged sample rate, Hz.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        log_rate_hz: Option<f64>,
    },
    /// A recording (CSV, or .npy with its sidecar) with ground truth.
    Recording {
        /// The file, relative to the experiment file.
        path: PathBuf,
        /// Time column.
        #[serde(default = "default_time")]
        time: String,
        /// Gyro columns (names or globs); empty: all but time and truth.
        #[serde(default)]
        gyros: Vec<String>,
        /// Factor into deg/s.
        #[serde(default = "default_scale")]
        scale: f64,
        /// Truth rate column.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        truth_rate: Option<String>,
        /// Truth heading column (needed for heading errors).
        truth_heading: String,
    },
}

fn default_preset() -> String {
    "paper-servo".into()
}
fn default_time() -> String {
    "t_s".into()
}
fn default_scale() -> f64 {
    1.0
}

impl DataSource {
    /// The simulator config this source stands for (None for a recording).
    pub fn sim_config(&self, base_dir: &Path) -> Result<Option<SimConfig>, String> {
        match self {
            Self::Simulator {
                preset,
                config,
                duration,
                seed,
                n_gyros,
                log_rate_hz,
            } => {
                let mut sim = match config {
                    Some(path) => {
                        let path = base_dir.join(path);
                        let text = std::fs::read_to_string(&path).map_err(|e| {
                            format!("data.config: cannot read {}: {e}", path.display())
                        })?;
                        raig_core::config::from_toml_str::<SimConfig>(
                            &text,
                            &path.display().to_string(),
                        )
                        .map_err(|e| format!("data.config: {e}"))?
                    }
                    None => SimConfig::preset(preset).map_err(|e| format!("data.preset: {e}"))?,
                };
                if let Some(d) = duration {
                    sim.duration = *d;
                }
                if let Some(s) = seed {
                    sim.seed = *s;
                }
                if let Some(n) = n_gyros {
                    sim.n_gyros = *n;
                }
                if let Some(r) = log_rate_hz {
                    sim.log_rate_hz = *r;
                }
                raig_core::Validate::validate(&sim).map_err(|e| format!("data: {e}"))?;
                Ok(Some(sim))
            }
            Self::Recording { path, .. } => {
                let path = base_dir.join(path);
                if !path.is_file() {
                    return Err(format!("data.path: no such file {}", path.display()));
                }
                Ok(None)
            }
        }
    }

    /// Produce the recording (simulate or read).
    pub fn load(&self, base_dir: &Path) -> Result<Recording, String> {
        match (self.sim_config(base_dir)?, self) {
            (Some(sim), _) => raig_io::sim::simulate(sim).map_err(|e| format!("data: {e}")),
            (
                None,
                Self::Recording {
                    path,
                    time,
                    gyros,
                    scale,
                    truth_rate,
                    truth_heading,
                },
            ) => {
                let selection = ColumnSelection {
                    time: time.clone(),
                    gyros: gyros.clone(),
                    scale: *scale,
                    truth_rate: truth_rate.clone(),
                    truth_heading: Some(truth_heading.clone()),
                };
                raig_io::read_recording(&base_dir.join(path), &selection)
                    .map(|(r, _)| r)
                    .map_err(|e| format!("data: {e}"))
            }
            _ => unreachable!("a simulator source has a sim config"),
        }
    }
}

/// How runs are drawn.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProtocolSpec {
    /// Integration period of each run (`10min`, `1h`).
    pub period: Seconds,
    /// Runs per gyro count.
    pub runs: usize,
    /// The gyro counts to sweep.
    pub n: Vec<usize>,
    /// Calibration segment just before each run.
    #[serde(default = "default_calibration")]
    pub calibration: Seconds,
    /// Seed of the run draws.
    #[serde(default)]
    pub seed: u64,
    /// How logged rates relate to motion: `interval-mean` (the simulator, integrating
    /// loggers) or `instantaneous`.
    #[serde(default = "default_sampling")]
    pub sampling: String,
    /// Where runs start: `random` or `sequential`.
    #[serde(default)]
    pub segments: SegmentChoice,
    /// Which gyros a run uses: `random` or `first`.
    #[serde(default)]
    pub gyro_subsets: SubsetChoice,
    /// Run even when the memory estimate exceeds the 8 GB cap (the CLI's `--allow-large`).
    #[serde(default)]
    pub allow_large: bool,
}

fn default_calibration() -> Seconds {
    Seconds(30.0)
}
fn default_sampling() -> String {
    "interval-mean".into()
}

/// A motion model to learn before the runs, from the truth of a separate recording.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LearnSpec {
    /// File name of the model in the output folder; a filter's `motion.path` naming it uses it.
    pub output: String,
    /// The training data (needs a truth rate).
    pub data: DataSource,
    /// Histogram bin width, deg/s.
    #[serde(default = "default_bin")]
    pub bin_dps: f64,
    /// Regularising Gaussian kernel, deg/s.
    #[serde(default = "default_kernel")]
    pub kernel_dps: f64,
}

fn default_bin() -> f64 {
    1.0
}
fn default_kernel() -> f64 {
    2.0
}

/// One compared filter as written in the file.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FilterEntry {
    /// Label in tables and figures.
    pub label: String,
    /// The full filter config (`type = "hmm"` and its models).
    pub config: toml::Value,
}

/// A claim to check against the summary.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Claim {
    /// `filter`'s error at least `at_least` (a fraction) below `against`'s at every n >= `n_min`.
    Reduction {
        /// What the paper says.
        paper: String,
        /// The filter.
        filter: String,
        /// The reference filter.
        against: String,
        /// Smallest n the claim covers.
        #[serde(default = "one")]
        n_min: usize,
        /// Required reduction, fraction.
        at_least: f64,
    },
    /// `filter`'s error within `tolerance` (fraction) of `against`'s at every n >= `n_min`.
    Within {
        /// What the paper says.
        paper: String,
        /// The filter.
        filter: String,
        /// The reference filter.
        against: String,
        /// Smallest n the claim covers.
        #[serde(default = "one")]
        n_min: usize,
        /// Allowed relative difference.
        tolerance: f64,
    },
    /// `filter` improves by at most `max_improvement` (fraction) from `from_n` to `to_n`.
    Flattening {
        /// What the paper says.
        paper: String,
        /// The filter.
        filter: String,
        /// From this n...
        from_n: usize,
        /// ...to this n.
        to_n: usize,
        /// Largest improvement that still counts as flat.
        max_improvement: f64,
    },
}

fn one() -> usize {
    1
}

/// Overrides applied by `--quick`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QuickSpec {
    /// Recording length.
    #[serde(default)]
    pub duration: Option<Seconds>,
    /// Integration period.
    #[serde(default)]
    pub period: Option<Seconds>,
    /// Runs per n.
    #[serde(default)]
    pub runs: Option<usize>,
    /// Gyro counts.
    #[serde(default)]
    pub n: Option<Vec<usize>>,
    /// Training-data length of every `[[learn]]`.
    #[serde(default)]
    pub learn_duration: Option<Seconds>,
}

/// An experiment file.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExperimentFile {
    /// Short name (file names, report headings).
    pub name: String,
    /// One line saying what is compared.
    #[serde(default)]
    pub title: String,
    /// The data.
    pub data: DataSource,
    /// The protocol.
    pub protocol: ProtocolSpec,
    /// Motion models learned first.
    #[serde(default)]
    pub learn: Vec<LearnSpec>,
    /// The filters.
    pub filters: Vec<FilterEntry>,
    /// Label of the filter reductions are reported against; default the first.
    #[serde(default)]
    pub baseline: Option<String>,
    /// Claims to check.
    #[serde(default)]
    pub claims: Vec<Claim>,
    /// `--quick` overrides.
    #[serde(default)]
    pub quick: Option<QuickSpec>,
}

/// A loaded, validated experiment.
#[derive(Debug)]
pub struct Experiment {
    /// The file as parsed (after `--quick`).
    pub file: ExperimentFile,
    /// Labels and built-ready configs, in file order.
    pub filters: Vec<(String, Box<dyn FilterConfig>)>,
    /// The experiment file.
    pub path: PathBuf,
    /// The file's text.
    pub text: String,
    /// Whether `--quick` applied.
    pub quick: bool,
    out_dir: PathBuf,
}

/// Per (filter, n) statistics.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SummaryRow {
    /// Filter label.
    pub filter: String,
    /// Gyros.
    pub n: usize,
    /// Runs.
    pub runs: usize,
    /// Mean absolute heading error, deg.
    pub mean_abs_error_deg: f64,
    /// Its standard error, deg.
    pub standard_error_deg: f64,
    /// Median absolute heading error, deg.
    pub median_abs_error_deg: f64,
    /// RMS heading error, deg.
    pub rms_error_deg: f64,
    /// `1 - mean / baseline mean` (fraction), against `baseline`.
    pub reduction_vs_baseline: f64,
    /// The baseline's label.
    pub baseline: String,
}

/// A checked claim.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ClaimResult {
    /// The claim in words.
    pub claim: String,
    /// The paper's value.
    pub paper: String,
    /// raig's value.
    pub raig: String,
    /// Whether it holds.
    pub holds: bool,
}

/// What a finished experiment produced.
#[derive(Clone, Debug, Serialize)]
pub struct ExperimentOutput {
    /// Name.
    pub name: String,
    /// Title.
    pub title: String,
    /// Summary rows (filter order, then n).
    pub summary: Vec<SummaryRow>,
    /// Claims.
    pub claims: Vec<ClaimResult>,
    /// Figures written (file names in the output folder).
    pub figures: Vec<String>,
    /// Wall time, s.
    pub wall_s: f64,
    /// Cases run.
    pub cases: usize,
}

fn invalid(path: &Path, message: impl Into<String>) -> ExperimentError {
    ExperimentError::Invalid {
        path: path.display().to_string(),
        message: message.into(),
    }
}

/// Rewrite `path` of every `type = "learned"` table: names of `[[learn]]` outputs go to the
/// output folder, other paths are relative to the experiment file and must exist.
fn resolve_learned_paths(
    value: &mut toml::Value,
    key: &str,
    learned: &BTreeSet<String>,
    base_dir: &Path,
    out_dir: &Path,
) -> Result<(), String> {
    if let toml::Value::Table(table) = value {
        if table.get("type").and_then(|t| t.as_str()) == Some("learned")
            && let Some(toml::Value::String(p)) = table.get("path").cloned()
        {
            let resolved = if learned.contains(&p) {
                out_dir.join(&p)
            } else {
                let candidate = base_dir.join(&p);
                if !candidate.is_file() {
                    return Err(format!(
                        "{key}.path: no such file {} (nor a [[learn]] output of that name)",
                        candidate.display()
                    ));
                }
                candidate
            };
            table.insert(
                "path".into(),
                toml::Value::String(resolved.display().to_string()),
            );
        }
        for (name, inner) in table.iter_mut() {
            resolve_learned_paths(inner, &format!("{key}.{name}"), learned, base_dir, out_dir)?;
        }
    }
    Ok(())
}

fn sampling_of(text: &str) -> Option<RateSampling> {
    match text {
        "interval-mean" => Some(RateSampling::IntervalMean),
        "instantaneous" => Some(RateSampling::Instantaneous),
        _ => None,
    }
}

impl Experiment {
    /// Read and validate `path`; `out_dir` is where learned models will be written.
    pub fn load(path: &Path, quick: bool, out_dir: &Path) -> Result<Self, ExperimentError> {
        Self::load_with(path, quick, out_dir, false)
    }

    /// [`Self::load`], `allow_large` lifting the memory cap as `protocol.allow_large` does.
    pub fn load_with(
        path: &Path,
        quick: bool,
        out_dir: &Path,
        allow_large: bool,
    ) -> Result<Self, ExperimentError> {
        let text = std::fs::read_to_string(path).map_err(|source| ExperimentError::Read {
            path: path.display().to_string(),
            source,
        })?;
        let mut file: ExperimentFile = toml::from_str(&text)
            .map_err(|e| invalid(path, e.to_string().trim_end().to_string()))?;
        let base_dir = path.parent().unwrap_or(Path::new(".")).to_path_buf();
        if quick && let Some(q) = file.quick.clone() {
            if let (Some(d), DataSource::Simulator { duration, .. }) = (q.duration, &mut file.data)
            {
                *duration = Some(d);
            }
            if let Some(p) = q.period {
                file.protocol.period = p;
            }
            if let Some(r) = q.runs {
                file.protocol.runs = r;
            }
            if let Some(n) = q.n {
                file.protocol.n = n;
            }
            if let Some(d) = q.learn_duration {
                for l in &mut file.learn {
                    if let DataSource::Simulator { duration, .. } = &mut l.data {
                        *duration = Some(d);
                    }
                }
            }
        }
        let p = &file.protocol;
        if file.name.trim().is_empty() {
            return Err(invalid(path, "name: expected a non-empty name"));
        }
        if p.runs == 0 {
            return Err(invalid(path, "protocol.runs: expected at least 1 run"));
        }
        if p.n.is_empty() || p.n.contains(&0) {
            return Err(invalid(
                path,
                format!("protocol.n: expected gyro counts >= 1, found {:?}", p.n),
            ));
        }
        if p.period.as_secs().is_nan() || p.period.as_secs() <= 0.0 {
            return Err(invalid(
                path,
                "protocol.period: expected a positive duration",
            ));
        }
        if p.calibration.as_secs().is_nan() || p.calibration.as_secs() <= 0.0 {
            return Err(invalid(
                path,
                "protocol.calibration: expected a positive duration",
            ));
        }
        if sampling_of(&p.sampling).is_none() {
            return Err(invalid(
                path,
                format!(
                    "protocol.sampling: expected interval-mean or instantaneous, found `{}`",
                    p.sampling
                ),
            ));
        }
        if file.filters.is_empty() {
            return Err(invalid(
                path,
                "filters: expected at least one [[filters]] entry",
            ));
        }
        let mut labels = BTreeSet::new();
        for f in &file.filters {
            if !labels.insert(f.label.clone()) {
                return Err(invalid(
                    path,
                    format!("filters: the label `{}` is used twice", f.label),
                ));
            }
        }
        let known = |label: &str, key: &str| -> Result<(), ExperimentError> {
            if labels.contains(label) {
                Ok(())
            } else {
                Err(invalid(
                    path,
                    format!(
                        "{key}: no filter labelled `{label}`; the labels are {}",
                        labels.iter().cloned().collect::<Vec<_>>().join(", ")
                    ),
                ))
            }
        };
        if let Some(b) = &file.baseline {
            known(b, "baseline")?;
        }
        for (i, claim) in file.claims.iter().enumerate() {
            let key = format!("claims[{i}]");
            match claim {
                Claim::Reduction {
                    filter, against, ..
                }
                | Claim::Within {
                    filter, against, ..
                } => {
                    known(filter, &format!("{key}.filter"))?;
                    known(against, &format!("{key}.against"))?;
                }
                Claim::Flattening {
                    filter,
                    from_n,
                    to_n,
                    ..
                } => {
                    known(filter, &format!("{key}.filter"))?;
                    for (k, n) in [("from_n", from_n), ("to_n", to_n)] {
                        if !file.protocol.n.contains(n) {
                            return Err(invalid(
                                path,
                                format!("{key}.{k}: n = {n} is not in protocol.n"),
                            ));
                        }
                    }
                }
            }
        }
        // Data: presets, config files, recording paths; the protocol must fit.
        let sim = file
            .data
            .sim_config(&base_dir)
            .map_err(|m| invalid(path, m))?;
        if let Some(sim) = &sim {
            let needed = match p.segments {
                SegmentChoice::Random => p.calibration.as_secs() + p.period.as_secs(),
                SegmentChoice::Sequential => {
                    (p.calibration.as_secs() + p.period.as_secs()) * p.runs as f64
                }
            };
            if needed > sim.duration.as_secs() {
                return Err(invalid(
                    path,
                    format!(
                        "protocol: runs need {needed} s of data (calibration + period{}), data.duration is {} s",
                        if p.segments == SegmentChoice::Sequential {
                            ", times runs for sequential segments"
                        } else {
                            ""
                        },
                        sim.duration.as_secs()
                    ),
                ));
            }
            if let Some(n) = p.n.iter().find(|n| **n > sim.n_gyros) {
                return Err(invalid(
                    path,
                    format!(
                        "protocol.n: n = {n} gyros asked for, the data has {}",
                        sim.n_gyros
                    ),
                ));
            }
        }
        // Caps before work: the data held in memory, the learning data, and the cases.
        let cases = p.n.len() as f64 * p.runs as f64 * file.filters.len() as f64;
        let mut estimate = cases * 512.0;
        let mut what = format!(
            "{} runs x {} gyro counts x {} filters",
            p.runs,
            p.n.len(),
            file.filters.len()
        );
        if let Some(sim) = &sim {
            estimate += sim.memory_estimate_bytes();
            what.push_str(&format!(" on {}", sim.size_description()));
        }
        for l in &file.learn {
            if let Ok(Some(sim)) = l.data.sim_config(&base_dir) {
                estimate += sim.memory_estimate_bytes();
            }
        }
        raig_core::budget::check(
            what,
            estimate,
            raig_core::budget::Resource::Memory,
            allow_large || p.allow_large,
            "reduce protocol.runs or data.duration, or set protocol.allow_large = true (raig experiment --allow-large)",
        )
        .map_err(|e| invalid(path, format!("protocol: {e}")))?;
        let mut learned = BTreeSet::new();
        for (i, l) in file.learn.iter().enumerate() {
            if l.output.contains('/') || l.output.is_empty() || !learned.insert(l.output.clone()) {
                return Err(invalid(
                    path,
                    format!(
                        "learn[{i}].output: expected a unique plain file name, found `{}`",
                        l.output
                    ),
                ));
            }
            l.data
                .sim_config(&base_dir)
                .map_err(|m| invalid(path, format!("learn[{i}].{m}")))?;
        }
        let mut filters = Vec::new();
        for (i, entry) in file.filters.iter().enumerate() {
            let key = format!("filters[{i}] (`{}`).config", entry.label);
            let mut value = entry.config.clone();
            resolve_learned_paths(&mut value, &key, &learned, &base_dir, out_dir)
                .map_err(|m| invalid(path, m))?;
            let config: Box<dyn FilterConfig> = value
                .try_into()
                .map_err(|e: toml::de::Error| invalid(path, format!("{key}: {}", e.message())))?;
            config
                .validate()
                .map_err(|e| invalid(path, format!("{key}: {e}")))?;
            filters.push((entry.label.clone(), config));
        }
        Ok(Self {
            file,
            filters,
            path: path.to_path_buf(),
            text,
            quick,
            out_dir: out_dir.to_path_buf(),
        })
    }

    fn base_dir(&self) -> PathBuf {
        self.path.parent().unwrap_or(Path::new(".")).to_path_buf()
    }

    fn baseline(&self) -> String {
        self.file
            .baseline
            .clone()
            .unwrap_or_else(|| self.filters[0].0.clone())
    }

    fn protocol(&self) -> Protocol {
        let p = &self.file.protocol;
        Protocol {
            period_s: p.period.as_secs(),
            calibration_s: p.calibration.as_secs(),
            runs: p.runs,
            seed: p.seed,
            sampling: sampling_of(&p.sampling).expect("validated on load"),
            segments: p.segments,
            gyro_subsets: p.gyro_subsets,
        }
    }

    fn error(&self, message: impl Into<String>) -> ExperimentError {
        invalid(&self.path, message)
    }

    /// Learn the `[[learn]]` models into the output folder (with a PNG each, Fig. 7).
    fn learn(&self) -> Result<Vec<String>, ExperimentError> {
        let mut figures = Vec::new();
        for (i, l) in self.file.learn.iter().enumerate() {
            eprintln!("{}: learning {} ...", self.file.name, l.output);
            let rec = l
                .data
                .load(&self.base_dir())
                .map_err(|m| self.error(format!("learn[{i}].{m}")))?;
            let truth = rec.truth_rate_dps().ok_or_else(|| {
                self.error(format!(
                    "learn[{i}].data: the training data has no truth rate"
                ))
            })?;
            let model = LearnedMotion::train(
                truth,
                raig_core::RateGrid::default(),
                l.bin_dps,
                l.kernel_dps,
                &format!("{} learn[{i}]", self.file.name),
            )
            .map_err(|e| self.error(format!("learn[{i}]: {e}")))?;
            let out = self.out_dir.join(&l.output);
            model.save(&out).map_err(|e| ExperimentError::Write {
                path: out.display().to_string(),
                message: e.to_string(),
            })?;
            let png = format!(
                "{}.png",
                l.output.trim_end_matches(".json").trim_end_matches(".toml")
            );
            learned_motion_map(&self.out_dir.join(&png), &model).map_err(|e| {
                ExperimentError::Write {
                    path: png.clone(),
                    message: e.to_string(),
                }
            })?;
            figures.push(png);
        }
        Ok(figures)
    }

    /// Run every case and write the outputs into the output folder.
    pub fn run(&self) -> Result<ExperimentOutput, ExperimentError> {
        let started = Instant::now();
        let out_dir = &self.out_dir;
        std::fs::create_dir_all(out_dir).map_err(|e| ExperimentError::Write {
            path: out_dir.display().to_string(),
            message: e.to_string(),
        })?;
        let mut figures = self.learn()?;
        eprintln!("{}: preparing the data ...", self.file.name);
        let recording = self
            .file
            .data
            .load(&self.base_dir())
            .map_err(|m| self.error(m))?;
        let protocol = self.protocol();
        let dt = recording.sample_period_s().unwrap_or(f64::NAN);
        // Everything builds and fits before the first case runs.
        for &n in &self.file.protocol.n {
            check_fits(&recording, &protocol, n).map_err(|source| ExperimentError::Protocol {
                path: self.path.display().to_string(),
                source,
            })?;
            for (label, config) in &self.filters {
                config
                    .build(&BuildContext::new(n, dt))
                    .map_err(|e| self.error(format!("filters (`{label}`): at n = {n}: {e}")))?;
            }
        }
        if recording.truth_heading_deg().is_none() {
            return Err(self.error("data: the recording has no truth heading"));
        }
        let groups: Vec<(usize, usize)> = self
            .file
            .protocol
            .n
            .iter()
            .flat_map(|&n| (0..protocol.runs).map(move |r| (n, r)))
            .collect();
        let configs: Vec<&dyn FilterConfig> =
            self.filters.iter().map(|(_, c)| c.as_ref()).collect();
        let labels: Vec<String> = self.filters.iter().map(|(l, _)| l.clone()).collect();
        let total = groups.len() * configs.len();
        let bar = ProgressBar::new(total as u64);
        bar.set_style(
            ProgressStyle::with_template(&format!(
                "{} {{bar:40}} {{pos}}/{{len}} cases, {{elapsed_precise}} elapsed, eta {{eta_precise}}",
                self.file.name
            ))
            .expect("a valid template"),
        );
        let partial_path = out_dir.join("results.partial.csv");
        let partial = std::fs::File::create(&partial_path).map_err(|e| ExperimentError::Write {
            path: partial_path.display().to_string(),
            message: e.to_string(),
        })?;
        let partial = Mutex::new(std::io::BufWriter::new(partial));
        {
            let mut w = partial.lock().expect("not poisoned");
            let _ = writeln!(
                w,
                "filter,n,run,start_frame,heading_error_deg,signed_error_deg"
            );
        }
        let results: Result<Vec<Vec<RunResult>>, ProtocolError> = groups
            .par_iter()
            .map(|&(n, run)| {
                let group = run_case_group(&recording, &configs, &protocol, n, run)?;
                let mut w = partial.lock().expect("not poisoned");
                for (label, r) in labels.iter().zip(&group) {
                    let _ = writeln!(
                        w,
                        "{},{},{},{},{},{}",
                        csv_field(label),
                        r.n,
                        r.run,
                        r.start_frame,
                        r.heading_error_deg,
                        r.signed_error_deg
                    );
                }
                let _ = w.flush();
                drop(w);
                bar.inc(group.len() as u64);
                Ok(group)
            })
            .collect();
        bar.finish_and_clear();
        let results = results.map_err(|source| ExperimentError::Protocol {
            path: self.path.display().to_string(),
            source,
        })?;
        // Deterministic order: filter, n, run.
        let mut rows: Vec<(usize, &RunResult)> =
            results.iter().flat_map(|g| g.iter().enumerate()).collect();
        rows.sort_by_key(|(f, r)| (*f, self.n_index(r.n), r.run));
        self.write_results(&rows, &labels, recording.time_s())?;
        let _ = std::fs::remove_file(&partial_path);
        let summary = self.summarise(&rows, &labels);
        let claims = self.check_claims(&summary);
        figures.push(self.write_figure(&summary, &labels)?);
        let wall_s = started.elapsed().as_secs_f64();
        let output = ExperimentOutput {
            name: self.file.name.clone(),
            title: self.file.title.clone(),
            summary,
            claims,
            figures,
            wall_s,
            cases: total,
        };
        self.write_summary(&output)?;
        self.write_report(&output)?;
        Ok(output)
    }

    fn n_index(&self, n: usize) -> usize {
        self.file
            .protocol
            .n
            .iter()
            .position(|x| *x == n)
            .unwrap_or(usize::MAX)
    }

    fn write_file(&self, name: &str, text: &str) -> Result<(), ExperimentError> {
        let path = self.out_dir.join(name);
        std::fs::write(&path, text).map_err(|e| ExperimentError::Write {
            path: path.display().to_string(),
            message: e.to_string(),
        })
    }

    fn write_results(
        &self,
        rows: &[(usize, &RunResult)],
        labels: &[String],
        time_s: &[f64],
    ) -> Result<(), ExperimentError> {
        let diag_names: BTreeSet<&String> = rows
            .iter()
            .flat_map(|(_, r)| r.diagnostics.keys())
            .collect();
        let mut text = String::from(
            "filter,n,run,start_frame,start_s,gyros,heading_error_deg,signed_error_deg",
        );
        for d in &diag_names {
            text.push_str(&format!(",diag_{d}"));
        }
        text.push('\n');
        for (f, r) in rows {
            let gyros: Vec<String> = r.gyros.iter().map(|g| g.to_string()).collect();
            text.push_str(&format!(
                "{},{},{},{},{},{},{},{}",
                csv_field(&labels[*f]),
                r.n,
                r.run,
                r.start_frame,
                time_s[r.start_frame],
                gyros.join(" "),
                r.heading_error_deg,
                r.signed_error_deg
            ));
            for d in &diag_names {
                text.push(',');
                if let Some(v) = r.diagnostics.get(*d) {
                    text.push_str(&v.to_string());
                }
            }
            text.push('\n');
        }
        self.write_file("results.csv", &text)
    }

    fn summarise(&self, rows: &[(usize, &RunResult)], labels: &[String]) -> Vec<SummaryRow> {
        let mut by: BTreeMap<(usize, usize), Vec<f64>> = BTreeMap::new();
        for (f, r) in rows {
            by.entry((*f, self.n_index(r.n)))
                .or_default()
                .push(r.heading_error_deg);
        }
        let baseline = self.baseline();
        let base_index = labels.iter().position(|l| *l == baseline).unwrap_or(0);
        let mean_of = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        let mut out = Vec::new();
        for ((f, ni), errors) in &by {
            let k = errors.len() as f64;
            let mean = mean_of(errors);
            let var = errors.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / (k - 1.0).max(1.0);
            let mut sorted = errors.clone();
            sorted.sort_by(f64::total_cmp);
            let median = if sorted.len() % 2 == 1 {
                sorted[sorted.len() / 2]
            } else {
                0.5 * (sorted[sorted.len() / 2 - 1] + sorted[sorted.len() / 2])
            };
            let base_mean = by.get(&(base_index, *ni)).map_or(f64::NAN, |v| mean_of(v));
            out.push(SummaryRow {
                filter: labels[*f].clone(),
                n: self.file.protocol.n[*ni],
                runs: errors.len(),
                mean_abs_error_deg: mean,
                standard_error_deg: (var / k).sqrt(),
                median_abs_error_deg: median,
                rms_error_deg: (errors.iter().map(|e| e * e).sum::<f64>() / k).sqrt(),
                reduction_vs_baseline: 1.0 - mean / base_mean,
                baseline: baseline.clone(),
            });
        }
        out
    }

    fn check_claims(&self, summary: &[SummaryRow]) -> Vec<ClaimResult> {
        let error = |filter: &str, n: usize| {
            summary
                .iter()
                .find(|r| r.filter == filter && r.n == n)
                .map_or(f64::NAN, |r| r.mean_abs_error_deg)
        };
        let ns = &self.file.protocol.n;
        self.file
            .claims
            .iter()
            .map(|claim| match claim {
                Claim::Reduction {
                    paper,
                    filter,
                    against,
                    n_min,
                    at_least,
                } => {
                    let values: Vec<(usize, f64)> = ns
                        .iter()
                        .filter(|n| **n >= *n_min)
                        .map(|&n| (n, 1.0 - error(filter, n) / error(against, n)))
                        .collect();
                    ClaimResult {
                        claim: format!(
                            "`{filter}` at least {:.0}% below `{against}` for n >= {n_min}",
                            100.0 * at_least
                        ),
                        paper: paper.clone(),
                        raig: values
                            .iter()
                            .map(|(n, v)| format!("n={n}: {:.0}%", 100.0 * v))
                            .collect::<Vec<_>>()
                            .join(", "),
                        holds: !values.is_empty() && values.iter().all(|(_, v)| *v >= *at_least),
                    }
                }
                Claim::Within {
                    paper,
                    filter,
                    against,
                    n_min,
                    tolerance,
                } => {
                    let values: Vec<(usize, f64)> = ns
                        .iter()
                        .filter(|n| **n >= *n_min)
                        .map(|&n| (n, error(filter, n) / error(against, n) - 1.0))
                        .collect();
                    ClaimResult {
                        claim: format!(
                            "`{filter}` within {:.0}% of `{against}` for n >= {n_min}",
                            100.0 * tolerance
                        ),
                        paper: paper.clone(),
                        raig: values
                            .iter()
                            .map(|(n, v)| format!("n={n}: {:+.1}%", 100.0 * v))
                            .collect::<Vec<_>>()
                            .join(", "),
                        holds: !values.is_empty()
                            && values.iter().all(|(_, v)| v.abs() <= *tolerance),
                    }
                }
                Claim::Flattening {
                    paper,
                    filter,
                    from_n,
                    to_n,
                    max_improvement,
                } => {
                    let (a, b) = (error(filter, *from_n), error(filter, *to_n));
                    let improvement = 1.0 - b / a;
                    let ideal = 1.0 - (*from_n as f64 / *to_n as f64).sqrt();
                    ClaimResult {
                        claim: format!(
                            "`{filter}` improves by at most {:.0}% from n = {from_n} to n = {to_n} (sqrt(n) would give {:.0}%)",
                            100.0 * max_improvement,
                            100.0 * ideal
                        ),
                        paper: paper.clone(),
                        raig: format!("{a:.3} -> {b:.3} deg ({:.0}%)", 100.0 * improvement),
                        holds: improvement <= *max_improvement,
                    }
                }
            })
            .collect()
    }

    fn write_figure(
        &self,
        summary: &[SummaryRow],
        labels: &[String],
    ) -> Result<String, ExperimentError> {
        let series = labels
            .iter()
            .enumerate()
            .map(|(i, label)| Series {
                label: label.clone(),
                points: summary
                    .iter()
                    .filter(|r| r.filter == *label)
                    .map(|r| (r.n as f64, r.mean_abs_error_deg))
                    .collect(),
                style: Style::LineMarkers,
                color: Some(i),
            })
            .collect();
        let p = &self.file.protocol;
        let figure = Figure {
            title: if self.file.title.is_empty() {
                self.file.name.clone()
            } else {
                self.file.title.clone()
            },
            x_label: "number of gyros n".into(),
            y_label: format!(
                "mean |heading error| after {} over {} runs (deg)",
                p.period, p.runs
            ),
            log_x: true,
            log_y: false,
            series,
            marks: Vec::new(),
        };
        let name = format!("{}.png", self.file.name);
        let path = self.out_dir.join(&name);
        figure
            .save_png(&path, 1000, 650)
            .map_err(|e| ExperimentError::Write {
                path: path.display().to_string(),
                message: e.to_string(),
            })?;
        Ok(name)
    }

    fn write_summary(&self, output: &ExperimentOutput) -> Result<(), ExperimentError> {
        let mut text = String::from(
            "filter,n,runs,mean_abs_error_deg,standard_error_deg,median_abs_error_deg,rms_error_deg,reduction_vs_baseline,baseline\n",
        );
        for r in &output.summary {
            text.push_str(&format!(
                "{},{},{},{},{},{},{},{},{}\n",
                csv_field(&r.filter),
                r.n,
                r.runs,
                r.mean_abs_error_deg,
                r.standard_error_deg,
                r.median_abs_error_deg,
                r.rms_error_deg,
                r.reduction_vs_baseline,
                csv_field(&r.baseline)
            ));
        }
        self.write_file("summary.csv", &text)?;
        let json = serde_json::to_string_pretty(output).map_err(|e| ExperimentError::Write {
            path: "summary.json".into(),
            message: e.to_string(),
        })?;
        self.write_file("summary.json", &json)
    }

    /// The report section of this experiment (tables, claims, figures), Markdown; image links
    /// get `image_prefix` (the experiment's folder, seen from the report).
    pub fn report_section(
        &self,
        output: &ExperimentOutput,
        heading: &str,
        image_prefix: &str,
    ) -> String {
        let mut md = format!("{heading} {}\n\n", output.name);
        if !output.title.is_empty() {
            md.push_str(&format!("{}\n\n", output.title));
        }
        let p = &self.file.protocol;
        md.push_str(&format!(
            "{} runs of {} per n, calibration {} before each run (against truth), segments {:?}, gyro subsets {:?}, seed {}{}. Baseline for reductions: `{}`.\n\n",
            p.runs,
            p.period,
            p.calibration,
            p.segments,
            p.gyro_subsets,
            p.seed,
            if self.quick { " (--quick)" } else { "" },
            self.baseline()
        ));
        for f in &output.figures {
            md.push_str(&format!("![{f}]({image_prefix}{f})\n\n"));
        }
        md.push_str("| filter | n | runs | mean abs. error (deg) | std. error | median | reduction vs baseline |\n|---|---|---|---|---|---|---|\n");
        for r in &output.summary {
            md.push_str(&format!(
                "| {} | {} | {} | {:.3} | {:.3} | {:.3} | {:+.0}% |\n",
                r.filter,
                r.n,
                r.runs,
                r.mean_abs_error_deg,
                r.standard_error_deg,
                r.median_abs_error_deg,
                100.0 * r.reduction_vs_baseline
            ));
        }
        if !output.claims.is_empty() {
            md.push_str("\n| claim | paper | raig | holds |\n|---|---|---|---|\n");
            for c in &output.claims {
                md.push_str(&format!(
                    "| {} | {} | {} | {} |\n",
                    c.claim,
                    c.paper,
                    c.raig,
                    if c.holds { "yes" } else { "**no**" }
                ));
            }
        }
        md.push('\n');
        md
    }

    fn write_report(&self, output: &ExperimentOutput) -> Result<(), ExperimentError> {
        let mut md = self.report_section(output, "#", "");
        md.push_str(&format!(
            "{} cases in {:.1} s wall time, raig {}.\n\n## Config\n\n```toml\n{}\n```\n",
            output.cases,
            output.wall_s,
            env!("CARGO_PKG_VERSION"),
            self.text.trim_end()
        ));
        self.write_file("REPORT.md", &md)
    }
}

fn csv_field(text: &str) -> String {
    if text.contains([',', '"', '\n']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text.to_string()
    }
}
