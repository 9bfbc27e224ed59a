//! `raig tune`: a filter's free parameters chosen from a recording.
//!
//! The recording after its stationary-start calibration is cut into consecutive segments;
//! every other one is held out (blocked cross-validation, the usual split for a time series),
//! so the reported error is not the one optimised. Each segment runs on its own (in parallel,
//! summed in segment order, so the result does not depend on the thread count) from the
//! calibration, after a warm-up whose frames are not scored, so the filter has re-learnt the
//! biases when scoring starts. The objective is, per segment:
//!
//! - `likelihood` (no truth needed): minus the filter's predictive log-likelihood of the
//!   readings per frame, `-ln p(z_t | z_<t)` (the hmm filter's `evidence`), so a user with only
//!   a log gets parameters that make the readings most probable under the model;
//! - `heading` (needs a truth heading): the absolute heading error over the segment, deg.
//!
//! The third objective, `gravity` (no truth: the accelerometers every IMU has), scores the
//! attitude of an array recording's three body axes across its rests, the measure of `raig
//! score --measure gravity` ([`raig_fuse::score`]). Each evaluation runs the filter on the
//! three axes over the whole recording, as `raig filter --axes xyz` does, and the moves between
//! rests (those without a gyro at full scale) alternate between training and held out.
//!
//! The optimiser is argmin's Nelder-Mead: the objective comes from running the filter, has no
//! gradient (the bias smoothing and the window act through thresholds and argmaxes) and is
//! noisy in the heading case, the parameters are few, and each evaluation is a full pass over
//! the data, which Nelder-Mead spends one or two of per iteration. It searches an unbounded
//! space mapped onto each parameter's bounds (logistic in the logarithm for positive bounds),
//! so every point it tries is inside them.

use std::sync::atomic::{AtomicUsize, Ordering};

use argmin::core::{Executor, State};
use argmin::solver::neldermead::NelderMead;
use raig_core::attitude::{Axis, integrate_attitude};
use raig_core::config::{FilterConfig, apply_overrides};
use raig_core::heading::{heading_change_deg, signed_heading_error_deg};
use raig_core::{RateSampling, Recording, Seconds};
use raig_filters::{Calibration, CalibrationConfig, run_filter_range};
use raig_fuse::score::{GravityReference, GravityScore};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use raig_fuse::{FuseError, build_calibrated};

mod optimise;
mod spec;

use optimise::{Point, Problem};
use spec::Bound;
pub use spec::{Objective, TuneSpec, default_parameters, load_spec};

/// Why a tuning could not run.
#[derive(Debug, Error)]
pub enum TuneError {
    /// A bad spec; the message names the key.
    #[error("{origin}: {key}: {message}")]
    Spec {
        /// The spec file.
        origin: String,
        /// The key at fault.
        key: String,
        /// What was expected.
        message: String,
    },
    /// The recording cannot be tuned on as asked.
    #[error("{0}")]
    Data(String),
    /// The filter could not be built or calibrated.
    #[error(transparent)]
    Fuse(#[from] FuseError),
    /// The optimiser failed.
    #[error("the optimiser: {0}")]
    Optimiser(String),
}

/// One tuned parameter.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TunedParameter {
    /// Its key.
    pub key: String,
    /// Its bounds.
    pub low: f64,
    /// Its bounds.
    pub high: f64,
    /// The value in the filter config given.
    pub start: f64,
    /// The value chosen.
    pub tuned: f64,
    /// The bound the value chosen lies within [`NEAR_BOUND`] of (as a fraction of the range
    /// the optimiser searches: of the logarithms for positive bounds), `"low"` or `"high"`
    /// in the JSON: the optimum may lie beyond it, and the bounds should be widened.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub near_bound: Option<BoundSide>,
}

/// Which bound of a tuned parameter.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BoundSide {
    /// The parameter's `low` bound.
    Low,
    /// The parameter's `high` bound.
    High,
}

