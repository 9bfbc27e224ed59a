//! Offline passes of the RAIG filter over a whole run: fixed-interval forward-backward
//! smoothing, fixed-lag smoothing and the most probable rate path (Viterbi), on the windowed
//! state space the forward pass chose.
//!
//! # What is kept, and what is recomputed
//!
//! The forward pass records a [`Tape`]: per step its window, its observation term (the
//! [`Quadratic`] when the noise and bias models are Gaussian in the rate, three numbers; else
//! the window's weights), and the forward estimate; and the posterior at the end of every
//! block of [`CHECKPOINT_EVERY`] steps. A backward pass recomputes the forward posteriors of
//! one block at a time from the previous block's checkpoint, with the same code as the forward
//! pass, so they are bit-identical to the ones the forward pass had. Memory: about 130 bytes a
//! step plus one posterior a block and two blocks of posteriors (for a Gaussian model at a
//! 128-state window, about 47 MB for an hour at 100 Hz), and 48 bytes a step more while the
//! biases are re-estimated ([`bias_reestimation_bytes`]); time: one more forward pass and one
//! backward pass, and per round of bias re-estimation a forward sweep and one more of each.
//!
//! # The model the passes smooth
//!
//! The windowed forward algorithm is exactly the forward algorithm of a truncated HMM whose
//! step `t` may only be in the window `W_t`. The passes smooth that model:
//! `gamma_t(x) = alpha_t(x) sum_{x' in W_{t+1}} P(x' | x) gamma_{t+1}(x') / p_{t+1}(x')`, with
//! `p_{t+1}` the prediction of `alpha_t` into `W_{t+1}` (the Rauch form of the backward pass,
//! so every vector is a normalised distribution and nothing underflows).
//!
//! **Biases.** The implicit bias model makes each step's observation term depend on the
//! biases the forward pass had learnt by then, from the past only: a drifting bias is followed
//! a time constant late, and during a move the mean bias is the one of the last rest. The
//! passes over the whole log therefore work in rounds (`smooth_bias_rounds`, default 1):
//!
//! 1. fixed-interval smoothing under the forward pass's biases (the observation terms on the
//!    tape);
//! 2. the biases re-estimated non-causally from it ([`rebias`]): a correction common to all
//!    gyros per step, from the frames before *and after* where the motion model pinned the rate
//!    (at rest), weighted by a two-sided kernel of the bias model's time constant;
//! 3. the pass asked for (fixed-interval or Viterbi) under the corrected observation terms,
//!    after a forward sweep under them for new checkpoints; further rounds repeat 2 from it.
//!
//! Only the mean bias is corrected: the gyros' differences are seen in every frame, moving or
//! not, and the forward pass has them. The correction needs Gaussian observation terms (a
//! quadratic on the tape); with others, and with `smooth_bias_rounds = 0`, the passes keep the
//! forward pass's biases, and so does fixed-lag smoothing (a bias from the whole log would see
//! further ahead than the lag), except at a lag as long as the run.
//!
//! **Breaks.** A frame the grid could not hold (`off_grid`: no window) and a frame whose
//! forward posterior had to restart from its observation alone (`reinitialised`: the
//! prediction and the observation shared no mass) end the chain: the frame before keeps its
//! forward posterior as its smoothed one, and the passes start again after it. Frames whose
//! posterior peaked on the window's edge (where the forward estimate followed the prefilter)
//! keep the forward estimate.

use raig_core::{
    MotionModel, Quadratic, RateEstimate, RateGrid, Smoothing, SmoothingError, StepContext,
    WindowSpan,
};

mod paths;
mod rebias;

use rebias::rebias;

use crate::kernel::{combine, gaussian_weights, map_and_std, predict};

/// Steps between stored forward posteriors (the block the backward pass recomputes).
pub const CHECKPOINT_EVERY: usize = 512;

/// Bytes the fixed-interval pass allocates beyond the tape, for windows of up to `max_len`
/// states: one block of recomputed forward posteriors and six window-sized vectors (the
/// motion model's scratch aside).
pub fn fixed_interval_work_bytes(max_len: usize) -> usize {
    (CHECKPOINT_EVERY + 6) * max_len * size_of::<f64>()
}

