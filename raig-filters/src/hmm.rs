//! The RAIG filter: the windowed forward algorithm over a discretised rate (paper Section III),
//! generic over the four model traits. Each step places a window of states (centred by the
//! prefilter, the mean of the bias-corrected readings), propagates the previous posterior
//! through the motion model into it, multiplies by the observation terms and normalises. All
//! buffers are sized when the filter is built: a step allocates nothing (with smoothing enabled,
//! the tape of `crate::smooth` grows by one amortised push a frame).

use raig_core::config::{
    BiasModelConfig, BuildContext, FilterConfig, MotionModelConfig, NoiseModelConfig, WindowConfig,
};
use raig_core::grid::{DEFAULT_FULL_SCALE_DPS, DEFAULT_STEP_DPS};
use raig_core::{
    ArrayShape, BiasModel, ConfigError, FilterDiagnostics, Frame, InitialConditions, MotionModel,
    NoiseModel, PosteriorView, RateEstimate, RateFilter, RateGrid, ResetError, Smoothing,
    SmoothingError, StateWindow, WindowSpan,
};
use raig_models::{
    GaussianNoiseConfig, PrefilterWindowConfig, RandomWalkBiasConfig, ZeroVelocityConfig,
};
use serde::{Deserialize, Serialize};

use crate::faults::{FaultConfig, FaultMonitor, Matching, Screened};
use crate::kernel::{Combined, combine, gaussian_weights, lane_dot, predict};
use crate::smooth::{Observation, Passes, Tape, TapeStep};

/// What one step produced, beyond the estimate.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepOutput {
    /// Maximum-a-posteriori rate (the paper's estimate), deg/s.
    pub map_dps: f64,
    /// Posterior mean, deg/s.
    pub mean_dps: f64,
    /// Posterior standard deviation, deg/s.
    pub std_dps: f64,
    /// Log of this step's normalising constant (up to the observation model's constant).
    pub log_likelihood: f64,
    /// The window of active states.
    pub span: WindowSpan,
    /// Prior mass that fell outside the window when propagating.
    pub dropped_fraction: f64,
    /// Whether all mass vanished and the filter restarted from the observation alone.
    pub reinitialised: bool,
    /// The prefilter (mean of the bias-corrected readings of the active gyros) that placed the
    /// window, deg/s.
    pub prefilter_dps: f64,
    /// Whether the grid could not hold this frame (the prefilter beyond the grid, no usable
    /// gyro, or the posterior's peak on the window's edge): the estimate is the prefilter and
    /// no bias was learnt.
    pub off_grid: bool,
    /// Gyros used this frame.
    pub active_gyros: usize,
}

/// The windowed forward algorithm.
pub struct WindowedForward<N, B, M, W> {
    grid: RateGrid,
    noise: N,
    bias: B,
    motion: M,
    window: W,
    posterior: Vec<f64>,
    predicted: Vec<f64>,
    log_likelihood: Vec<f64>,
    scratch: Vec<f64>,
    span: Option<WindowSpan>,
    last: StepOutput,
    steps: u64,
    reinitialisations: u64,
    dropped_sum: f64,
    log_likelihood_sum: f64,
    faults: FaultMonitor,
    off_grid_steps: u64,
    off_grid_episodes: u64,
    edge_steps: u64,
    shape: ArrayShape,
    /// What the smoothing passes need, when enabled.
    tape: Option<Tape>,
    /// The predictive log-likelihood of the readings, when enabled.
    evidence: Option<Evidence>,
    /// Rounds of bias re-estimation of the passes over the whole log (see [`crate::smooth`]).
    bias_rounds: usize,
}