/// How close to a bound, as a fraction of the searched range, a tuned value is reported
/// as at that bound ([`TunedParameter::near_bound`]).
pub const NEAR_BOUND: f64 = 0.01;

impl TunedParameter {
    /// The warning to print when the value ended at a bound, naming the key.
    pub fn bound_warning(&self) -> Option<String> {
        let (side, bound) = match self.near_bound? {
            BoundSide::Low => ("low", self.low),
            BoundSide::High => ("high", self.high),
        };
        Some(format!(
            "{} ended at {:.6}, within {}% of its {side} bound {bound}: the best value may lie beyond; widen `{}` in the spec's [parameters]",
            self.key,
            self.tuned,
            NEAR_BOUND * 100.0,
            self.key
        ))
    }
}

/// What `raig tune` reports (`--report`, JSON).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TuneReport {
    /// The objective.
    pub objective: Objective,
    /// The unit of the objective values.
    pub unit: String,
    /// Each parameter: bounds, start, tuned.
    pub parameters: Vec<TunedParameter>,
    /// Objective on the training segments with the given config.
    pub train_before: f64,
    /// ... and with the tuned one.
    pub train_after: f64,
    /// Objective on the held-out segments with the given config.
    pub held_out_before: f64,
    /// ... and with the tuned one.
    pub held_out_after: f64,
    /// Training and held-out segments (for `gravity`, moves between rests).
    pub segments: [usize; 2],
    /// Filter runs over the training segments (objective evaluations).
    pub evaluations: usize,
    /// Nelder-Mead iterations.
    pub iterations: u64,
    /// Why the optimiser stopped.
    pub termination: String,
}

impl TuneReport {
    /// The tuned config scores worse than the given one on the held-out segments (the
    /// objectives are minimised): tuning fitted the training segments, not the recording.
    pub fn held_out_worse(&self) -> Option<String> {
        (self.held_out_after > self.held_out_before).then(|| {
            format!(
                "the tuned config is worse than the given one on the held-out segments ({}: {:.6} -> {:.6})",
                self.unit, self.held_out_before, self.held_out_after
            )
        })
    }
}

/// A segment: warm-up from `warm`, scored over `start..end` (frame indices).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Segment {
    warm: usize,
    start: usize,
    end: usize,
    held_out: bool,
}

/// What a tuning runs the filter on.
enum Data<'a> {
    /// One recording cut into segments (`likelihood`, `heading`).
    Segments {
        recording: &'a Recording,
        calibration: Calibration,
        segments: Vec<Segment>,
    },
    /// The x, y and z body axes of an array recording, each run whole, and the rests they
    /// are scored across (`gravity`).
    Gravity {
        axes: [&'a Recording; 3],
        reference: &'a GravityReference,
        /// Training and held-out moves.
        moves: [usize; 2],
    },
}

/// The tuning problem: the data (a recording's segments, or an array's axes and rests) and
/// the spec.
pub struct Tuning<'a> {
    data: Data<'a>,
    spec: &'a TuneSpec,
    base: Box<dyn FilterConfig>,
    keys: Vec<String>,
    bounds: Vec<Bound>,
    full_scale_dps: Option<f64>,
    evaluations: AtomicUsize,
    progress: Option<indicatif::ProgressBar>,
}

/// The fewest frames a tuning segment may hold: a shorter one scores nothing a filter does.
pub const MIN_SEGMENT_FRAMES: usize = 8;
/// The most segments a tuning cuts a recording into (every evaluation runs the filter once per
/// segment, so more only makes each evaluation slower).
pub const MAX_SEGMENTS: usize = 1000;