/// Bytes the bias re-estimation of a pass over the whole log holds at most beyond
/// [`fixed_interval_work_bytes`], for `steps` steps and windows of up to `max_len` states: the
/// correction, the kernel's weights and the rests' observations (3 x 8 bytes a step; the
/// rests' running sums, 2 x 8, before them), the first smoothing's estimates (a
/// [`RateEstimate`] a step) and the second pass's checkpoints (a posterior a block).
pub fn bias_reestimation_bytes(steps: usize, max_len: usize) -> usize {
    steps * (3 * size_of::<f64>() + size_of::<RateEstimate>())
        + steps.div_ceil(CHECKPOINT_EVERY) * max_len * size_of::<f64>()
}

/// A step's observation term, as the forward pass had it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Observation {
    /// The weights of [`gaussian_weights`] for this quadratic.
    Quadratic(Quadratic),
    /// The weights stored at `offset` in [`Tape::dense`], and their peak log-likelihood.
    Dense { offset: usize, peak: f64 },
    /// No window (an off-grid frame).
    None,
}

/// One forward step, as the backward passes need it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct TapeStep {
    /// The window (`len == 0`: off the grid).
    pub span: WindowSpan,
    pub observation: Observation,
    /// The forward posterior restarted from the observation alone.
    pub reinitialised: bool,
    /// The posterior peaked on the window's edge (the estimate followed the prefilter).
    pub edge: bool,
    /// The forward estimate.
    pub forward: RateEstimate,
    /// Time since the previous frame, s.
    pub dt_s: f64,
    /// Time of the frame, s.
    pub time_s: f64,
}

/// What the forward pass records for the offline passes.
#[derive(Clone, Debug, Default)]
pub(crate) struct Tape {
    pub steps: Vec<TapeStep>,
    /// Weights of the steps whose observation is not a quadratic.
    pub dense: Vec<f64>,
    /// The posterior after the last step of every block, concatenated
    /// (`checkpoint_offsets[b]..checkpoint_offsets[b + 1]`, empty for an off-grid step).
    pub checkpoints: Vec<f64>,
    pub checkpoint_offsets: Vec<usize>,
    /// Every step's inputs, step-major (`input_width` per step): the offline passes hand the
    /// motion model each step's context as the forward pass did.
    pub inputs: Vec<f64>,
    pub input_width: usize,
}

impl Tape {
    /// Forget the last run.
    pub fn clear(&mut self) {
        self.steps.clear();
        self.dense.clear();
        self.checkpoints.clear();
        self.checkpoint_offsets.clear();
        self.checkpoint_offsets.push(0);
        self.inputs.clear();
        self.input_width = 0;
    }

    /// Record a step; `posterior` is its forward posterior (empty off the grid), `inputs` the
    /// step's context's inputs (as many every step).
    pub fn push(
        &mut self,
        step: TapeStep,
        inputs: &[f64],
        weights: Option<&[f64]>,
        posterior: &[f64],
    ) {
        if self.steps.is_empty() {
            self.input_width = inputs.len();
        }
        debug_assert_eq!(inputs.len(), self.input_width, "inputs of every step alike");
        self.inputs.extend_from_slice(inputs);
        let mut step = step;
        if let (Observation::Dense { offset, .. }, Some(w)) = (&mut step.observation, weights) {
            *offset = self.dense.len();
            self.dense.extend_from_slice(w);
        }
        self.steps.push(step);
        if self.steps.len().is_multiple_of(CHECKPOINT_EVERY) {
            self.checkpoints.extend_from_slice(posterior);
            self.checkpoint_offsets.push(self.checkpoints.len());
        }
    }