impl<N: NoiseModel, B: BiasModel, M: MotionModel, W: StateWindow> WindowedForward<N, B, M, W> {
    /// A filter on `grid` with these models and no fault detection (the paper's algorithm);
    /// buffers are sized here.
    pub fn new(grid: RateGrid, noise: N, bias: B, motion: M, window: W) -> Self {
        let max_len = window.max_len(&grid);
        let scratch = motion.scratch_len(max_len);
        Self {
            grid,
            noise,
            bias,
            motion,
            window,
            posterior: vec![0.0; max_len],
            predicted: vec![0.0; max_len],
            log_likelihood: vec![0.0; max_len],
            scratch: vec![0.0; scratch],
            span: None,
            last: StepOutput::default(),
            steps: 0,
            reinitialisations: 0,
            dropped_sum: 0.0,
            log_likelihood_sum: 0.0,
            faults: FaultMonitor::disabled().with_matching(Matching::EveryFrame),
            off_grid_steps: 0,
            off_grid_episodes: 0,
            edge_steps: 0,
            shape: ArrayShape::default(),
            tape: None,
            evidence: None,
            bias_rounds: 1,
        }
    }

    /// The same filter for an array of this shape (what its config's `build` knows): `reset`
    /// refuses initial conditions of another gyro count or sample period.
    pub fn with_shape(mut self, shape: ArrayShape) -> Self {
        self.shape = shape;
        self
    }

    /// Record, from the next `reset` on, what the offline passes need
    /// ([`RateFilter::enable_smoothing`]).
    pub fn record_tape(&mut self) {
        let mut tape = Tape::default();
        tape.clear();
        self.tape = Some(tape);
    }

    /// Score every frame by its predictive log-likelihood `ln p(z_t | z_<t)`: the Gaussian
    /// noise density of the readings (its normaliser included) averaged over the frame's
    /// prediction, the prior before the observation (diagnostics `evidence`, nats summed over
    /// the scored frames, and `evidence_frames`). The objective `raig tune` maximises without
    /// truth; frames off the grid are not scored, and the mass the window leaves out counts as
    /// 0. Costs one more weighting of the window a step; needs a Gaussian noise model.
    pub fn score_evidence(&mut self) {
        self.evidence = Some(Evidence {
            weights: vec![0.0; self.posterior.len()],
            ..Evidence::default()
        });
    }

    /// The same filter with `rounds` rounds of bias re-estimation in the passes over the whole
    /// log (default 1, when the bias model has a time constant; 0 keeps the forward pass's
    /// biases). See [`crate::smooth`].
    pub fn with_bias_rounds(mut self, rounds: usize) -> Self {
        self.bias_rounds = rounds;
        self
    }

    /// The same filter with this fault monitor.
    pub fn with_faults(mut self, faults: FaultMonitor) -> Self {
        self.faults = faults.with_matching(Matching::EveryFrame);
        self
    }

    /// The fault monitor (its intervals, after a run).
    pub fn faults(&self) -> &FaultMonitor {
        &self.faults
    }

    /// The bias model (its current estimates).
    pub fn bias(&self) -> &B {
        &self.bias
    }

    /// The last step's output.
    pub fn last_step(&self) -> &StepOutput {
        &self.last
    }

    /// The posterior over the last window (sums to 1).
    pub fn posterior(&self) -> &[f64] {
        let len = self.span.map_or(0, |s| s.len);
        &self.posterior[..len]
    }

    /// Fixed-interval smoothing of the last run (after [`RateFilter::enable_smoothing`]),
    /// calling `visit(t, window, posterior)` for every frame on the grid, from the last to the
    /// first: frame `t`'s posterior over its window given the whole run (see
    /// [`crate::smooth`] for the model it smooths).
    pub fn smoothed_posteriors(
        &self,
        mut visit: impl FnMut(usize, WindowSpan, &[f64]),
    ) -> Result<(), SmoothingError> {
        let tape = self.tape.as_ref().ok_or(SmoothingError::NotRecorded)?;
        self.passes(tape).fixed_interval_each(|t, gamma, _| {
            if let Some(g) = gamma {
                visit(t, tape.steps[t].span, g);
            }
        });
        Ok(())
    }

    fn passes<'a>(&'a self, tape: &'a Tape) -> Passes<'a, M> {
        Passes {
            motion: &self.motion,
            grid: &self.grid,
            tape,
            max_len: self.posterior.len(),
            rebiased: None,
        }
    }

    /// The rate grid.
    pub fn grid(&self) -> &RateGrid {
        &self.grid
    }