impl<'a> Tuning<'a> {
    /// Calibrate and cut `recording` for `spec` (`origin` names the spec in messages).
    pub fn new(
        recording: &'a Recording,
        spec: &'a TuneSpec,
        origin: &str,
        full_scale_dps: Option<f64>,
    ) -> Result<Self, TuneError> {
        let base = spec.base_config(origin)?;
        if spec.objective == Objective::Gravity {
            return Err(TuneError::Data(
                "objective = \"gravity\" scores the attitude of three body axes across the rests: tune an array recording with `raig tune REC.csv --array ARRAY.toml --axes xyz --accel PATTERN --accel-scale F --gyro PATTERN --gyro-scale F`".into(),
            ));
        }
        if spec.objective == Objective::Heading && recording.truth_heading_deg().is_none() {
            return Err(TuneError::Data(
                "objective = \"heading\" needs a truth heading column (--truth-heading COL, or one named truth_heading_deg); without truth use objective = \"likelihood\"".into(),
            ));
        }
        let calibration = stationary_calibration(recording, spec)?;
        let dt = calibration.initial.sample_period_s;
        let frames = |s: Seconds| (s.as_secs() / dt).round() as usize;
        let (len, warm, first) = (
            frames(spec.segment),
            frames(spec.warmup),
            calibration.frames,
        );
        let spec_error = |message: String| TuneError::Spec {
            origin: origin.to_string(),
            key: "segment".into(),
            message,
        };
        if len < MIN_SEGMENT_FRAMES {
            return Err(spec_error(format!(
                "a segment of at least {MIN_SEGMENT_FRAMES} frames ({} s at this recording's {} s sample period); found {} s, {len} frames",
                MIN_SEGMENT_FRAMES as f64 * dt,
                dt,
                spec.segment.as_secs()
            )));
        }
        let available = recording.len().saturating_sub(first + warm);
        if available / len > MAX_SEGMENTS {
            return Err(spec_error(format!(
                "at most {MAX_SEGMENTS} segments (each is a filter run per evaluation); {} s cuts this recording's {:.1} s after calibration and warm-up into {}: a segment of at least {:.3} s",
                spec.segment.as_secs(),
                available as f64 * dt,
                available / len,
                (available as f64 / MAX_SEGMENTS as f64).ceil() * dt
            )));
        }
        let mut segments = Vec::new();
        let mut start = first + warm;
        while start + len <= recording.len() {
            segments.push(Segment {
                warm: start - warm,
                start,
                end: start + len,
                held_out: segments.len() % 2 == 1,
            });
            start += len;
        }
        if segments.len() < 2 {
            return Err(TuneError::Data(format!(
                "the recording holds {} segment(s) of {} s after the {} s calibration and a {} s warm-up; tuning needs at least 2 (one to train on, one held out): shorten `segment` or `warmup`",
                segments.len(),
                spec.segment.as_secs(),
                spec.calibration.as_secs(),
                spec.warmup.as_secs()
            )));
        }
        Ok(Self::with_data(
            Data::Segments {
                recording,
                calibration,
                segments,
            },
            spec,
            base,
            full_scale_dps,
        ))
    }

    /// Tune on the three body `axes` of an array recording (x, y and z, in any order, as
    /// `raig filter --axes xyz` reads them) against the gravity across its rests
    /// (`reference`, read from the same recording): `spec.objective` must be `gravity`.
    pub fn for_gravity(
        axes: &'a [(Axis, Recording)],
        reference: &'a GravityReference,
        spec: &'a TuneSpec,
        origin: &str,
        full_scale_dps: Option<f64>,
    ) -> Result<Self, TuneError> {
        if spec.objective != Objective::Gravity {
            return Err(TuneError::Spec {
                origin: origin.to_string(),
                key: "objective".into(),
                message: "\"gravity\" to tune on an array's three axes against its rests (the other objectives tune one recording: one body axis)".into(),
            });
        }
        let base = spec.base_config(origin)?;
        let axis = |a: Axis| {
            axes.iter()
                .find(|(b, _)| *b == a)
                .map(|(_, r)| r)
                .ok_or_else(|| {
                    TuneError::Data(format!(
                        "objective = \"gravity\" needs the body axes x, y and z (--axes xyz); axis {a} is not read"
                    ))
                })
        };
        let axes = [axis(Axis::X)?, axis(Axis::Y)?, axis(Axis::Z)?];
        for (a, recording) in Axis::ALL.iter().zip(axes) {
            stationary_calibration(recording, spec)
                .map_err(|e| TuneError::Data(format!("body axis {a}: {e}")))?;
        }
        // Which moves count depends on the rests and the saturated samples only: score a
        // constant attitude to list them.
        let identity = vec![[1.0, 0.0, 0.0, 0.0]; axes[0].len()];
        let listed = reference
            .score(axes[0].time_s(), &identity)
            .map_err(|e| TuneError::Data(format!("the rests: {e}")))?;
        let scored = listed.moves.iter().filter(|m| !m.saturated).count();
        if scored < 2 {
            return Err(TuneError::Data(format!(
                "{scored} move(s) between rests without a gyro at full scale ({} rests found); the gravity objective needs two, one to train on and one held out",
                listed.holds
            )));
        }
        Ok(Self::with_data(
            Data::Gravity {
                axes,
                reference,
                moves: [scored.div_ceil(2), scored / 2],
            },
            spec,
            base,
            full_scale_dps,
        ))
    }