    /// Step `t`'s context, as the forward pass gave it to the models.
    pub(crate) fn context(&self, t: usize) -> StepContext<'_> {
        let step = &self.steps[t];
        let w = self.input_width;
        StepContext::new(step.time_s, step.dt_s).with_inputs(&self.inputs[t * w..(t + 1) * w])
    }

    /// The checkpoint at the end of block `b`.
    fn checkpoint(&self, b: usize) -> &[f64] {
        &self.checkpoints[self.checkpoint_offsets[b]..self.checkpoint_offsets[b + 1]]
    }

    /// Bytes held (for the memory report).
    pub fn bytes(&self) -> usize {
        self.steps.capacity() * size_of::<TapeStep>()
            + (self.dense.capacity() + self.checkpoints.capacity()) * 8
            + self.checkpoint_offsets.capacity() * size_of::<usize>()
            + self.inputs.capacity() * 8
    }

    /// Whether step `t + 1` continues step `t`'s chain.
    fn linked(&self, t: usize) -> bool {
        let next = &self.steps[t + 1];
        self.steps[t].span.len > 0 && next.span.len > 0 && !next.reinitialised
    }
}

/// The motion model, grid and buffers the passes work with.
pub(crate) struct Passes<'a, M> {
    pub motion: &'a M,
    pub grid: &'a RateGrid,
    pub tape: &'a Tape,
    /// The longest window.
    pub max_len: usize,
    /// The biases re-estimated from a first smoothing (the second pass), or `None`: the
    /// forward pass's biases.
    pub rebiased: Option<&'a Rebiased>,
}

/// The second pass's biases: a correction common to every gyro, per step, to the biases the
/// forward pass had (`shift_dps`, subtracted from each step's observation centre), and the
/// forward posteriors at the end of every block under it (the second pass's checkpoints).
#[derive(Clone, Debug, Default)]
pub(crate) struct Rebiased {
    shift_dps: Vec<f64>,
    checkpoints: Vec<f64>,
    checkpoint_offsets: Vec<usize>,
}

/// Scratch of the passes: the weights, a prediction, a ratio, the back-propagated vector and
/// the motion model's scratch.
struct Work {
    weights: Vec<f64>,
    predicted: Vec<f64>,
    ratio: Vec<f64>,
    back: Vec<f64>,
    motion: Vec<f64>,
    argmax: Vec<u32>,
}

