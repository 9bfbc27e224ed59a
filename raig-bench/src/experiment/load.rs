//! Loading an experiment: parse the file, apply `--quick`, and check everything that can be
//! checked before any work starts (keys, labels, claims, data, sizes, filter configs), naming
//! the key in every message.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use raig_core::config::FilterConfig;

pub use super::error::{ExperimentError, invalid};
use super::schema::{Claim, DataSource, ExperimentFile, SweepAxis, SweepSpec};
use crate::protocol::{Protocol, SegmentChoice};
use crate::tune::TuneSpec;

/// A loaded, validated experiment.
#[derive(Debug)]
pub struct Experiment {
    /// The file as parsed (after `--quick`).
    pub file: ExperimentFile,
    /// Labels and built-ready configs, in file order (for a `tuned` entry, the config its
    /// `[[tune]]` starts from, until the tuned one replaces it in the run).
    pub filters: Vec<(String, Box<dyn FilterConfig>)>,
    /// Per filter, the `[[tune]]` (index) whose output it runs.
    pub tuned_by: Vec<Option<usize>>,
    /// The `[[tune]]` specs, parsed and validated.
    pub tune_specs: Vec<TuneSpec>,
    /// The experiment file.
    pub path: PathBuf,
    /// The file's text.
    pub text: String,
    /// Whether `--quick` applied.
    pub quick: bool,
    pub(super) out_dir: PathBuf,
    /// The `[[tune]]` outputs this experiment may reuse (its own by default; shared with
    /// [`Experiment::share_tuning`]).
    pub(super) tune_cache: TuneCache,
}

/// The outputs of `[[tune]]` steps already run, by everything that determines them (the spec,
/// the data and the folder the data's paths are relative to): an experiment sharing the cache
/// ([`Experiment::share_tuning`]) writes an identical step's files from it instead of tuning
/// again (Figs. 8 and 9 tune the same filter on the same recording). A tuning is a
/// deterministic function of that key, so the files are the same either way.
#[derive(Clone, Debug, Default)]
pub struct TuneCache(std::sync::Arc<std::sync::Mutex<BTreeMap<String, TunedFiles>>>);

/// A `[[tune]]` step's two files: the tuned config (TOML) and its report (JSON).
#[derive(Clone, Debug)]
pub(super) struct TunedFiles {
    pub config_toml: String,
    pub report_json: String,
}

impl TuneCache {
    /// How many distinct `[[tune]]` steps it holds.
    pub fn len(&self) -> usize {
        self.0.lock().expect("not poisoned").len()
    }