    /// The tuning of `data` by `spec` from the config `base`, its parameters and bounds read
    /// off the spec.
    fn with_data(
        data: Data<'a>,
        spec: &'a TuneSpec,
        base: Box<dyn FilterConfig>,
        full_scale_dps: Option<f64>,
    ) -> Self {
        let (keys, bounds) = spec
            .parameters
            .iter()
            .map(|(k, [lo, hi])| (k.clone(), Bound::new(*lo, *hi)))
            .unzip();
        Self {
            data,
            spec,
            base,
            keys,
            bounds,
            full_scale_dps,
            evaluations: AtomicUsize::new(0),
            progress: None,
        }
    }

    /// The gravity score of `config` over every move (the objective's two halves together):
    /// the three axes run as `raig filter --axes xyz` runs them and scored as `raig score
    /// --measure gravity` scores its output.
    pub fn gravity_score(&self, config: &dyn FilterConfig) -> Result<GravityScore, TuneError> {
        let Data::Gravity {
            axes, reference, ..
        } = &self.data
        else {
            return Err(TuneError::Data(
                "a gravity score needs a tuning made by Tuning::for_gravity".into(),
            ));
        };
        let outputs = axes
            .par_iter()
            .map(|recording| {
                raig_fuse::fuse(
                    config,
                    recording,
                    self.spec.calibration,
                    RateSampling::Instantaneous,
                    self.full_scale_dps,
                )
                .map(|f| f.output)
            })
            .collect::<Result<Vec<_>, FuseError>>()?;
        let time_s = &outputs[0].time_s;
        let attitude = integrate_attitude(
            time_s,
            [
                &outputs[0].rate_dps,
                &outputs[1].rate_dps,
                &outputs[2].rate_dps,
            ],
            RateSampling::Instantaneous,
        );
        reference
            .score(time_s, &attitude)
            .map_err(|e| TuneError::Data(format!("the rests: {e}")))
    }

    /// Show a progress bar while optimising.
    pub fn with_progress(mut self, bar: indicatif::ProgressBar) -> Self {
        self.progress = Some(bar);
        self
    }

    /// The config with these parameter values.
    pub fn config(&self, values: &[f64]) -> Result<Box<dyn FilterConfig>, TuneError> {
        let overrides: Vec<String> = self
            .keys
            .iter()
            .zip(values)
            .map(|(k, v)| format!("{k}={v:?}"))
            .collect();
        Ok(apply_overrides(&self.base, &overrides).map_err(FuseError::from)?)
    }