    /// One step, with every output.
    pub fn step_full(&mut self, rates_dps: &[f64], dt_s: f64) -> StepOutput {
        // Every frame's readings rescaled to the array's mean gain (with gain matching on),
        // for the likelihood and the bias model alike: the implicit biases then hold each
        // gyro's offset, not its scale-factor disagreement with the estimate, and a gyro that
        // leaves the estimate on fast legs only (a clipped one) does not change the array's
        // gain there (see `FaultConfig::gain_matching`; the monitor is set to
        // `Matching::EveryFrame`).
        let full_scale_dps = self.faults.full_scale_dps();
        let mut screened = self.faults.screen(rates_dps, self.bias.biases_dps(), dt_s);
        let rates_dps = screened.readings_dps;
        let active = screened.active;
        let biases = self.bias.biases_dps();
        let prefilter = screened.mean_dps(biases);
        let active_count = screened.active_count();
        let max_len = self.posterior.len();
        let mut span = self.window.place(&self.grid, prefilter);
        span.len = span.len.min(max_len);
        // The grid cannot hold this frame when the prefilter lies beyond the window it placed
        // (a window pinned at the grid's edge: the rate is off the grid).
        let inside = prefilter >= self.grid.rate_dps(span.start)
            && prefilter <= self.grid.rate_dps(span.start + span.len - 1);
        if active_count == 0 || !inside {
            let prefilter_std = Self::prefilter_std_dps(&screened, full_scale_dps, &self.grid);
            return self.off_grid_step(prefilter, prefilter_std, active_count, dt_s);
        }
        let len = span.len;

        // Observation weights exp(log-likelihood - peak): from the combined quadratic when both
        // models are Gaussian in the rate (a few exponentials per window), else state by state.
        let step = self.grid.step_dps();
        let weights = &mut self.log_likelihood[..len];
        let noise_quadratic = self
            .noise
            .quadratic_log_likelihood(rates_dps, biases, active);
        let quadratic = match (
            noise_quadratic,
            self.bias.quadratic_log_likelihood(rates_dps, active, dt_s),
        ) {
            (Some(a), Some(b)) => Some(a.plus(b)),
            _ => None,
        };
        let peak = match quadratic {
            Some(q) => gaussian_weights(weights, self.grid.rate_dps(span.start), step, q),
            None => {
                weights.fill(0.0);
                self.noise
                    .add_log_likelihood(&self.grid, span, rates_dps, biases, active, weights);
                self.bias
                    .add_log_likelihood(&self.grid, span, rates_dps, active, dt_s, weights);
                let peak = weights.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
                weights.iter_mut().for_each(|l| *l = (*l - peak).exp());
                peak
            }
        };

        let predicted = &mut self.predicted[..len];
        let previous = self.span.map(|p| (p, &self.posterior[..p.len]));
        let dropped_fraction = predict(
            &self.motion,
            &self.grid,
            previous,
            span,
            predicted,
            &mut self.scratch,
        );
        if let (Some(evidence), Some(q)) = (&mut self.evidence, noise_quadratic) {
            // ln p(z_t | z_<t): the noise density averaged over the prediction.
            let w = &mut evidence.weights[..len];
            let peak = gaussian_weights(w, self.grid.rate_dps(span.start), step, q);
            let value = lane_dot(predicted, w).ln() + peak;
            if value.is_finite() {
                evidence.sum += value;
                evidence.frames += 1;
            } else {
                evidence.unscored += 1;
            }
        }
        let post = &mut self.posterior[..len];
        let Combined {
            log_total,
            s1,
            s2,
            best,
            reinitialised,
        } = combine(post, predicted, weights, peak, step);
        if reinitialised {
            self.reinitialisations += 1;
        }
        let mean_offset = s1;
        // E[d^2] - E[d]^2 can round a hair below zero for a point mass; it is a variance.
        let var = (s2 - mean_offset * mean_offset).max(0.0);
        let mut mean = self.grid.rate_dps(span.start) + mean_offset;
        let mut map_dps = self.grid.rate_dps(span.start + best);
        let mut std_dps = var.sqrt();
        // The posterior's peak on an edge of the window (not of the grid): the window cut the
        // belief off, the peak is an artefact of where it was placed. Follow the prefilter and
        // learn nothing from this frame.
        let at_edge = (best == 0 && span.start > 0)
            || (best + 1 == len && span.start + len < self.grid.len());
        if at_edge {
            self.edge_steps += 1;
            map_dps = prefilter;
            mean = prefilter;
            std_dps = std_dps.max(Self::prefilter_std_dps(
                &screened,
                full_scale_dps,
                &self.grid,
            ));
        } else {
            let learn = screened.learnable_at(map_dps);
            self.bias.update(rates_dps, learn, map_dps, dt_s);
        }
        self.span = Some(span);
        self.steps += 1;
        self.dropped_sum += dropped_fraction;
        let log_likelihood = if reinitialised {
            peak
        } else {
            log_total + peak
        };
        if log_likelihood.is_finite() {
            self.log_likelihood_sum += log_likelihood;
        }
        self.last = StepOutput {
            map_dps,
            mean_dps: mean,
            std_dps,
            log_likelihood,
            span,
            dropped_fraction,
            reinitialised,
            prefilter_dps: prefilter,
            off_grid: at_edge,
            active_gyros: active_count,
        };
        if let Some(tape) = &mut self.tape {
            tape.push(
                TapeStep {
                    span,
                    observation: match quadratic {
                        Some(q) => Observation::Quadratic(q),
                        None => Observation::Dense { offset: 0, peak },
                    },
                    reinitialised,
                    edge: at_edge,
                    forward: RateEstimate {
                        rate_dps: map_dps,
                        rate_std_dps: Some(std_dps),
                    },
                    dt_s,
                },
                quadratic.is_none().then_some(&self.log_likelihood[..len]),
                &self.posterior[..len],
            );
        }
        self.last
    }

