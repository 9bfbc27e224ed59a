//! The RAIG filter: the windowed forward algorithm over a discretised rate (paper Section III),
//! generic over the four model traits. Each step places a window of states (centred by the
//! prefilter, the mean of the bias-corrected readings), propagates the previous posterior
//! through the motion model into it, multiplies by the observation terms and normalises. All
//! buffers are sized when the filter is built: a step allocates nothing (with smoothing enabled,
//! the tape of `crate::smooth` grows by one amortised push a frame).

use raig_core::{
    ArrayShape, BiasModel, FilterDiagnostics, Frame, InitialConditions, MotionModel, NoiseModel,
    PosteriorView, Quadratic, RateEstimate, RateFilter, RateGrid, RateObservation, ResetError,
    Smoothing, SmoothingError, StateWindow, StepContext, WindowSpan,
};

mod config;

pub use config::{
    DynWindowedForward, HmmFilterConfig, HmmGridConfig, MAX_BIAS_ROUNDS, MAX_GRID_STATES,
};

use crate::faults::{FaultMonitor, Matching, Screened};
use raig_core::lanes::dot4;

use crate::kernel::{Combined, combine, gaussian_weights, predict};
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
    /// A frame whose MAP is exactly 0 teaches the biases only once the MAP has been 0 this
    /// long, s (0: at once, the paper's filter).
    learn_at_rest_after_s: f64,
    /// How long the MAP has been exactly 0, s.
    still_s: f64,
    /// Observations of the rate other than the gyros (wheel odometry), from the inputs.
    observations: Vec<Box<dyn RateObservation>>,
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
            learn_at_rest_after_s: 0.0,
            still_s: 0.0,
            observations: Vec::new(),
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
    /// noise density of the readings (its normaliser included), times the densities of the
    /// other observations of the rate (`[[observations]]`, such as a wheel odometry), averaged
    /// over the frame's prediction, the prior before the observation (diagnostics `evidence`, nats summed over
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

    /// The same filter learning the biases from a frame at exactly 0 deg/s only once the MAP
    /// has stayed at 0 for `after_s` seconds: a rest is known only after it has lasted, and a
    /// moving platform's rate that passes through zero for a few frames teaches nothing (with
    /// one gyro, such a frame would put the rate itself into the bias).
    pub fn with_rest_learning(mut self, after_s: f64) -> Self {
        self.learn_at_rest_after_s = after_s;
        self
    }

    /// The same filter with these observations of the rate besides the gyros (each step adds
    /// their log-likelihoods to the gyros'; the window is still placed by the gyros). With
    /// any, every step's observation is evaluated state by state and the smoothing passes
    /// replay the stored terms.
    pub fn with_observations(mut self, observations: Vec<Box<dyn RateObservation>>) -> Self {
        self.observations = observations;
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

    /// One step, with every output; `ctx` is the frame's (its time, the time since the
    /// previous frame and its inputs), which the models get and the tape records.
    pub fn step_full(&mut self, rates_dps: &[f64], ctx: &StepContext<'_>) -> StepOutput {
        let dt_s = ctx.dt_s;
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
            return self.off_grid_step(prefilter, prefilter_std, active_count, ctx);
        }
        let len = span.len;

        let step = self.grid.step_dps();
        let weights = &mut self.log_likelihood[..len];
        let Observed {
            noise_quadratic,
            quadratic,
            peak,
        } = observe(
            (&self.noise, &self.bias, &self.grid),
            &self.observations,
            span,
            (rates_dps, biases, active),
            ctx,
            weights,
        );

        let predicted = &mut self.predicted[..len];
        let previous = self.span.map(|p| (p, &self.posterior[..p.len]));
        let dropped_fraction = predict(
            &self.motion,
            &self.grid,
            ctx,
            previous,
            span,
            predicted,
            &mut self.scratch,
        );
        if let (Some(evidence), Some(q)) = (&mut self.evidence, noise_quadratic) {
            evidence.score(predicted, (&self.grid, span), q, &self.observations, ctx);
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
            self.still_s = 0.0;
        } else {
            self.still_s = if map_dps == 0.0 {
                self.still_s + dt_s
            } else {
                0.0
            };
            if map_dps != 0.0 || self.still_s >= self.learn_at_rest_after_s {
                let learn = screened.learnable_at(map_dps);
                self.bias.update(ctx, rates_dps, learn, map_dps);
                for observation in &mut self.observations {
                    observation.update(ctx, map_dps);
                }
            }
        }
        let log_likelihood = if reinitialised {
            peak
        } else {
            log_total + peak
        };
        let output = StepOutput {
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
        self.finish_step(output, quadratic, peak, ctx)
    }

    /// Count a step on the grid, keep it as the last, and record it on the tape (with
    /// smoothing on): `quadratic` and `peak` are its observation's.
    fn finish_step(
        &mut self,
        out: StepOutput,
        quadratic: Option<Quadratic>,
        peak: f64,
        ctx: &StepContext<'_>,
    ) -> StepOutput {
        let len = out.span.len;
        self.span = Some(out.span);
        self.steps += 1;
        self.dropped_sum += out.dropped_fraction;
        if out.log_likelihood.is_finite() {
            self.log_likelihood_sum += out.log_likelihood;
        }
        self.last = out;
        if let Some(tape) = &mut self.tape {
            let forward = RateEstimate {
                rate_dps: out.map_dps,
                rate_std_dps: Some(out.std_dps),
            };
            let observation = match quadratic {
                Some(q) => Observation::Quadratic(q),
                None => Observation::Dense { offset: 0, peak },
            };
            let step = TapeStep {
                span: out.span,
                observation,
                reinitialised: out.reinitialised,
                edge: out.off_grid,
                forward,
                dt_s: ctx.dt_s,
                time_s: ctx.time_s,
            };
            let dense = quadratic.is_none().then_some(&self.log_likelihood[..len]);
            tape.push(step, ctx.inputs, dense, &self.posterior[..len]);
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
        ctx: &StepContext<'_>,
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
                    dt_s: ctx.dt_s,
                    time_s: ctx.time_s,
                },
                ctx.inputs,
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

impl Evidence {
    /// Score one frame: `ln p(z_t | z_<t)`, the noise density (the quadratic `q` over the
    /// window `span`) times the `observations`' densities, averaged over the prediction.
    fn score(
        &mut self,
        predicted: &[f64],
        (grid, span): (&RateGrid, WindowSpan),
        q: Quadratic,
        observations: &[Box<dyn RateObservation>],
        ctx: &StepContext<'_>,
    ) {
        let w = &mut self.weights[..predicted.len()];
        let (start_dps, step_dps) = (grid.rate_dps(span.start), grid.step_dps());
        let peak = if observations.is_empty() {
            gaussian_weights(w, start_dps, step_dps, q)
        } else {
            for (k, l) in w.iter_mut().enumerate() {
                *l = q.at(start_dps + k as f64 * step_dps);
            }
            for observation in observations {
                observation.add_log_likelihood(grid, ctx, span, w);
            }
            let peak = w.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            w.iter_mut().for_each(|l| *l = (*l - peak).exp());
            peak
        };
        let value = dot4(predicted, w).ln() + peak;
        if value.is_finite() {
            self.sum += value;
            self.frames += 1;
        } else {
            self.unscored += 1;
        }
    }
}

/// A frame's observation terms ([`observe`]).
struct Observed {
    /// The noise model's quadratic log-likelihood in the rate, when it has one.
    noise_quadratic: Option<Quadratic>,
    /// The noise and bias models' combined quadratic, when both have one.
    quadratic: Option<Quadratic>,
    /// The log-likelihood's peak, which the weights are relative to.
    peak: f64,
}

/// Observation weights `exp(log-likelihood - peak)` over the window `span` into `weights`:
/// from the combined quadratic when the noise and bias models are both Gaussian in the rate
/// and there are no other observations (a few exponentials per window), else state by state,
/// with the `observations` added.
fn observe<N: NoiseModel, B: BiasModel>(
    (noise, bias, grid): (&N, &B, &RateGrid),
    observations: &[Box<dyn RateObservation>],
    span: WindowSpan,
    (rates_dps, biases, active): (&[f64], &[f64], &[bool]),
    ctx: &StepContext<'_>,
    weights: &mut [f64],
) -> Observed {
    let noise_quadratic = noise.quadratic_log_likelihood(ctx, rates_dps, biases, active);
    let quadratic = match (
        noise_quadratic,
        bias.quadratic_log_likelihood(ctx, rates_dps, active),
    ) {
        (Some(a), Some(b)) if observations.is_empty() => Some(a.plus(b)),
        _ => None,
    };
    let peak = match quadratic {
        Some(q) => gaussian_weights(weights, grid.rate_dps(span.start), grid.step_dps(), q),
        None => {
            weights.fill(0.0);
            noise.add_log_likelihood(grid, ctx, span, rates_dps, biases, active, weights);
            bias.add_log_likelihood(grid, ctx, span, rates_dps, active, weights);
            for observation in observations {
                observation.add_log_likelihood(grid, ctx, span, weights);
            }
            let peak = weights.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            weights.iter_mut().for_each(|l| *l = (*l - peak).exp());
            peak
        }
    };
    Observed {
        noise_quadratic,
        quadratic,
        peak,
    }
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
        for observation in &mut self.observations {
            observation.reset();
        }
        self.span = None;
        self.steps = 0;
        self.reinitialisations = 0;
        self.dropped_sum = 0.0;
        self.log_likelihood_sum = 0.0;
        self.faults.reset(init);
        self.off_grid_steps = 0;
        self.off_grid_episodes = 0;
        self.edge_steps = 0;
        self.still_s = 0.0;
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
        let out = self.step_full(frame.rates_dps, &frame.context(dt_s));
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