    /// The given config's values of the tuned keys.
    fn start_values(&self) -> Result<Vec<f64>, TuneError> {
        let table =
            toml::Table::try_from(&self.base).map_err(|e| TuneError::Data(e.to_string()))?;
        self.keys
            .iter()
            .map(|key| {
                let found = lookup(&table, key);
                let value = found.ok_or_else(|| TuneError::Spec {
                    origin: "spec".into(),
                    key: format!("parameters.{key}"),
                    message: "a numeric key of the filter config (see `raig config NAME`)".into(),
                })?;
                let [low, high] = self.spec.parameters[key];
                if !(low..=high).contains(&value) {
                    return Err(TuneError::Spec {
                        origin: "spec".into(),
                        key: format!("parameters.{key}"),
                        message: format!(
                            "bounds that hold the filter's value {value} (found [{low}, {high}])"
                        ),
                    });
                }
                Ok(value)
            })
            .collect()
    }

    /// The objective of `config` on the training (`held_out = false`) or held-out segments:
    /// the mean over segments of the per-segment objective.
    pub fn objective(&self, config: &dyn FilterConfig, held_out: bool) -> Result<f64, TuneError> {
        let (recording, calibration, segments) = match &self.data {
            Data::Segments {
                recording,
                calibration,
                segments,
            } => (*recording, calibration, segments),
            Data::Gravity { .. } => {
                let score = self.gravity_score(config)?;
                let half: Vec<f64> = score
                    .moves
                    .iter()
                    .filter(|m| !m.saturated)
                    .enumerate()
                    .filter(|(k, _)| (k % 2 == 1) == held_out)
                    .map(|(_, m)| m.error_deg)
                    .collect();
                return Ok(half.iter().sum::<f64>() / half.len() as f64);
            }
        };
        let values: Vec<Result<f64, TuneError>> = segments
            .par_iter()
            .filter(|s| s.held_out == held_out)
            .map(|s| self.segment_objective(recording, calibration, config, *s))
            .collect();
        let mut sum = 0.0;
        let mut count = 0usize;
        for v in values {
            sum += v?;
            count += 1;
        }
        Ok(sum / count as f64)
    }

    fn segment_objective(
        &self,
        recording: &Recording,
        calibration: &Calibration,
        config: &dyn FilterConfig,
        s: Segment,
    ) -> Result<f64, TuneError> {
        let (mut filter, _) =
            build_calibrated(config, recording, calibration, self.full_scale_dps)?;
        let mut before = (0.0, 0.0);
        let output = run_filter_range(
            &mut filter,
            recording,
            s.warm..s.end,
            &calibration.initial,
            RateSampling::Instantaneous,
            |k, _, _, f| {
                if k + 1 == s.start {
                    let d = f.diagnostics();
                    before = (
                        d.get("evidence").copied().unwrap_or(0.0),
                        d.get("evidence_frames").copied().unwrap_or(0.0),
                    );
                }
            },
        )
        .map_err(|source| FuseError::Reset {
            filter: filter.name().to_string(),
            source,
        })?;
        match self.spec.objective {
            Objective::Likelihood => {
                let d = &output.diagnostics;
                let evidence = d.get("evidence").copied().ok_or_else(|| {
                    TuneError::Data("the filter does not score its evidence (objective = \"likelihood\" needs the hmm filter)".into())
                })? - before.0;
                let frames = d["evidence_frames"] - before.1;
                Ok(if frames > 0.0 {
                    -evidence / frames
                } else {
                    f64::INFINITY
                })
            }
            Objective::Heading => {
                let truth = recording
                    .truth_heading_deg()
                    .expect("checked in Tuning::new");
                let heading = &output.heading_deg;
                let estimated = heading_change_deg(heading, s.start - s.warm, s.end - 1 - s.warm);
                let true_change = heading_change_deg(truth, s.start, s.end - 1);
                Ok(signed_heading_error_deg(estimated, true_change).abs())
            }
            Objective::Gravity => Err(TuneError::Data(
                "objective = \"gravity\" scores a whole array recording, not a segment".into(),
            )),
        }
    }

