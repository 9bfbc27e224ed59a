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

use crate::faults::{FaultConfig, FaultMonitor};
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
    /// The frame's readings rescaled to the array's mean gain (scratch).
    matched_dps: Vec<f64>,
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
            faults: FaultMonitor::disabled(),
            off_grid_steps: 0,
            off_grid_episodes: 0,
            edge_steps: 0,
            shape: ArrayShape::default(),
            tape: None,
            evidence: None,
            bias_rounds: 1,
            matched_dps: Vec::new(),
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
        self.faults = faults;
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
        let check = self.faults.check(rates_dps, self.bias.biases_dps(), dt_s);
        // Every frame's readings rescaled to the array's mean gain (with gain matching on),
        // for the likelihood and the bias model alike: the implicit biases then hold each
        // gyro's offset, not its scale-factor disagreement with the estimate, and a gyro that
        // leaves the estimate on fast legs only (a clipped one) does not change the array's
        // gain there (see `FaultConfig::gain_matching`).
        self.faults
            .whole_array_readings(rates_dps, &mut self.matched_dps);
        let rates_dps = &self.matched_dps[..];
        let biases = self.bias.biases_dps();
        let active = self.faults.active();
        let mut sum = 0.0f64;
        for (i, on) in active.iter().enumerate() {
            if *on {
                sum += rates_dps[i] - biases[i];
            }
        }
        let prefilter = if check.active > 0 {
            sum / check.active as f64
        } else if check.fallback_dps.is_finite() {
            check.fallback_dps
        } else {
            0.0
        };
        let max_len = self.posterior.len();
        let mut span = self.window.place(&self.grid, prefilter);
        span.len = span.len.min(max_len);
        // The grid cannot hold this frame when the prefilter lies beyond the window it placed
        // (a window pinned at the grid's edge: the rate is off the grid).
        let inside = prefilter >= self.grid.rate_dps(span.start)
            && prefilter <= self.grid.rate_dps(span.start + span.len - 1);
        if check.active == 0 || !inside {
            let prefilter_std = self.prefilter_std_dps(check.active);
            return self.off_grid_step(prefilter, prefilter_std, check.active, dt_s);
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
            std_dps = std_dps.max(self.prefilter_std_dps(check.active));
        } else {
            let learn = self.faults.learnable_at(map_dps);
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
            active_gyros: check.active,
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

    /// The prefilter's standard deviation, deg/s, for the `active` gyros of the last check
    /// (only a frame the grid cannot hold reports it, so it is not computed every frame).
    fn prefilter_std_dps(&self, active: usize) -> f64 {
        if active > 0 {
            let mut inverse_variance = 0.0f64;
            for (on, s) in self.faults.active().iter().zip(self.faults.sigma_dps()) {
                if *on {
                    inverse_variance += 1.0 / (s * s);
                }
            }
            (1.0 / inverse_variance).sqrt()
        } else {
            // Every gyro saturated or faulty: the rate is at least the prefilter, by an
            // unknown amount; the full scale (or the grid's range) stands for that.
            self.faults
                .full_scale_dps()
                .unwrap_or(self.grid.rate_dps(self.grid.len() - 1).abs())
        }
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

/// The prior of a step: the previous posterior propagated through the motion model into
/// `span` (uniform on the first step after a start or an off-grid frame). Returns the mass
/// that fell outside the window. The forward pass and the smoothing passes' recomputation
/// share it, so they produce the same floats.
pub(crate) fn predict<M: MotionModel>(
    motion: &M,
    grid: &RateGrid,
    previous: Option<(WindowSpan, &[f64])>,
    span: WindowSpan,
    predicted: &mut [f64],
    scratch: &mut [f64],
) -> f64 {
    match previous {
        Some((from, prior)) => {
            motion.propagate(grid, from, prior, span, predicted, scratch);
            (1.0 - lane_sum(predicted)).clamp(0.0, 1.0)
        }
        None => {
            predicted.fill(1.0 / span.len as f64);
            0.0
        }
    }
}

/// A step's posterior, normalised: its log normaliser and moments.
pub(crate) struct Combined {
    /// `ln` of the unnormalised total (relative to the observation peak).
    pub log_total: f64,
    /// `E[k step]` and `E[(k step)^2]`, offsets from the window's start, deg/s and (deg/s)^2.
    pub s1: f64,
    pub s2: f64,
    /// The MAP state (first of equal weights).
    pub best: usize,
    /// All mass vanished: the posterior restarted from the observation alone.
    pub reinitialised: bool,
}

/// Scaled recursion: `post = predicted * weights`, normalised, with its moments in the same
/// pass (about the window start, to keep the variance well conditioned). When all mass
/// vanishes (a jump the window missed, a wild reading), the posterior restarts from the
/// observation alone.
pub(crate) fn combine(
    post: &mut [f64],
    predicted: &[f64],
    weights: &[f64],
    peak: f64,
    step: f64,
) -> Combined {
    let (mut total, mut s1, mut s2, mut best) =
        moments(post, step, predicted, weights, |p, w| p * w);
    let mut reinitialised = false;
    if !(total > 0.0 && total.is_finite() && peak.is_finite()) {
        reinitialised = true;
        (total, s1, s2, best) = moments(post, step, weights, weights, |w, _| {
            if peak.is_finite() && w.is_finite() {
                w
            } else {
                1.0
            }
        });
    }
    let inverse = 1.0 / total;
    for p in post.iter_mut() {
        *p *= inverse;
    }
    Combined {
        log_total: total.ln(),
        s1: s1 * inverse,
        s2: s2 * inverse,
        best,
        reinitialised,
    }
}

/// Anchor the exact exponential every this many states in [`gaussian_weights`]; in between,
/// products of ratios (rounding grows with the square of the run, about 3e-14 here).
const WEIGHT_ANCHOR: usize = 16;

/// Full runs of [`WEIGHT_ANCHOR`] states that [`gaussian_weights`] advances together (a
/// default window of 128 states centred on the estimate has four each side).
const LOCKSTEP_RUNS: usize = 4;

/// `out[k] = exp(log L(x0 + k h) - peak)` for a quadratic log-likelihood `L`, with `peak` the
/// largest log-likelihood in the window (returned, offset included). Outward from the best
/// state the ratio of neighbours is itself geometric, so a run costs two exponentials and two
/// products per state; the exact value is recomputed every `WEIGHT_ANCHOR` states.
///
/// The runs are independent, so four full ones of a direction advance together, one state of
/// each per step (their chains of products overlap instead of waiting on each other, four
/// wide); each value is the same product as in a run-by-run pass (a test checks it bit for
/// bit).
pub(crate) fn gaussian_weights(out: &mut [f64], x0: f64, h: f64, q: raig_core::Quadratic) -> f64 {
    match weight_runs(out, x0, h, q) {
        Ok(runs) => {
            weights_in_lockstep(out, x0, h, q, &runs);
            q.offset + runs.peak
        }
        Err(value) => value,
    }
}

/// The weights of [`gaussian_weights`] from its `runs`, four full runs at a time.
fn weights_in_lockstep(
    out: &mut [f64],
    x0: f64,
    h: f64,
    q: raig_core::Quadratic,
    runs: &WeightRuns,
) {
    let &WeightRuns {
        best,
        peak,
        ratio_step,
    } = runs;
    let (len, a) = (out.len(), q.curvature);
    let log_l = |d: f64| -0.5 * a * d * d;
    // Upward runs start at `best`, `best + 16`, ...; four full ones at a time, then one by one
    // (the last may be short).
    let mut k = best;
    while len - k >= LOCKSTEP_RUNS * WEIGHT_ANCHOR {
        let mut w = [0.0; LOCKSTEP_RUNS];
        let mut ratio = [0.0; LOCKSTEP_RUNS];
        for r in 0..LOCKSTEP_RUNS {
            let d = x0 + (k + r * WEIGHT_ANCHOR) as f64 * h - q.centre_dps;
            w[r] = (log_l(d) - peak).exp();
            ratio[r] = (-a * h * d - 0.5 * a * h * h).exp();
        }
        let block: &mut [f64; LOCKSTEP_RUNS * WEIGHT_ANCHOR] = (&mut out
            [k..k + LOCKSTEP_RUNS * WEIGHT_ANCHOR])
            .try_into()
            .expect("a block of four runs");
        for r in 0..LOCKSTEP_RUNS {
            block[r * WEIGHT_ANCHOR] = w[r];
        }
        for step in 1..WEIGHT_ANCHOR {
            for r in 0..LOCKSTEP_RUNS {
                w[r] *= ratio[r];
                ratio[r] *= ratio_step;
                block[r * WEIGHT_ANCHOR + step] = w[r];
            }
        }
        k += LOCKSTEP_RUNS * WEIGHT_ANCHOR;
    }
    while k < len {
        let end = (k + WEIGHT_ANCHOR).min(len);
        weight_run_up(out, k, end, x0, h, q.centre_dps, a, peak, ratio_step);
        k = end;
    }
    // Downward runs end at `best - 1`, `best - 17`, ... and go down; four full ones at a
    // time, then one by one (the last may be short).
    let mut k = best;
    while k >= LOCKSTEP_RUNS * WEIGHT_ANCHOR {
        let mut w = [0.0; LOCKSTEP_RUNS];
        let mut ratio = [0.0; LOCKSTEP_RUNS];
        for r in 0..LOCKSTEP_RUNS {
            let d = x0 + (k - 1 - r * WEIGHT_ANCHOR) as f64 * h - q.centre_dps;
            w[r] = (log_l(d) - peak).exp();
            ratio[r] = (a * h * d - 0.5 * a * h * h).exp();
        }
        let bottom = k - LOCKSTEP_RUNS * WEIGHT_ANCHOR;
        let block: &mut [f64; LOCKSTEP_RUNS * WEIGHT_ANCHOR] = (&mut out[bottom..k])
            .try_into()
            .expect("a block of four runs");
        const LAST: usize = LOCKSTEP_RUNS * WEIGHT_ANCHOR - 1;
        for r in 0..LOCKSTEP_RUNS {
            block[LAST - r * WEIGHT_ANCHOR] = w[r];
        }
        for step in 1..WEIGHT_ANCHOR {
            for r in 0..LOCKSTEP_RUNS {
                w[r] *= ratio[r];
                ratio[r] *= ratio_step;
                block[LAST - r * WEIGHT_ANCHOR - step] = w[r];
            }
        }
        k = bottom;
    }
    while k > 0 {
        weight_run_down(out, k, x0, h, q.centre_dps, a, peak, ratio_step);
        k = (k - 1).saturating_sub(WEIGHT_ANCHOR - 1);
    }
}

/// Where [`gaussian_weights`]' runs start: the best state, its log-likelihood and the ratio
/// of neighbouring ratios.
struct WeightRuns {
    best: usize,
    peak: f64,
    ratio_step: f64,
}

/// The runs of [`gaussian_weights`] for `out`, or its value where no run is needed (every
/// weight then written: an empty window, a flat quadratic, a peak that is not finite).
fn weight_runs(
    out: &mut [f64],
    x0: f64,
    h: f64,
    q: raig_core::Quadratic,
) -> Result<WeightRuns, f64> {
    let len = out.len();
    let a = q.curvature;
    if len == 0 {
        return Err(f64::NEG_INFINITY);
    }
    if a == 0.0 {
        out.fill(1.0);
        return Err(q.offset);
    }
    let best = ((q.centre_dps - x0) / h)
        .round()
        .clamp(0.0, (len - 1) as f64) as usize;
    let d = x0 + best as f64 * h - q.centre_dps;
    let peak = -0.5 * a * d * d;
    if !(peak.is_finite() && q.offset.is_finite()) {
        out.fill(f64::NAN);
        return Err(f64::NAN);
    }
    Ok(WeightRuns {
        best,
        peak,
        ratio_step: (-a * h * h).exp(),
    })
}

/// One upward run of [`gaussian_weights`] from state `k` to `end` (at most
/// [`WEIGHT_ANCHOR`] states).
#[allow(clippy::too_many_arguments)]
#[inline]
fn weight_run_up(
    out: &mut [f64],
    k: usize,
    end: usize,
    x0: f64,
    h: f64,
    centre: f64,
    a: f64,
    peak: f64,
    ratio_step: f64,
) {
    let d = x0 + k as f64 * h - centre;
    let mut w = (-0.5 * a * d * d - peak).exp();
    let mut ratio = (-a * h * d - 0.5 * a * h * h).exp();
    out[k] = w;
    for o in &mut out[k + 1..end] {
        w *= ratio;
        ratio *= ratio_step;
        *o = w;
    }
}

/// One downward run of [`gaussian_weights`] from state `k - 1` down (at most
/// [`WEIGHT_ANCHOR`] states, not below 0).
#[allow(clippy::too_many_arguments)]
#[inline]
fn weight_run_down(
    out: &mut [f64],
    k: usize,
    x0: f64,
    h: f64,
    centre: f64,
    a: f64,
    peak: f64,
    ratio_step: f64,
) {
    let top = k - 1;
    let d = x0 + top as f64 * h - centre;
    let mut w = (-0.5 * a * d * d - peak).exp();
    let mut ratio = (a * h * d - 0.5 * a * h * h).exp();
    let bottom = top.saturating_sub(WEIGHT_ANCHOR - 1);
    out[top] = w;
    for o in out[bottom..top].iter_mut().rev() {
        w *= ratio;
        ratio *= ratio_step;
        *o = w;
    }
}

/// Fill `post` with `weight(a[k], b[k])` and return its total, first and second moments of the
/// offset `k * step` from the window start, and the argmax: one pass, inlined per weight
/// function (`a` and `b` are at least as long as `post`).
#[inline(always)]
fn moments(
    post: &mut [f64],
    step: f64,
    a: &[f64],
    b: &[f64],
    weight: impl Fn(f64, f64) -> f64,
) -> (f64, f64, f64, usize) {
    // Four independent lanes (so the sums vectorise), combined in a fixed order; the argmax
    // keeps the first of equal weights, as a single pass would. Each lane's state index is
    // carried as a float (exact below 2^53), so the offset `k * step` is the same product as
    // from the integer, without a conversion per state, and the argmax is a blend.
    const LANES: usize = 4;
    let len = post.len();
    let (a, b) = (&a[..len], &b[..len]);
    let mut total = [0.0; LANES];
    let mut s1 = [0.0; LANES];
    let mut s2 = [0.0; LANES];
    let mut best_w = [f64::NEG_INFINITY; LANES];
    let mut best_k = [f64::INFINITY; LANES];
    let mut index = [0.0, 1.0, 2.0, 3.0];
    let full = len / LANES * LANES;
    for ((chunk, ca), cb) in post[..full]
        .chunks_exact_mut(LANES)
        .zip(a[..full].chunks_exact(LANES))
        .zip(b[..full].chunks_exact(LANES))
    {
        for l in 0..LANES {
            let w = weight(ca[l], cb[l]);
            chunk[l] = w;
            let d = index[l] * step;
            total[l] += w;
            s1[l] += w * d;
            s2[l] += w * d * d;
            let better = w > best_w[l];
            best_w[l] = if better { w } else { best_w[l] };
            best_k[l] = if better { index[l] } else { best_k[l] };
            index[l] += LANES as f64;
        }
    }
    let mut best = best_k.map(|k| {
        if k.is_finite() {
            k as usize
        } else {
            usize::MAX
        }
    });
    for k in full..len {
        let w = weight(a[k], b[k]);
        post[k] = w;
        let d = k as f64 * step;
        total[0] += w;
        s1[0] += w * d;
        s2[0] += w * d * d;
        if w > best_w[0] {
            best_w[0] = w;
            best[0] = k;
        }
    }
    let (mut top_w, mut top) = (f64::NEG_INFINITY, 0usize);
    for l in 0..LANES {
        if best_w[l] > top_w || (best_w[l] == top_w && best[l] < top) {
            top_w = best_w[l];
            top = best[l];
        }
    }
    let sum = |v: [f64; LANES]| (v[0] + v[1]) + (v[2] + v[3]);
    (sum(total), sum(s1), sum(s2), top)
}

/// A dot product in four lanes (vectorisable), combined in a fixed order.
fn lane_dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0; 4];
    let full = a.len() / 4 * 4;
    for (x, y) in a[..full].chunks_exact(4).zip(b[..full].chunks_exact(4)) {
        for l in 0..4 {
            acc[l] += x[l] * y[l];
        }
    }
    let tail: f64 = a[full..].iter().zip(&b[full..]).map(|(x, y)| x * y).sum();
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// The running predictive log-likelihood of the readings.
#[derive(Clone, Debug, Default)]
struct Evidence {
    weights: Vec<f64>,
    sum: f64,
    frames: u64,
    unscored: u64,
}

/// A sum in four lanes (vectorisable), combined in a fixed order.
fn lane_sum(values: &[f64]) -> f64 {
    let mut acc = [0.0; 4];
    let full = values.len() / 4 * 4;
    for chunk in values[..full].chunks_exact(4) {
        for l in 0..4 {
            acc[l] += chunk[l];
        }
    }
    let tail: f64 = values[full..].iter().sum();
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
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
        self.matched_dps.clear();
        self.matched_dps.reserve(init.n_gyros());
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

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// [`gaussian_weights`] as one run after another (the definition the lockstep pass keeps).
    fn gaussian_weights_run_by_run(
        out: &mut [f64],
        x0: f64,
        h: f64,
        q: raig_core::Quadratic,
    ) -> f64 {
        let Ok(WeightRuns {
            best,
            peak,
            ratio_step,
        }) = weight_runs(out, x0, h, q)
        else {
            return gaussian_weights(out, x0, h, q);
        };
        let (len, a) = (out.len(), q.curvature);
        let mut k = best;
        while k < len {
            let end = (k + WEIGHT_ANCHOR).min(len);
            weight_run_up(out, k, end, x0, h, q.centre_dps, a, peak, ratio_step);
            k = end;
        }
        let mut k = best;
        while k > 0 {
            weight_run_down(out, k, x0, h, q.centre_dps, a, peak, ratio_step);
            k = (k - 1).saturating_sub(WEIGHT_ANCHOR - 1);
        }
        q.offset + peak
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]
        /// The lockstep pass gives every weight and the peak bit for bit as the run-by-run
        /// pass, for any window length (beyond the lockstep's runs too), centre (inside the
        /// window, at its edges, far outside) and curvature.
        #[test]
        fn lockstep_weights_equal_the_run_by_run_ones(
            len in 0usize..500,
            centre_states in -50.0f64..550.0,
            log_curvature in -8.0f64..4.0,
            offset in -50.0f64..50.0,
        ) {
            let (x0, h) = (-3.0, 1.0 / 64.0);
            let q = raig_core::Quadratic {
                curvature: 10f64.powf(log_curvature),
                centre_dps: x0 + centre_states * h,
                offset,
            };
            let (mut fast, mut reference) = (vec![0.0; len], vec![0.0; len]);
            let peak = gaussian_weights(&mut fast, x0, h, q);
            let reference_peak = gaussian_weights_run_by_run(&mut reference, x0, h, q);
            prop_assert_eq!(peak.to_bits(), reference_peak.to_bits());
            for (k, (f, r)) in fast.iter().zip(&reference).enumerate() {
                prop_assert_eq!(f.to_bits(), r.to_bits(), "state {} of {}", k, len);
            }
        }
    }
}