    /// The prefilter's standard deviation, deg/s: the used gyros' combined noise
    /// ([`Screened::combined_std_dps`]); with none used, the full scale (or the grid's range)
    /// stands for the unknown amount by which the rate exceeds the prefilter. Only a frame the
    /// grid cannot hold reports it, so it is not computed every frame.
    fn prefilter_std_dps(
        screened: &Screened<'_>,
        full_scale_dps: Option<f64>,
        grid: &RateGrid,
    ) -> f64 {
        screened
            .combined_std_dps()
            .unwrap_or_else(|| full_scale_dps.unwrap_or(grid.rate_dps(grid.len() - 1).abs()))
    }

    /// A frame the grid cannot hold: report the prefilter, learn no bias, and restart the
    /// posterior (from the observation alone) when the rate is back on the grid.
    fn off_grid_step(
        &mut self,
        prefilter: f64,
        prefilter_std: f64,
        active: usize,
        dt_s: f64,
    ) -> StepOutput {
        if self.span.is_some() || self.steps == 0 {
            self.off_grid_episodes += 1;
        }
        self.off_grid_steps += 1;
        self.steps += 1;
        self.span = None;
        self.last = StepOutput {
            map_dps: prefilter,
            mean_dps: prefilter,
            std_dps: prefilter_std,
            log_likelihood: 0.0,
            span: WindowSpan { start: 0, len: 0 },
            dropped_fraction: 0.0,
            reinitialised: false,
            prefilter_dps: prefilter,
            off_grid: true,
            active_gyros: active,
        };
        if let Some(tape) = &mut self.tape {
            tape.push(
                TapeStep {
                    span: WindowSpan { start: 0, len: 0 },
                    observation: Observation::None,
                    reinitialised: false,
                    edge: false,
                    forward: RateEstimate {
                        rate_dps: prefilter,
                        rate_std_dps: Some(prefilter_std),
                    },
                    dt_s,
                },
                None,
                &[],
            );
        }
        self.last
    }
}

/// The running predictive log-likelihood of the readings.
#[derive(Clone, Debug, Default)]
struct Evidence {
    weights: Vec<f64>,
    sum: f64,
    frames: u64,
    unscored: u64,
}