    /// Run Nelder-Mead from the given config's values; the report and the tuned config.
    pub fn run(&self) -> Result<(TuneReport, Box<dyn FilterConfig>), TuneError> {
        let start = self.start_values()?;
        let u0: Vec<f64> = start
            .iter()
            .zip(&self.bounds)
            .map(|(v, b)| b.unbounded(*v))
            .collect();
        let mut simplex = vec![Point(u0.clone())];
        for i in 0..u0.len() {
            let mut u = u0.clone();
            u[i] += if u[i] > 0.0 { -1.0 } else { 1.0 };
            simplex.push(Point(u));
        }
        let solver = NelderMead::new(simplex)
            .with_sd_tolerance(1e-4)
            .map_err(|e| TuneError::Optimiser(e.to_string()))?;
        let result = Executor::new(Problem { tuning: self }, solver)
            .configure(|state| state.max_iters(self.spec.max_iterations))
            .run()
            .map_err(|e| TuneError::Optimiser(e.to_string()))?;
        let state = result.state();
        let best_u = state
            .get_best_param()
            .cloned()
            .ok_or_else(|| TuneError::Optimiser("no point was evaluated".into()))?;
        let tuned: Vec<f64> = best_u
            .0
            .iter()
            .zip(&self.bounds)
            .map(|(u, b)| b.value(*u))
            .collect();
        let iterations = state.get_iter();
        let termination = state
            .get_termination_reason()
            .map_or_else(|| "unknown".to_string(), |r| r.to_string());
        let evaluations = self.evaluations.load(Ordering::Relaxed);
        if let Some(bar) = &self.progress {
            bar.finish_and_clear();
        }
        let given = self.config(&start)?;
        let best = self.config(&tuned)?;
        let report = TuneReport {
            objective: self.spec.objective,
            unit: match self.spec.objective {
                Objective::Likelihood => "nats per frame (-ln p(z_t | z_<t))".into(),
                Objective::Heading => "deg (absolute heading error per segment)".into(),
                Objective::Gravity => {
                    "deg (gravity-consistency error per move between rests)".into()
                }
            },
            parameters: self
                .keys
                .iter()
                .zip(&self.bounds)
                .zip(start.iter().zip(&tuned))
                .map(|((key, b), (s, t))| TunedParameter {
                    key: key.clone(),
                    low: b.low,
                    high: b.high,
                    start: *s,
                    tuned: *t,
                    near_bound: b.near_bound(*t),
                })
                .collect(),
            train_before: self.objective(given.as_ref(), false)?,
            train_after: self.objective(best.as_ref(), false)?,
            held_out_before: self.objective(given.as_ref(), true)?,
            held_out_after: self.objective(best.as_ref(), true)?,
            segments: match &self.data {
                Data::Segments { segments, .. } => [
                    segments.iter().filter(|s| !s.held_out).count(),
                    segments.iter().filter(|s| s.held_out).count(),
                ],
                Data::Gravity { moves, .. } => *moves,
            },
            evaluations,
            iterations,
            termination,
        };
        Ok((report, without_evidence(best)?))
    }
}

/// The calibration of `recording` on the spec's stationary start: an error when it moves (a
/// moving calibration puts motion into every bias the objective then scores; `raig filter`
/// warns and goes on, but a tuned config would be fitted to it).
fn stationary_calibration(
    recording: &Recording,
    spec: &TuneSpec,
) -> Result<Calibration, TuneError> {
    let calibration = Calibration::from_recording(
        recording,
        &CalibrationConfig {
            period: spec.calibration,
            ..CalibrationConfig::default()
        },
    )
    .map_err(FuseError::from)?;
    if let Some(warning) = calibration.warnings.first() {
        return Err(TuneError::Data(format!(
            "{warning}; `calibration` in the spec sets the segment ({} s now)",
            spec.calibration.as_secs()
        )));
    }
    Ok(calibration)
}

