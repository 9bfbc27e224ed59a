//! The four model traits of the windowed forward algorithm: where the active states are
//! (`StateWindow`), how likely the readings are (`NoiseModel`, `BiasModel`) and how the rate
//! moves (`MotionModel`). Every method works on a whole window and writes into caller-owned
//! slices; none allocates.
//!
//! Each step's [`StepContext`] (its time, the time since the previous frame and the
//! recording's declared inputs at that frame) reaches every model: the noise and bias models in
//! the forward pass, the motion model there and again, with the same context, in the offline
//! passes (fixed-interval, lag, Viterbi). Models that need none of it ignore it.
//!
//! Boxed trait objects implement the traits too, so a filter generic over them can be built
//! from serialized configs (`Box<dyn NoiseModel>`) or monomorphised for speed.

use crate::grid::{RateGrid, WindowSpan};

/// A log-likelihood that is a quadratic in the rate:
/// `offset - 0.5 * curvature * (x - centre_dps)^2` (up to a constant shared by every step). Gaussian noise and the random-walk bias penalty are of this form; a filter
/// that sees only quadratics can weight a window with a few exponentials instead of one per
/// state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Quadratic {
    /// `a >= 0`, 1/(deg/s)^2 (0: flat, no information).
    pub curvature: f64,
    /// Where the quadratic peaks, deg/s.
    pub centre_dps: f64,
    /// Its value there.
    pub offset: f64,
}

impl Quadratic {
    /// No information.
    pub const FLAT: Self = Self {
        curvature: 0.0,
        centre_dps: 0.0,
        offset: 0.0,
    };

    /// Its value at `rate_dps`: `offset - curvature (rate - centre)^2 / 2`.
    pub fn at(self, rate_dps: f64) -> f64 {
        let d = rate_dps - self.centre_dps;
        self.offset - 0.5 * self.curvature * d * d
    }

    /// The sum of two quadratics (the product of the two likelihoods).
    pub fn plus(self, other: Self) -> Self {
        let a = self.curvature + other.curvature;
        if a > 0.0 {
            let gap = self.centre_dps - other.centre_dps;
            Self {
                curvature: a,
                centre_dps: (self.curvature * self.centre_dps + other.curvature * other.centre_dps)
                    / a,
                offset: self.offset + other.offset
                    - 0.5 * self.curvature * other.curvature / a * gap * gap,
            }
        } else {
            Self {
                offset: self.offset + other.offset,
                ..Self::FLAT
            }
        }
    }
}

/// What a model may know of a step besides the gyro readings.
///
/// The motion model's transition into frame `t` gets frame `t`'s context; the offline passes
/// replay the forward pass's contexts exactly, so a model whose transition depends on an input
/// is smoothed with the same transitions it was filtered with.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepContext<'a> {
    /// Time of this frame, s.
    pub time_s: f64,
    /// Time since the previous frame, s.
    pub dt_s: f64,
    /// The recording's inputs at this frame, one per declared input in the order of
    /// [`crate::config::BuildContext::input_names`] (a model finds its input's index there when
    /// it is built); empty when the recording declares none.
    pub inputs: &'a [f64],
}

impl<'a> StepContext<'a> {
    /// A step at `time_s`, `dt_s` after the previous frame, with no inputs.
    pub const fn new(time_s: f64, dt_s: f64) -> Self {
        Self {
            time_s,
            dt_s,
            inputs: &[],
        }
    }

    /// The same step with the frame's `inputs`.
    pub const fn with_inputs(self, inputs: &'a [f64]) -> Self {
        Self {
            time_s: self.time_s,
            dt_s: self.dt_s,
            inputs,
        }
    }
}

/// An observation of the rate by something other than the gyros: a wheel-odometry yaw rate, a
/// commanded rate, a second estimator's output, read from the step's inputs
/// ([`StepContext::inputs`]). It is a likelihood of its own beside the gyros' noise model, with
/// its own noise and outliers; it does not pose as one more gyro (no bias, no calibration, no
/// fault screening, no place in the prefilter that positions the window).
///
/// Implementers guarantee: `add_log_likelihood` adds, for every `k < span.len`, a finite
/// `log P(input | x = grid.rate_dps(span.start + k))` (up to one constant shared by the span)
/// to `out[k]`, or nothing at all when the step carries no usable observation (a non-finite
/// input); it neither allocates nor panics; `out.len() == span.len`. A model that learns (a
/// scale it calibrates against the gyros) does it in `update`, which the forward pass calls
/// after each step it learns from (the bias model's steps); the offline passes replay the
/// forward pass's likelihoods from its tape, so they see what it saw.
pub trait RateObservation: Send {
    /// Add each state's log-likelihood of this step's observation.
    fn add_log_likelihood(
        &self,
        grid: &RateGrid,
        ctx: &StepContext<'_>,
        span: WindowSpan,
        out: &mut [f64],
    );