impl<N: NoiseModel, B: BiasModel, M: MotionModel, W: StateWindow> RateFilter
    for WindowedForward<N, B, M, W>
{
    fn name(&self) -> &str {
        "hmm"
    }

    fn reset(&mut self, init: &InitialConditions) -> Result<(), ResetError> {
        self.shape.check(init)?;
        self.noise.reset(init);
        self.bias.reset(&init.biases_dps);
        self.span = None;
        self.steps = 0;
        self.reinitialisations = 0;
        self.dropped_sum = 0.0;
        self.log_likelihood_sum = 0.0;
        self.faults.reset(init);
        self.off_grid_steps = 0;
        self.off_grid_episodes = 0;
        self.edge_steps = 0;
        self.last = StepOutput::default();
        if let Some(tape) = &mut self.tape {
            tape.clear();
        }
        if let Some(evidence) = &mut self.evidence {
            (evidence.sum, evidence.frames, evidence.unscored) = (0.0, 0, 0);
        }
        Ok(())
    }

    fn step(&mut self, frame: &Frame<'_>, dt_s: f64) -> RateEstimate {
        let out = self.step_full(frame.rates_dps, dt_s);
        RateEstimate {
            rate_dps: out.map_dps,
            rate_std_dps: Some(out.std_dps),
        }
    }

    fn diagnostics(&self) -> FilterDiagnostics {
        let steps = self.steps.max(1) as f64;
        let mut d = FilterDiagnostics::from([
            ("steps".to_string(), self.steps as f64),
            (
                "reinitialisations".to_string(),
                self.reinitialisations as f64,
            ),
            (
                "mean_dropped_fraction".to_string(),
                self.dropped_sum / steps,
            ),
            ("log_likelihood".to_string(), self.log_likelihood_sum),
            ("off_grid_steps".to_string(), self.off_grid_steps as f64),
            (
                "off_grid_episodes".to_string(),
                self.off_grid_episodes as f64,
            ),
            ("window_edge_steps".to_string(), self.edge_steps as f64),
        ]);
        if let Some(tape) = &self.tape {
            d.insert("smoothing_tape_bytes".to_string(), tape.bytes() as f64);
        }
        if let Some(e) = &self.evidence {
            d.insert("evidence".to_string(), e.sum);
            d.insert("evidence_frames".to_string(), e.frames as f64);
            d.insert("evidence_unscored_frames".to_string(), e.unscored as f64);
        }
        self.faults.add_diagnostics(&mut d);
        d
    }

    fn enable_smoothing(&mut self) -> Result<(), SmoothingError> {
        self.record_tape();
        Ok(())
    }

    fn smoothed(&self, smoothing: Smoothing) -> Result<Vec<RateEstimate>, SmoothingError> {
        let tape = self.tape.as_ref().ok_or(SmoothingError::NotRecorded)?;
        let bias = crate::smooth::BiasRounds {
            time_constant_s: self.bias.time_constant_s(),
            rounds: self.bias_rounds,
        };
        crate::smooth::smooth(&self.passes(tape), smoothing, bias)
    }

    fn posterior_view(&self) -> Option<PosteriorView<'_>> {
        let span = self.span?;
        Some(PosteriorView {
            first_rate_dps: self.grid.rate_dps(span.start),
            resolution_dps: self.grid.step_dps(),
            probabilities: &self.posterior[..span.len],
            prefilter_dps: self.last.prefilter_dps,
        })
    }
}

/// Config of the RAIG filter (TOML: `type = "hmm"`), every model a table with its own `type`.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HmmFilterConfig {
    /// The rate grid (default: 1/512 deg/s over +-500 deg/s, or over the sensor's full scale
    /// or the data's largest reading when that is wider).
    #[serde(default)]
    pub grid: HmmGridConfig,
    /// The window of active states (default `prefilter`, 128 states).
    #[serde(default = "default_window")]
    pub window: Box<dyn WindowConfig>,
    /// The angle-random-walk model (default `gaussian`, sigma from the calibration).
    #[serde(default = "default_noise")]
    pub noise: Box<dyn NoiseModelConfig>,
    /// The bias model (default `random-walk`).
    #[serde(default = "default_bias")]
    pub bias: Box<dyn BiasModelConfig>,
    /// The motion model (default `zero-velocity`, peak 10).
    #[serde(default = "default_motion")]
    pub motion: Box<dyn MotionModelConfig>,
    /// Fault detection and exclusion (saturated, stuck and outlying gyros).
    #[serde(default)]
    pub faults: FaultConfig,
    /// An offline pass over the whole log: `"fixed-interval"`, `"lag:2s"` or `"viterbi"`
    /// (absent: the forward filter's estimates). See [`crate::smooth`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub smooth: Option<Smoothing>,
    /// With `smooth` over the whole log (fixed-interval, Viterbi): rounds of re-estimating the
    /// biases from a smoothing, non-causally over the bias model's time constant, each followed
    /// by smoothing again under them (default 1, at most [`MAX_BIAS_ROUNDS`]); 0 keeps the
    /// forward pass's biases.
    #[serde(default = "one_round", skip_serializing_if = "is_one_round")]
    pub smooth_bias_rounds: usize,
    /// Score every frame by its predictive log-likelihood (diagnostic `evidence`; see
    /// [`WindowedForward::score_evidence`]); needs `noise.type = "gaussian"`.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub evidence: bool,
}