/// The progress bar of a tuning by `spec` (its length: about the evaluations Nelder-Mead makes
/// in `max_iterations`), led by `label`.
pub fn progress_bar(spec: &TuneSpec, label: &str) -> indicatif::ProgressBar {
    let bar =
        indicatif::ProgressBar::new(spec.max_iterations * 2 + spec.parameters.len() as u64 + 1);
    bar.set_style(
        indicatif::ProgressStyle::with_template(&format!(
            "{label} {{bar:40}} {{pos}} evaluations, {{elapsed_precise}} elapsed, {{msg}}"
        ))
        .expect("a valid template"),
    );
    bar
}

/// The training objective over a grid of two parameters (the others at the given config's
/// values): `values[j * xs.len() + i]` at `(xs[i], ys[j])`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Surface {
    /// The first parameter's key and values (log-spaced when its bounds are positive).
    pub x_key: String,
    /// Its values.
    pub xs: Vec<f64>,
    /// The second parameter's key.
    pub y_key: String,
    /// Its values.
    pub ys: Vec<f64>,
    /// The objective, row-major by `ys`.
    pub values: Vec<f64>,
}

impl Tuning<'_> {
    /// The training objective on a `points x points` grid of parameters `x_key` and `y_key`
    /// (both tuned keys of the spec) between their bounds.
    pub fn surface(&self, x_key: &str, y_key: &str, points: usize) -> Result<Surface, TuneError> {
        let index = |key: &str| {
            self.keys
                .iter()
                .position(|k| k == key)
                .ok_or_else(|| TuneError::Spec {
                    origin: "--surface".into(),
                    key: key.to_string(),
                    message: format!("one of the tuned parameters {:?}", self.keys),
                })
        };
        let (ix, iy) = (index(x_key)?, index(y_key)?);
        if ix == iy || points < 2 {
            return Err(TuneError::Spec {
                origin: "--surface".into(),
                key: y_key.to_string(),
                message: "two different parameters and at least 2 points a side".into(),
            });
        }
        let axis = |b: &Bound| -> Vec<f64> {
            let (a, z) = b.ends();
            (0..points)
                .map(|k| match k {
                    0 => b.low,
                    k if k + 1 == points => b.high,
                    _ => {
                        let t = a + (z - a) * k as f64 / (points - 1) as f64;
                        if b.log { t.exp() } else { t }.clamp(b.low, b.high)
                    }
                })
                .collect()
        };
        let (xs, ys) = (axis(&self.bounds[ix]), axis(&self.bounds[iy]));
        let start = self.start_values()?;
        let mut values = Vec::with_capacity(points * points);
        for y in &ys {
            for x in &xs {
                let mut v = start.clone();
                v[ix] = *x;
                v[iy] = *y;
                let config = self.config(&v)?;
                values.push(self.objective(config.as_ref(), false)?);
                if let Some(bar) = &self.progress {
                    bar.inc(1);
                }
            }
        }
        Ok(Surface {
            x_key: x_key.to_string(),
            xs,
            y_key: y_key.to_string(),
            ys,
            values,
        })
    }
}

/// The tuned config as a user runs it: the evidence scoring switched back off.
fn without_evidence(config: Box<dyn FilterConfig>) -> Result<Box<dyn FilterConfig>, TuneError> {
    let mut table = toml::Table::try_from(&config).map_err(|e| TuneError::Data(e.to_string()))?;
    table.remove("evidence");
    toml::Value::Table(table)
        .try_into()
        .map_err(|e: toml::de::Error| TuneError::Data(e.message().to_string()))
}

/// A dotted key's numeric value in a config table.
fn lookup(table: &toml::Table, key: &str) -> Option<f64> {
    let mut parts = key.split('.').peekable();
    let mut current = table;
    while let Some(part) = parts.next() {
        let value = current.get(part)?;
        if parts.peek().is_none() {
            return match value {
                toml::Value::Float(f) => Some(*f),
                toml::Value::Integer(i) => Some(*i as f64),
                _ => None,
            };
        }
        current = value.as_table()?;
    }
    None
}

#[cfg(test)]
mod tests;