impl<M: MotionModel> Passes<'_, M> {
    fn work(&self) -> Work {
        let len = self.max_len;
        Work {
            weights: vec![0.0; len],
            predicted: vec![0.0; len],
            ratio: vec![0.0; len],
            back: vec![0.0; len],
            motion: vec![
                0.0;
                self.motion
                    .scratch_len(len)
                    .max(self.motion.smoothing_scratch_len(len))
            ],
            argmax: vec![0; len],
        }
    }

    /// The observation weights of step `t` into `out[..len]`; returns the peak.
    fn weights(&self, t: usize, out: &mut [f64]) -> f64 {
        let step = &self.tape.steps[t];
        let len = step.span.len;
        match step.observation {
            Observation::Quadratic(q) => gaussian_weights(
                &mut out[..len],
                self.grid.rate_dps(step.span.start),
                self.grid.step_dps(),
                match self.rebiased {
                    Some(r) => Quadratic {
                        centre_dps: q.centre_dps - r.shift_dps[t],
                        ..q
                    },
                    None => q,
                },
            ),
            Observation::Dense { offset, peak } => {
                out[..len].copy_from_slice(&self.tape.dense[offset..offset + len]);
                peak
            }
            Observation::None => f64::NAN,
        }
    }

    /// The forward posteriors of steps `range` (one block), row `t - range.start` of `alphas`
    /// (stride `max_len`), recomputed from the previous block's checkpoint exactly as the
    /// forward pass computed them.
    fn forward_block(&self, range: std::ops::Range<usize>, alphas: &mut [f64], work: &mut Work) {
        let stride = self.max_len;
        let block = range.start / CHECKPOINT_EVERY;
        let step_dps = self.grid.step_dps();
        for t in range.clone() {
            let row = t - range.start;
            let span = self.tape.steps[t].span;
            if span.len == 0 {
                continue;
            }
            let previous_span = (t > 0).then(|| self.tape.steps[t - 1].span);
            let peak = self.weights(t, &mut work.weights);
            let predicted = &mut work.predicted[..span.len];
            // The previous row is read, the current one written.
            let (done, rest) = alphas.split_at_mut(row * stride);
            let previous: Option<(WindowSpan, &[f64])> = match previous_span {
                Some(p) if p.len > 0 => Some((
                    p,
                    if row == 0 {
                        self.checkpoint(block - 1)
                    } else {
                        &done[(row - 1) * stride..(row - 1) * stride + p.len]
                    },
                )),
                _ => None,
            };
            predict(
                self.motion,
                self.grid,
                &self.tape.context(t),
                previous,
                span,
                predicted,
                &mut work.motion,
            );
            combine(
                &mut rest[..span.len],
                predicted,
                &work.weights[..span.len],
                peak,
                step_dps,
            );
        }
    }

    /// The checkpoint at the end of block `b`: the tape's, or the second pass's.
    fn checkpoint(&self, b: usize) -> &[f64] {
        match self.rebiased {
            Some(r) => &r.checkpoints[r.checkpoint_offsets[b]..r.checkpoint_offsets[b + 1]],
            None => self.tape.checkpoint(b),
        }
    }

    /// The forward estimate of step `t` (moved by the second pass's correction when there is
    /// one: the estimate of a frame off the grid or on the window's edge is the prefilter, the
    /// mean of the bias-corrected readings).
    fn forward(&self, t: usize) -> RateEstimate {
        let f = self.tape.steps[t].forward;
        match self.rebiased {
            Some(r) => RateEstimate {
                rate_dps: f.rate_dps - r.shift_dps[t],
                ..f
            },
            None => f,
        }
    }

    /// Total time of the run, s (the first frame's step not counted).
    pub fn duration_s(&self) -> f64 {
        self.tape.steps.iter().skip(1).map(|s| s.dt_s).sum()
    }

    /// The smoothed posterior of step `t` (on its window) into `gamma_t`, from step `t + 1`'s
    /// (`gamma_next`) and `t`'s forward posterior; `false` when the chain breaks there (then
    /// `gamma_t` is the forward posterior).
    fn backward_step(
        &self,
        t: usize,
        alpha_t: &[f64],
        gamma_next: &[f64],
        gamma_t: &mut [f64],
        work: &mut Work,
    ) -> bool {
        let span = self.tape.steps[t].span;
        gamma_t[..span.len].copy_from_slice(&alpha_t[..span.len]);
        if t + 1 >= self.tape.steps.len() || !self.tape.linked(t) {
            return false;
        }
        let next = self.tape.steps[t + 1].span;
        let predicted = &mut work.predicted[..next.len];
        let ctx = self.tape.context(t + 1);
        predict(
            self.motion,
            self.grid,
            &ctx,
            Some((span, &alpha_t[..span.len])),
            next,
            predicted,
            &mut work.motion,
        );
        for ((r, g), p) in work.ratio[..next.len]
            .iter_mut()
            .zip(&gamma_next[..next.len])
            .zip(predicted.iter())
        {
            *r = if *p > 0.0 { g / p } else { 0.0 };
        }
        self.motion.propagate_back(
            self.grid,
            &ctx,
            span,
            next,
            &work.ratio[..next.len],
            &mut work.back[..span.len],
            &mut work.motion,
        );
        let mut total = 0.0;
        for (g, b) in gamma_t[..span.len].iter_mut().zip(&work.back[..span.len]) {
            *g *= b;
            total += *g;
        }
        if total > 0.0 && total.is_finite() {
            let inverse = 1.0 / total;
            gamma_t[..span.len].iter_mut().for_each(|g| *g *= inverse);
            true
        } else {
            gamma_t[..span.len].copy_from_slice(&alpha_t[..span.len]);
            false
        }
    }

    /// The estimate of step `t` from its smoothed posterior `gamma` (the forward estimate for
    /// frames off the grid or on the window's edge; callers take the forward estimate where no
    /// backward step applied, so an unsmoothed frame reports exactly the forward pass's).
    fn estimate(&self, t: usize, gamma: &[f64]) -> RateEstimate {
        let step = &self.tape.steps[t];
        if step.span.len == 0 || step.edge {
            return self.forward(t);
        }
        let (map, std) = map_and_std(self.grid, step.span, &gamma[..step.span.len]);
        RateEstimate {
            rate_dps: map,
            rate_std_dps: Some(std),
        }
    }

    /// Fixed-interval smoothing: every step's estimate from its posterior given the whole run.
    pub fn fixed_interval(&self) -> Vec<RateEstimate> {
        let mut out = vec![
            RateEstimate {
                rate_dps: 0.0,
                rate_std_dps: None
            };
            self.tape.steps.len()
        ];
        self.fixed_interval_each(|t, gamma, smoothed| {
            out[t] = match gamma {
                Some(g) if smoothed => self.estimate(t, g),
                _ => self.forward(t),
            }
        });
        out
    }

    /// Fixed-interval smoothing, calling `visit(t, gamma_t, smoothed)` for every step from the
    /// last to the first (`None` for a frame off the grid), `gamma_t` on step `t`'s window;
    /// `smoothed` is false where the chain ends at `t` (`gamma_t` is the forward posterior).
    pub fn fixed_interval_each(&self, mut visit: impl FnMut(usize, Option<&[f64]>, bool)) {
        let steps = self.tape.steps.len();
        let stride = self.max_len;
        let mut work = self.work();
        let mut alphas = vec![0.0; CHECKPOINT_EVERY * stride];
        let mut gamma_next = vec![0.0; stride];
        let mut gamma = vec![0.0; stride];
        let blocks = steps.div_ceil(CHECKPOINT_EVERY);
        for b in (0..blocks).rev() {
            let range = b * CHECKPOINT_EVERY..((b + 1) * CHECKPOINT_EVERY).min(steps);
            self.forward_block(range.clone(), &mut alphas, &mut work);
            for t in range.clone().rev() {
                let span = self.tape.steps[t].span;
                if span.len == 0 {
                    visit(t, None, false);
                    continue;
                }
                let row = (t - range.start) * stride;
                let smoothed = self.backward_step(
                    t,
                    &alphas[row..row + stride],
                    &gamma_next,
                    &mut gamma,
                    &mut work,
                );
                visit(t, Some(&gamma[..span.len]), smoothed);
                std::mem::swap(&mut gamma, &mut gamma_next);
            }
        }
    }
}

