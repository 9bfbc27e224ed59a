//! Loading an experiment: parse the file, apply `--quick`, and check everything that can be
//! checked before any work starts (keys, labels, claims, data, sizes, filter configs), naming
//! the key in every message.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use raig_core::config::FilterConfig;

use super::checks::{
    check_budget, check_data, check_learn, check_protocol, check_references, resolve_filters,
    tune_specs,
};
pub use super::error::{ExperimentError, invalid};
use super::schema::{DataSource, ExperimentFile, SweepAxis, SweepSpec};
use crate::protocol::Protocol;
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
            match (q.duration, &mut file.data) {
                (Some(d), DataSource::Simulator { duration, .. }) => *duration = Some(d),
                (Some(d), DataSource::GroundRobot { duration, .. }) => *duration = d,
                _ => {}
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
        let labels = check_protocol(&file, path)?;
        check_references(&file, &labels, path)?;
        let sim = check_data(&file, &base_dir, path)?;
        check_budget(&file, sim.as_ref(), &base_dir, allow_large, path)?;
        let learned = check_learn(&file, &base_dir, path)?;
        let tune_specs = tune_specs(&file, &learned, &base_dir, path)?;
        let (filters, tuned_by) =
            resolve_filters(&file, (&learned, &tune_specs), &base_dir, out_dir, path)?;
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