    /// Learn from this step's estimate of the rate, deg/s. Default: nothing.
    fn update(&mut self, _ctx: &StepContext<'_>, _estimate_rate_dps: f64) {}

    /// Forget what `update` learned (the filter's reset). Default: nothing.
    fn reset(&mut self) {}
}

/// Chooses, each step, which contiguous run of grid states is active.
///
/// Implementers guarantee: `place` returns a span inside the grid whose length is between 1
/// and `max_len(grid)`; the same inputs give the same span (no hidden randomness).
pub trait StateWindow: Send {
    /// The longest span `place` can return on `grid`; filters size their buffers with it.
    fn max_len(&self, grid: &RateGrid) -> usize;

    /// The span for this step, given the prefilter's rate estimate (deg/s; the paper uses the
    /// mean of the bias-corrected readings). A non-finite estimate must still give a valid span.
    fn place(&mut self, grid: &RateGrid, prefilter_rate_dps: f64) -> WindowSpan;
}

/// The observation model of the angle random walk: how likely this frame's readings are under
/// each candidate true rate.
///
/// Implementers guarantee: `add_log_likelihood` adds, for every `k < span.len`, a finite
/// `log P(z | x = grid.rate_dps(span.start + k))` (up to one additive constant shared by the
/// whole span) to `out[k]`, for any finite readings; it neither allocates nor panics on
/// finite input. `rates_dps`, `biases_dps` and `active` have one entry per gyro; only the gyros
/// `active` marks enter (the others are faulty this frame: saturated, stuck or outlying), and
/// at least one is active; `out.len() == span.len`.
pub trait NoiseModel: Send {
    /// Take per-gyro noise levels from the filter's initial conditions (models with fixed
    /// parameters ignore it).
    fn reset(&mut self, init: &crate::filter::InitialConditions) {
        let _ = init;
    }

    /// Add each state's log-likelihood of the bias-corrected readings `rates_dps - biases_dps`.
    #[allow(clippy::too_many_arguments)]
    fn add_log_likelihood(
        &self,
        grid: &RateGrid,
        ctx: &StepContext<'_>,
        span: WindowSpan,
        rates_dps: &[f64],
        biases_dps: &[f64],
        active: &[bool],
        out: &mut [f64],
    );

    /// The log-likelihood as a [`Quadratic`] in the rate, when it is one; `add_log_likelihood`
    /// must then add exactly that quadratic (up to a constant). `None` (the default): the
    /// filter evaluates `add_log_likelihood` state by state.
    fn quadratic_log_likelihood(
        &self,
        ctx: &StepContext<'_>,
        rates_dps: &[f64],
        biases_dps: &[f64],
        active: &[bool],
    ) -> Option<Quadratic> {
        let _ = (ctx, rates_dps, biases_dps, active);
        None
    }
}

/// The bias model. Biases are not states (the state space stays one rate axis whatever the
/// number of gyros): each gyro's bias follows from the estimate, `b_i = z_i - omega`, and a
/// model may add a log-penalty on implausible bias changes to the observation term.
///
/// Implementers guarantee: `biases_dps` has one finite entry per gyro after `reset`;
/// `add_log_likelihood` adds finite values for finite input (up to a constant shared by the
/// span) and does not allocate; `update` uses only its arguments and the model's own state, so
/// runs are reproducible.
pub trait BiasModel: Send {
    /// Start again from these per-gyro biases (deg/s), usually the stationary calibration.
    fn reset(&mut self, initial_biases_dps: &[f64]);

    /// The current bias estimates `b_{t-1}` (deg/s), one per gyro.
    fn biases_dps(&self) -> &[f64];

    /// Add the bias term `log P(bias change | x)` of the `active` gyros for each state of the
    /// span to `out` (`ctx.dt_s` is the time since the previous frame).
    fn add_log_likelihood(
        &self,
        grid: &RateGrid,
        ctx: &StepContext<'_>,
        span: WindowSpan,
        rates_dps: &[f64],
        active: &[bool],
        out: &mut [f64],
    );

    /// Advance the biases of the gyros `learn` marks after the filter settled on
    /// `estimate_rate_dps` for this frame (the others keep theirs: a saturated or stuck
    /// reading says nothing about its bias).
    fn update(
        &mut self,
        ctx: &StepContext<'_>,
        rates_dps: &[f64],
        learn: &[bool],
        estimate_rate_dps: f64,
    );