    /// Whether no step has run yet.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub(super) fn get(&self, key: &str) -> Option<TunedFiles> {
        self.0.lock().expect("not poisoned").get(key).cloned()
    }

    pub(super) fn insert(&self, key: String, files: TunedFiles) {
        self.0.lock().expect("not poisoned").insert(key, files);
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
            .map_err(|e| invalid(path, raig_core::config::toml_error_message(&text, &e)))?;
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
            for (key, values) in [("sweep_x", &q.sweep_x), ("sweep_series", &q.sweep_series)] {
                let Some(values) = values else { continue };
                let axis = match (&mut file.sweep, key) {
                    (Some(sweep), "sweep_x") => Some(&mut sweep.x),
                    (Some(sweep), _) => sweep.series.as_mut(),
                    (None, _) => None,
                };
                let Some(axis) = axis else {
                    return Err(invalid(
                        path,
                        format!("quick.{key}: the file has no [sweep] with that axis"),
                    ));
                };
                axis.values = values.clone();
            }
            if let Some(d) = q.learn_duration {
                let sources = file.learn.iter_mut().map(|l| &mut l.data);
                for data in sources.chain(file.tune.iter_mut().map(|t| &mut t.data)) {
                    if let DataSource::Simulator { duration, .. } = data {
                        *duration = Some(d);
                    }
                }
            }
        }
        let experiment = Self::from_file(file, path, text, quick, out_dir, allow_large)?;
        validate_sweep(&experiment, allow_large)?;
        Ok(experiment)
    }

    /// The experiment cut to its sensor side, what `raig identify` runs of Figs. 8 and 9: the
    /// baseline filter alone (the mean filter uses no motion model, so its errors are a
    /// property of the sensors), the claims on it alone, and no `[[learn]]`, `[[tune]]` or
    /// `[sweep]`. The seeds are the file's, so each case's error is the full run's.
    pub fn sensor_side(&self) -> Result<Self, ExperimentError> {
        let Some(baseline) = self.file.baseline.clone() else {
            return Err(invalid(
                &self.path,
                "baseline: the sensor side is the baseline filter's (the mean filter), and the file names none",
            ));
        };
        let mut file = self.file.clone();
        file.filters.retain(|f| f.label == baseline);
        if file.filters.iter().any(|f| f.tuned.is_some()) {
            return Err(invalid(
                &self.path,
                format!(
                    "baseline: `{baseline}` is a tuned filter; the sensor side runs a fixed one"
                ),
            ));
        }
        file.claims
            .retain(|c| c.filters().iter().all(|f| *f == baseline.as_str()));
        file.learn.clear();
        file.tune.clear();
        file.sweep = None;
        Self::from_file(
            file,
            &self.path,
            self.text.clone(),
            self.quick,
            &self.out_dir,
            false,
        )
    }

    /// Check a parsed file (after `--quick`) and make the experiment; `text` is the file's.
    pub(super) fn from_file(
        file: ExperimentFile,
        path: &Path,
        text: String,
        quick: bool,
        out_dir: &Path,
        allow_large: bool,
    ) -> Result<Self, ExperimentError> {
        let base_dir = path.parent().unwrap_or(Path::new(".")).to_path_buf();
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
        for data in file
            .learn
            .iter()
            .map(|l| &l.data)
            .chain(file.tune.iter().map(|t| &t.data))
        {
            if let Ok(Some(sim)) = data.sim_config(&base_dir) {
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
        let mut tune_specs = Vec::new();
        for (i, t) in file.tune.iter().enumerate() {
            let key = format!("tune[{i}]");
            if t.output.contains('/')
                || !t.output.ends_with(".toml")
                || t.output == ".toml"
                || learned.contains(&t.output)
                || file.tune[..i].iter().any(|o| o.output == t.output)
            {
                return Err(invalid(
                    path,
                    format!(
                        "{key}.output: expected a unique plain file name ending in .toml, found `{}`",
                        t.output
                    ),
                ));
            }
            t.data
                .sim_config(&base_dir)
                .map_err(|m| invalid(path, format!("{key}.{m}")))?;
            let spec: TuneSpec =
                toml::Value::Table(t.spec.clone())
                    .try_into()
                    .map_err(|e: toml::de::Error| {
                        invalid(path, format!("{key}.spec: {}", e.message()))
                    })?;
            spec.validate(&format!("{key}.spec"))
                .map_err(|e| invalid(path, e.to_string()))?;
            tune_specs.push(spec);
        }
        let mut filters = Vec::new();
        let mut tuned_by = Vec::new();
        for (i, entry) in file.filters.iter().enumerate() {
            let key = format!("filters[{i}] (`{}`)", entry.label);
            let (config, tune) = match (&entry.config, &entry.tuned) {
                (Some(value), None) => {
                    let key = format!("{key}.config");
                    let mut value = value.clone();
                    resolve_learned_paths(&mut value, &key, &learned, &base_dir, out_dir)
                        .map_err(|m| invalid(path, m))?;
                    let config: Box<dyn FilterConfig> =
                        value.try_into().map_err(|e: toml::de::Error| {
                            invalid(path, format!("{key}: {}", e.message()))
                        })?;
                    config
                        .validate()
                        .map_err(|e| invalid(path, format!("{key}: {e}")))?;
                    (config, None)
                }
                (None, Some(name)) => {
                    let t = file.tune.iter().position(|t| &t.output == name).ok_or_else(|| {
                        invalid(
                            path,
                            format!(
                                "{key}.tuned: no [[tune]] has output `{name}`; the outputs are {}",
                                file.tune
                                    .iter()
                                    .map(|t| format!("`{}`", t.output))
                                    .collect::<Vec<_>>()
                                    .join(", ")
                            ),
                        )
                    })?;
                    let config = tune_specs[t]
                        .base_config(&format!("tune[{t}].spec"))
                        .map_err(|e| invalid(path, format!("tune[{t}].spec: {e}")))?;
                    (config, Some(t))
                }
                _ => {
                    return Err(invalid(
                        path,
                        format!(
                            "{key}: expected exactly one of `config` (a filter config) and `tuned` (a [[tune]] output)"
                        ),
                    ));
                }
            };
            filters.push((entry.label.clone(), config));
            tuned_by.push(tune);
        }
        Ok(Self {
            file,
            filters,
            tuned_by,
            tune_specs,
            path: path.to_path_buf(),
            text,
            quick,
            out_dir: out_dir.to_path_buf(),
            tune_cache: TuneCache::default(),
        })
    }

    /// Reuse (and add to) `cache`'s `[[tune]]` outputs: `raig reproduce` shares one cache
    /// between its experiments.
    pub fn share_tuning(&mut self, cache: &TuneCache) {
        self.tune_cache = cache.clone();
    }

    pub(super) fn base_dir(&self) -> PathBuf {
        self.path.parent().unwrap_or(Path::new(".")).to_path_buf()
    }

    /// The filters' labels, in file order.
    pub(super) fn labels(&self) -> Vec<String> {
        self.filters.iter().map(|(l, _)| l.clone()).collect()
    }

    pub(super) fn baseline(&self) -> String {
        self.file
            .baseline
            .clone()
            .unwrap_or_else(|| self.filters[0].0.clone())
    }

    pub(super) fn protocol(&self) -> Protocol {
        let p = &self.file.protocol;
        Protocol {
            period_s: p.period.as_secs(),
            calibration_s: p.calibration.as_secs(),
            runs: p.runs,
            seed: p.seed,
            sampling: p.sampling,
            segments: p.segments,
            gyro_subsets: p.gyro_subsets,
        }
    }

    pub(super) fn error(&self, message: impl Into<String>) -> ExperimentError {
        invalid(&self.path, message)
    }
}

/// One point of a sweep: the values of the x quantity and of the series (if any), and the
/// simulator keys they set.
#[derive(Clone, Debug, PartialEq)]
pub struct SweepPoint {
    /// Value of the series quantity.
    pub series: Option<f64>,
    /// Value of the x quantity.
    pub x: f64,
    /// Simulator keys set at this point.
    pub set: BTreeMap<String, toml::Value>,
}

impl SweepPoint {
    /// `motion.dwell_min_s = 2, motion.dwell_max_s = 2`.
    pub fn describe(&self) -> String {
        self.set
            .iter()
            .map(|(k, v)| format!("{k} = {v}"))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// The points of `spec`, series-major (all x for the first series value, then the next).
pub fn points(spec: &SweepSpec) -> Vec<SweepPoint> {
    let series: Vec<Option<f64>> = match &spec.series {
        Some(axis) => axis.values.iter().map(|v| Some(*v)).collect(),
        None => vec![None],
    };
    let mut out = Vec::new();
    for s in series {
        for &x in &spec.x.values {
            let mut set = BTreeMap::new();
            if let (Some(axis), Some(v)) = (&spec.series, s) {
                for key in &axis.keys {
                    set.insert(key.clone(), toml::Value::Float(v));
                }
            }
            for key in &spec.x.keys {
                set.insert(key.clone(), toml::Value::Float(x));
            }
            out.push(SweepPoint { series: s, x, set });
        }
    }
    out
}

/// The file of one point: no sweep, and the point's keys set in every simulator source.
pub(super) fn point_file(file: &ExperimentFile, point: &SweepPoint) -> ExperimentFile {
    let mut f = file.clone();
    f.sweep = None;
    let sources = std::iter::once(&mut f.data)
        .chain(f.learn.iter_mut().map(|l| &mut l.data))
        .chain(f.tune.iter_mut().map(|t| &mut t.data));
    for data in sources {
        if let DataSource::Simulator { set, .. } = data {
            set.extend(point.set.clone());
        }
    }
    f
}

fn check_axis(path: &Path, key: &str, axis: &SweepAxis) -> Result<(), ExperimentError> {
    if axis.keys.is_empty() {
        return Err(invalid(
            path,
            format!(
                "{key}.keys: expected at least one simulator key (e.g. \"motion.hold_jitter_deg\")"
            ),
        ));
    }
    if axis.values.is_empty() {
        return Err(invalid(
            path,
            format!("{key}.values: expected at least one value"),
        ));
    }
    if let Some(v) = axis.values.iter().find(|v| !v.is_finite()) {
        return Err(invalid(
            path,
            format!("{key}.values: expected finite numbers, found {v}"),
        ));
    }
    Ok(())
}

/// Check the `[sweep]` of a loaded experiment: simulated data, no claims, and every point's
/// experiment valid (its keys known to the simulator, its values accepted).
pub(super) fn validate_sweep(
    experiment: &Experiment,
    allow_large: bool,
) -> Result<(), ExperimentError> {
    let Some(spec) = &experiment.file.sweep else {
        return Ok(());
    };
    let path = experiment.path.as_path();
    if !matches!(experiment.file.data, DataSource::Simulator { .. }) {
        return Err(invalid(
            path,
            "sweep: a sweep sets simulator keys; [data] must have type = \"simulator\"",
        ));
    }
    if !experiment.file.claims.is_empty() {
        return Err(invalid(
            path,
            "sweep: a sweep reports reductions with intervals, not claims; remove the [[claims]] or the [sweep]",
        ));
    }
    check_axis(path, "sweep.x", &spec.x)?;
    if let Some(series) = &spec.series {
        check_axis(path, "sweep.series", series)?;
        if let Some(k) = series.keys.iter().find(|k| spec.x.keys.contains(k)) {
            return Err(invalid(
                path,
                format!("sweep.series.keys: `{k}` is swept by sweep.x too"),
            ));
        }
    }
    for (i, m) in spec.marks.iter().enumerate() {
        if !m.reduction.is_finite() {
            return Err(invalid(
                path,
                format!("sweep.marks[{i}].reduction: expected a finite fraction"),
            ));
        }
    }
    for point in points(spec) {
        Experiment::from_file(
            point_file(&experiment.file, &point),
            path,
            experiment.text.clone(),
            experiment.quick,
            &experiment.out_dir,
            allow_large,
        )
        .map_err(|e| match e {
            ExperimentError::Invalid { path, message } => ExperimentError::Invalid {
                path,
                message: format!("sweep: at the point {}: {message}", point.describe()),
            },
            other => other,
        })?;
    }
    Ok(())
}