/// The HMM's rate grid (TOML: the `grid` table): a step and, optionally, a half-range; or an
/// explicit grid (`min_dps` and `len` with the step).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HmmGridConfig {
    /// Spacing of the states, deg/s (the paper's 1/512).
    pub step_dps: f64,
    /// The grid covers +-range_dps; absent: +-500 deg/s, or the sensor's full scale (or the
    /// data's largest reading) plus 5% when that is wider.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub range_dps: Option<f64>,
    /// Rate of state 0, deg/s, for an explicit grid (with `len`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub min_dps: Option<f64>,
    /// Number of states of an explicit grid (with `min_dps`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub len: Option<usize>,
}

impl Default for HmmGridConfig {
    fn default() -> Self {
        Self {
            step_dps: DEFAULT_STEP_DPS,
            range_dps: None,
            min_dps: None,
            len: None,
        }
    }
}

/// Grids beyond this many states are refused (a window moves over them, but a learned model or
/// a full-grid window would allocate per state): 100 million states.
pub const MAX_GRID_STATES: f64 = 1e8;

impl HmmGridConfig {
    /// The grid for `context`; errors name the key (relative to `grid`).
    pub fn grid(&self, context: &BuildContext) -> Result<RateGrid, ConfigError> {
        raig_core::config::require_positive("step_dps", self.step_dps, "deg/s")?;
        let grid = match (self.min_dps, self.len) {
            (Some(min), Some(len)) => RateGrid::new(min, self.step_dps, len)?,
            (None, None) => {
                let range = match (self.range_dps, context.rate_range_dps) {
                    (Some(r), _) => {
                        raig_core::config::require_positive("range_dps", r, "deg/s")?;
                        r
                    }
                    (None, Some(r)) if r * 1.05 > DEFAULT_FULL_SCALE_DPS => r * 1.05,
                    _ => DEFAULT_FULL_SCALE_DPS,
                };
                let states = 2.0 * (range / self.step_dps).ceil() + 1.0;
                if states > MAX_GRID_STATES {
                    return Err(ConfigError::invalid(
                        "step_dps",
                        format!(
                            "a step that keeps +-{range} deg/s within {MAX_GRID_STATES:e} states (at least {} deg/s)",
                            2.0 * range / MAX_GRID_STATES
                        ),
                        self.step_dps,
                    ));
                }
                RateGrid::symmetric(range, self.step_dps)?
            }
            _ => {
                return Err(ConfigError::invalid(
                    if self.min_dps.is_some() {
                        "len"
                    } else {
                        "min_dps"
                    },
                    "min_dps and len together (an explicit grid), or neither",
                    "only one of them",
                ));
            }
        };
        // A grid much coarser than the noise cannot resolve the rate: at least 16 states across
        // the range the window covers.
        if grid.len() < 16 {
            return Err(ConfigError::invalid(
                "step_dps",
                format!(
                    "a step that gives the grid at least 16 states (this one gives {})",
                    grid.len()
                ),
                self.step_dps,
            ));
        }
        Ok(grid)
    }
}