    /// The bias term as a [`Quadratic`] in the rate, when it is one (`add_log_likelihood` must
    /// then add exactly it, up to a constant); `None` (the default): evaluated state by state.
    fn quadratic_log_likelihood(
        &self,
        ctx: &StepContext<'_>,
        rates_dps: &[f64],
        active: &[bool],
    ) -> Option<Quadratic> {
        let _ = (ctx, rates_dps, active);
        None
    }

    /// The time over which this model's biases follow the readings, s: the offline passes
    /// re-estimate the biases from the smoothed rates, non-causally, over this time. `None`
    /// (the default): biases the passes keep as the forward pass had them (e.g. fixed ones).
    fn time_constant_s(&self) -> Option<f64> {
        None
    }
}

/// The motion model `P(x_t | x_{t-1})`, applied to a whole window at once.
///
/// Implementers guarantee: every row of the transition (a fixed `x_{t-1}`) sums to 1 over the
/// *whole grid*, so propagation into a window keeps at most the prior's mass and the deficit is
/// exactly the mass that left the window; entries are non-negative and finite; `propagate`
/// uses at most `scratch_len(max_len)` values of scratch and does not allocate.
pub trait MotionModel: Send {
    /// Scratch (`f64`s) that `propagate` needs for windows of up to `max_window_len` states.
    fn scratch_len(&self, max_window_len: usize) -> usize {
        let _ = max_window_len;
        0
    }

    /// `out[j] = sum_k prior[k] * P(x_t = grid[to.start + j] | x_{t-1} = grid[from.start + k])`,
    /// the transition into the frame `ctx` describes.
    /// `prior.len() == from.len`, `out.len() == to.len`; `out` is overwritten.
    #[allow(clippy::too_many_arguments)]
    fn propagate(
        &self,
        grid: &RateGrid,
        ctx: &StepContext<'_>,
        from: WindowSpan,
        prior: &[f64],
        to: WindowSpan,
        out: &mut [f64],
        scratch: &mut [f64],
    );

    /// Scratch (`f64`s) that [`propagate_back`](Self::propagate_back) and
    /// [`propagate_max`](Self::propagate_max) need for windows of up to `max_window_len`
    /// states. The default covers the default methods: a unit prior, one transition row and
    /// `propagate`'s own scratch.
    fn smoothing_scratch_len(&self, max_window_len: usize) -> usize {
        2 * max_window_len + self.scratch_len(max_window_len)
    }

    /// The transpose of `propagate`, for backward passes (smoothing):
    /// `out[k] = sum_j P(x_t = grid[to.start + j] | x_{t-1} = grid[from.start + k]) * weights[j]`.
    /// `weights.len() == to.len`, `out.len() == from.len`; `out` is overwritten.
    ///
    /// The default reads the transition off `propagate`, one unit prior per state of `from`
    /// (`from.len` propagations); models with a structure override it with an O(window) form.
    #[allow(clippy::too_many_arguments)]
    fn propagate_back(
        &self,
        grid: &RateGrid,
        ctx: &StepContext<'_>,
        from: WindowSpan,
        to: WindowSpan,
        weights: &[f64],
        out: &mut [f64],
        scratch: &mut [f64],
    ) {
        let (unit, rest) = scratch.split_at_mut(from.len);
        let (row, inner) = rest.split_at_mut(to.len);
        unit.fill(0.0);
        for (k, o) in out.iter_mut().enumerate() {
            unit[k] = 1.0;
            self.propagate(grid, ctx, from, unit, to, row, inner);
            unit[k] = 0.0;
            *o = row.iter().zip(weights).map(|(p, w)| p * w).sum();
        }
    }