/// How the passes over the whole log treat the biases.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct BiasRounds {
    /// The bias model's time constant, s (`None`: the biases are kept).
    pub time_constant_s: Option<f64>,
    /// Rounds of re-estimation (0: the forward pass's biases).
    pub rounds: usize,
}

/// Run `smoothing` on a tape. A pass over the whole log (fixed-interval, Viterbi, or a lag at
/// least the run's length), when the bias model has a time constant and `bias.rounds > 0`:
/// fixed-interval smoothing under the forward pass's biases, the biases re-estimated from it
/// ([`rebias`]), and again for each further round; then the pass asked for under the last
/// biases. Fixed-lag smoothing keeps the forward biases: a bias re-estimated from the whole log
/// would see further ahead than the lag.
pub(crate) fn smooth<M: MotionModel>(
    passes: &Passes<'_, M>,
    smoothing: Smoothing,
    bias: BiasRounds,
) -> Result<Vec<RateEstimate>, SmoothingError> {
    let whole_log = match smoothing {
        Smoothing::FixedInterval | Smoothing::Viterbi => true,
        Smoothing::FixedLag { lag_s } => lag_s >= passes.duration_s(),
    };
    if let (true, Some(tau), 1..) = (whole_log, bias.time_constant_s, bias.rounds) {
        let first = rebias(passes, &passes.fixed_interval(), tau);
        if let Some(mut rebiased) = first {
            for _ in 1..bias.rounds {
                let current = Passes {
                    rebiased: Some(&rebiased),
                    ..*passes
                };
                let again = current.fixed_interval();
                rebiased = rebias(&current, &again, tau).expect("quadratic observations");
            }
            let second = Passes {
                rebiased: Some(&rebiased),
                ..*passes
            };
            return Ok(match smoothing {
                Smoothing::Viterbi => second.viterbi(),
                _ => second.fixed_interval(),
            });
        }
    }
    Ok(match smoothing {
        Smoothing::FixedInterval => passes.fixed_interval(),
        Smoothing::FixedLag { lag_s } => passes.fixed_lag(lag_s),
        Smoothing::Viterbi => passes.viterbi(),
    })
}