impl From<RateGrid> for HmmGridConfig {
    fn from(grid: RateGrid) -> Self {
        Self {
            step_dps: grid.step_dps(),
            range_dps: None,
            min_dps: Some(grid.rate_dps(0)),
            len: Some(grid.len()),
        }
    }
}
fn default_window() -> Box<dyn WindowConfig> {
    Box::new(PrefilterWindowConfig::default())
}
fn default_noise() -> Box<dyn NoiseModelConfig> {
    Box::new(GaussianNoiseConfig::default())
}
fn default_bias() -> Box<dyn BiasModelConfig> {
    Box::new(RandomWalkBiasConfig::default())
}
fn default_motion() -> Box<dyn MotionModelConfig> {
    Box::new(ZeroVelocityConfig::default())
}

impl Default for HmmFilterConfig {
    fn default() -> Self {
        Self {
            grid: HmmGridConfig::default(),
            window: default_window(),
            noise: default_noise(),
            bias: default_bias(),
            motion: default_motion(),
            faults: FaultConfig::default(),
            smooth: None,
            smooth_bias_rounds: 1,
            evidence: false,
        }
    }
}

/// The most rounds of bias re-estimation `smooth_bias_rounds` takes.
pub const MAX_BIAS_ROUNDS: usize = 10;

fn one_round() -> usize {
    1
}

fn is_one_round(rounds: &usize) -> bool {
    *rounds == 1
}

/// The filter `HmmFilterConfig` builds: every model boxed.
pub type DynWindowedForward = WindowedForward<
    Box<dyn NoiseModel>,
    Box<dyn BiasModel>,
    Box<dyn MotionModel>,
    Box<dyn StateWindow>,
>;

#[typetag::serde(name = "hmm")]
impl FilterConfig for HmmFilterConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        self.grid
            .grid(&BuildContext::new(1, 0.01))
            .map_err(|e| e.within("grid"))?;
        self.faults.validate().map_err(|e| e.within("faults"))?;
        self.window.validate().map_err(|e| e.within("window"))?;
        self.noise.validate().map_err(|e| e.within("noise"))?;
        self.bias.validate().map_err(|e| e.within("bias"))?;
        self.motion.validate().map_err(|e| e.within("motion"))?;
        if self.smooth_bias_rounds > MAX_BIAS_ROUNDS {
            return Err(ConfigError::invalid(
                "smooth_bias_rounds",
                format!("at most {MAX_BIAS_ROUNDS} rounds"),
                self.smooth_bias_rounds,
            ));
        }
        if self.evidence {
            let noise = self
                .noise
                .build(&BuildContext::new(1, 0.01))
                .map_err(|e| e.within("noise"))?;
            if noise
                .quadratic_log_likelihood(&[0.0], &[0.0], &[true])
                .is_none()
            {
                return Err(ConfigError::Incompatible {
                    key: "evidence".into(),
                    message: "the predictive log-likelihood needs a Gaussian noise model (noise.type = \"gaussian\")".into(),
                });
            }
        }
        Ok(())
    }

    fn build(&self, context: &BuildContext) -> Result<Box<dyn RateFilter>, ConfigError> {
        self.validate()?;
        let grid = self.grid.grid(context).map_err(|e| e.within("grid"))?;
        let context = BuildContext {
            grid,
            ..context.clone()
        };
        let window = self
            .window
            .build(&context)
            .map_err(|e| e.within("window"))?;
        let noise = self.noise.build(&context).map_err(|e| e.within("noise"))?;
        let bias = self.bias.build(&context).map_err(|e| e.within("bias"))?;
        let motion = self
            .motion
            .build(&context)
            .map_err(|e| e.within("motion"))?;
        let mut filter: DynWindowedForward =
            WindowedForward::new(grid, noise, bias, motion, window)
                .with_faults(FaultMonitor::new(
                    self.faults.clone(),
                    context.full_scale_dps,
                ))
                .with_shape(ArrayShape::new(context.n_gyros, context.sample_period_s))
                .with_bias_rounds(self.smooth_bias_rounds);
        if self.smooth.is_some() {
            filter.record_tape();
        }
        if self.evidence {
            filter.score_evidence();
        }
        Ok(Box::new(filter))
    }

    fn smoothing(&self) -> Option<Smoothing> {
        self.smooth
    }
}