    /// The max-product counterpart of `propagate`, for the most probable path (Viterbi):
    /// `out[j] = max_k prior[k] * P(x_t = grid[to.start + j] | x_{t-1} = grid[from.start + k])`
    /// and `argmax[j]` the first `k` that attains it. `prior.len() == from.len`,
    /// `out.len() == argmax.len() == to.len`; both are overwritten.
    ///
    /// The default reads the transition off `propagate`, one unit prior per state of `from`;
    /// models with a structure override it with an O(window) form.
    #[allow(clippy::too_many_arguments)]
    fn propagate_max(
        &self,
        grid: &RateGrid,
        ctx: &StepContext<'_>,
        from: WindowSpan,
        prior: &[f64],
        to: WindowSpan,
        out: &mut [f64],
        argmax: &mut [u32],
        scratch: &mut [f64],
    ) {
        let (unit, rest) = scratch.split_at_mut(from.len);
        let (row, inner) = rest.split_at_mut(to.len);
        unit.fill(0.0);
        out.fill(f64::NEG_INFINITY);
        argmax.fill(0);
        for (k, p) in prior.iter().enumerate() {
            unit[k] = 1.0;
            self.propagate(grid, ctx, from, unit, to, row, inner);
            unit[k] = 0.0;
            for ((o, a), r) in out.iter_mut().zip(argmax.iter_mut()).zip(row.iter()) {
                let v = p * r;
                if v > *o {
                    *o = v;
                    *a = k as u32;
                }
            }
        }
    }
}

impl<T: StateWindow + ?Sized> StateWindow for Box<T> {
    fn max_len(&self, grid: &RateGrid) -> usize {
        (**self).max_len(grid)
    }
    fn place(&mut self, grid: &RateGrid, prefilter_rate_dps: f64) -> WindowSpan {
        (**self).place(grid, prefilter_rate_dps)
    }
}

impl<T: NoiseModel + ?Sized> NoiseModel for Box<T> {
    fn reset(&mut self, init: &crate::filter::InitialConditions) {
        (**self).reset(init);
    }
    fn add_log_likelihood(
        &self,
        grid: &RateGrid,
        ctx: &StepContext<'_>,
        span: WindowSpan,
        rates_dps: &[f64],
        biases_dps: &[f64],
        active: &[bool],
        out: &mut [f64],
    ) {
        (**self).add_log_likelihood(grid, ctx, span, rates_dps, biases_dps, active, out);
    }
    fn quadratic_log_likelihood(
        &self,
        ctx: &StepContext<'_>,
        rates_dps: &[f64],
        biases_dps: &[f64],
        active: &[bool],
    ) -> Option<Quadratic> {
        (**self).quadratic_log_likelihood(ctx, rates_dps, biases_dps, active)
    }
}

impl<T: BiasModel + ?Sized> BiasModel for Box<T> {
    fn reset(&mut self, initial_biases_dps: &[f64]) {
        (**self).reset(initial_biases_dps);
    }
    fn biases_dps(&self) -> &[f64] {
        (**self).biases_dps()
    }
    fn add_log_likelihood(
        &self,
        grid: &RateGrid,
        ctx: &StepContext<'_>,
        span: WindowSpan,
        rates_dps: &[f64],
        active: &[bool],
        out: &mut [f64],
    ) {
        (**self).add_log_likelihood(grid, ctx, span, rates_dps, active, out);
    }
    fn update(
        &mut self,
        ctx: &StepContext<'_>,
        rates_dps: &[f64],
        learn: &[bool],
        estimate_rate_dps: f64,
    ) {
        (**self).update(ctx, rates_dps, learn, estimate_rate_dps);
    }
    fn quadratic_log_likelihood(
        &self,
        ctx: &StepContext<'_>,
        rates_dps: &[f64],
        active: &[bool],
    ) -> Option<Quadratic> {
        (**self).quadratic_log_likelihood(ctx, rates_dps, active)
    }
    fn time_constant_s(&self) -> Option<f64> {
        (**self).time_constant_s()
    }
}

impl<T: MotionModel + ?Sized> MotionModel for Box<T> {
    fn scratch_len(&self, max_window_len: usize) -> usize {
        (**self).scratch_len(max_window_len)
    }
    fn propagate(
        &self,
        grid: &RateGrid,
        ctx: &StepContext<'_>,
        from: WindowSpan,
        prior: &[f64],
        to: WindowSpan,
        out: &mut [f64],
        scratch: &mut [f64],
    ) {
        (**self).propagate(grid, ctx, from, prior, to, out, scratch);
    }
    fn smoothing_scratch_len(&self, max_window_len: usize) -> usize {
        (**self).smoothing_scratch_len(max_window_len)
    }
    fn propagate_back(
        &self,
        grid: &RateGrid,
        ctx: &StepContext<'_>,
        from: WindowSpan,
        to: WindowSpan,
        weights: &[f64],
        out: &mut [f64],
        scratch: &mut [f64],
    ) {
        (**self).propagate_back(grid, ctx, from, to, weights, out, scratch);
    }
    fn propagate_max(
        &self,
        grid: &RateGrid,
        ctx: &StepContext<'_>,
        from: WindowSpan,
        prior: &[f64],
        to: WindowSpan,
        out: &mut [f64],
        argmax: &mut [u32],
        scratch: &mut [f64],
    ) {
        (**self).propagate_max(grid, ctx, from, prior, to, out, argmax, scratch);
    }
}
