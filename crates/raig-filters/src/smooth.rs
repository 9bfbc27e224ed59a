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
//! pass, so they are bit-identical to the ones the forward pass had. Memory: about 80 bytes a
//! step plus one posterior a block and two blocks of posteriors (for a Gaussian model at a
//! 128-state window, about 30 MB for an hour at 100 Hz); time: one more forward pass and one
//! backward pass.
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
//! biases the forward pass had learnt by then. The passes keep that bias trajectory fixed:
//! the observation terms are the forward pass's, recorded on the tape. The smoothed estimate
//! is therefore the posterior given the whole log *under the forward pass's biases*; biases are
//! not re-estimated from the smoothed rates.
//!
//! **Breaks.** A frame the grid could not hold (`off_grid`: no window) and a frame whose
//! forward posterior had to restart from its observation alone (`reinitialised`: the
//! prediction and the observation shared no mass) end the chain: the frame before keeps its
//! forward posterior as its smoothed one, and the passes start again after it. Frames whose
//! posterior peaked on the window's edge (where the forward estimate followed the prefilter)
//! keep the forward estimate.

use raig_core::{
    MotionModel, Quadratic, RateEstimate, RateGrid, Smoothing, SmoothingError, WindowSpan,
};

use crate::hmm::{combine, gaussian_weights, predict};

/// Steps between stored forward posteriors (the block the backward pass recomputes).
pub const CHECKPOINT_EVERY: usize = 512;

/// Bytes the fixed-interval pass allocates beyond the tape, for windows of up to `max_len`
/// states: one block of recomputed forward posteriors and six window-sized vectors (the
/// motion model's scratch aside).
pub fn fixed_interval_work_bytes(max_len: usize) -> usize {
    (CHECKPOINT_EVERY + 6) * max_len * size_of::<f64>()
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
}

impl Tape {
    /// Forget the last run.
    pub fn clear(&mut self) {
        self.steps.clear();
        self.dense.clear();
        self.checkpoints.clear();
        self.checkpoint_offsets.clear();
        self.checkpoint_offsets.push(0);
    }

    /// Record a step; `posterior` is its forward posterior (empty off the grid).
    pub fn push(&mut self, step: TapeStep, weights: Option<&[f64]>, posterior: &[f64]) {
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

    /// The checkpoint at the end of block `b`.
    fn checkpoint(&self, b: usize) -> &[f64] {
        &self.checkpoints[self.checkpoint_offsets[b]..self.checkpoint_offsets[b + 1]]
    }

    /// Bytes held (for the memory report).
    pub fn bytes(&self) -> usize {
        self.steps.capacity() * size_of::<TapeStep>()
            + (self.dense.capacity() + self.checkpoints.capacity()) * 8
            + self.checkpoint_offsets.capacity() * size_of::<usize>()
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
                q,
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
                        self.tape.checkpoint(block - 1)
                    } else {
                        &done[(row - 1) * stride..(row - 1) * stride + p.len]
                    },
                )),
                _ => None,
            };
            predict(
                self.motion,
                self.grid,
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
        predict(
            self.motion,
            self.grid,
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
            return step.forward;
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
                _ => self.tape.steps[t].forward,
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

    /// Fixed-lag smoothing: each step's posterior given the steps up to `lag_s` later (the
    /// frames whose time is at most the step's plus `lag_s`), as an online filter that waits
    /// `lag_s` would report it. O(lag) per step.
    pub fn fixed_lag(&self, lag_s: f64) -> Vec<RateEstimate> {
        let steps = self.tape.steps.len();
        let duration_s: f64 = self.tape.steps.iter().skip(1).map(|s| s.dt_s).sum();
        if lag_s >= duration_s {
            // Every frame sees the end of the log: fixed-interval smoothing, in O(1) a step.
            return self.fixed_interval();
        }
        let stride = self.max_len;
        let mut time = Vec::with_capacity(steps);
        let mut now = 0.0;
        for s in &self.tape.steps {
            now += s.dt_s;
            time.push(now);
        }
        // The lag in steps: the longest run whose time span stays within lag_s.
        let mut horizon = vec![0usize; steps];
        let mut end = 0;
        for t in 0..steps {
            end = end.max(t);
            while end + 1 < steps && time[end + 1] - time[t] <= lag_s {
                end += 1;
            }
            horizon[t] = end;
        }
        let ring_len = horizon
            .iter()
            .enumerate()
            .map(|(t, h)| h - t + 1)
            .max()
            .unwrap_or(1);
        let mut ring = vec![0.0; ring_len * stride];
        let mut out = vec![
            RateEstimate {
                rate_dps: 0.0,
                rate_std_dps: None
            };
            steps
        ];
        let mut work = self.work();
        let mut alphas = vec![0.0; CHECKPOINT_EVERY * stride];
        let mut gamma_next = vec![0.0; stride];
        let mut gamma = vec![0.0; stride];
        let mut next_t = 0;
        let blocks = steps.div_ceil(CHECKPOINT_EVERY);
        for b in 0..blocks {
            let range = b * CHECKPOINT_EVERY..((b + 1) * CHECKPOINT_EVERY).min(steps);
            self.forward_block(range.clone(), &mut alphas, &mut work);
            for s in range.clone() {
                let row = (s - range.start) * stride;
                let slot = (s % ring_len) * stride;
                ring[slot..slot + stride].copy_from_slice(&alphas[row..row + stride]);
                while next_t < steps && horizon[next_t] == s {
                    let t = next_t;
                    next_t += 1;
                    if self.tape.steps[t].span.len == 0 {
                        out[t] = self.tape.steps[t].forward;
                        continue;
                    }
                    // Backward from s (where gamma = alpha) to t.
                    let slot = (s % ring_len) * stride;
                    gamma_next.copy_from_slice(&ring[slot..slot + stride]);
                    let mut smoothed = false;
                    for u in (t..s).rev() {
                        if self.tape.steps[u].span.len == 0 {
                            continue;
                        }
                        let slot = (u % ring_len) * stride;
                        smoothed = self.backward_step(
                            u,
                            &ring[slot..slot + stride],
                            &gamma_next,
                            &mut gamma,
                            &mut work,
                        );
                        std::mem::swap(&mut gamma, &mut gamma_next);
                    }
                    out[t] = if smoothed {
                        self.estimate(t, &gamma_next)
                    } else {
                        self.tape.steps[t].forward
                    };
                }
            }
        }
        out
    }

    /// The most probable rate path given the whole run (max-product, normalised per step),
    /// its states' rates as the estimates (no standard deviation: a path has none).
    pub fn viterbi(&self) -> Vec<RateEstimate> {
        let steps = self.tape.steps.len();
        let stride = self.max_len;
        let mut work = self.work();
        // Pass 1: delta forward, keeping the last delta of every block.
        let blocks = steps.div_ceil(CHECKPOINT_EVERY);
        let mut ends: Vec<Vec<f64>> = Vec::with_capacity(blocks);
        let mut deltas = vec![0.0; CHECKPOINT_EVERY * stride];
        let mut pointers = vec![0u32; CHECKPOINT_EVERY * stride];
        for b in 0..blocks {
            let range = b * CHECKPOINT_EVERY..((b + 1) * CHECKPOINT_EVERY).min(steps);
            let start = if b == 0 { None } else { Some(&ends[b - 1][..]) };
            self.delta_block(range.clone(), start, &mut deltas, &mut pointers, &mut work);
            let last = range.end - 1 - range.start;
            let len = self.tape.steps[range.end - 1].span.len;
            ends.push(deltas[last * stride..last * stride + len].to_vec());
        }
        // Pass 2: block by block from the end, recompute the pointers and trace back.
        let mut out = vec![
            RateEstimate {
                rate_dps: 0.0,
                rate_std_dps: None
            };
            steps
        ];
        let mut state: Option<usize> = None;
        for b in (0..blocks).rev() {
            let range = b * CHECKPOINT_EVERY..((b + 1) * CHECKPOINT_EVERY).min(steps);
            let start = if b == 0 { None } else { Some(&ends[b - 1][..]) };
            self.delta_block(range.clone(), start, &mut deltas, &mut pointers, &mut work);
            for t in range.clone().rev() {
                let step = &self.tape.steps[t];
                let row = (t - range.start) * stride;
                if step.span.len == 0 {
                    out[t] = step.forward;
                    state = None;
                    continue;
                }
                let linked = t + 1 < steps && self.tape.linked(t);
                let k = match (state, linked) {
                    (Some(k), true) => k,
                    _ => first_argmax(&deltas[row..row + step.span.len]),
                };
                out[t] = if step.edge {
                    step.forward
                } else {
                    RateEstimate {
                        rate_dps: self.grid.rate_dps(step.span.start + k),
                        rate_std_dps: None,
                    }
                };
                // The state at t - 1 on this path (when the chain goes on backwards).
                state = (t > 0 && self.tape.linked(t - 1)).then(|| pointers[row + k] as usize);
            }
        }
        out
    }

    /// Max-product over the steps of `range`: row `t - range.start` of `deltas` (normalised
    /// to a peak of 1) and of `pointers` (the best predecessor of each state); `start` is the
    /// previous block's last delta.
    fn delta_block(
        &self,
        range: std::ops::Range<usize>,
        start: Option<&[f64]>,
        deltas: &mut [f64],
        pointers: &mut [u32],
        work: &mut Work,
    ) {
        let stride = self.max_len;
        for t in range.clone() {
            let row = t - range.start;
            let span = self.tape.steps[t].span;
            if span.len == 0 {
                continue;
            }
            self.weights(t, &mut work.weights);
            let (done, rest) = deltas.split_at_mut(row * stride);
            let current = &mut rest[..span.len];
            let linked = t > 0 && self.tape.linked(t - 1);
            if linked {
                let previous_span = self.tape.steps[t - 1].span;
                let previous = if row == 0 {
                    &start.expect("a block after the first has a start")[..previous_span.len]
                } else {
                    &done[(row - 1) * stride..(row - 1) * stride + previous_span.len]
                };
                self.motion.propagate_max(
                    self.grid,
                    previous_span,
                    previous,
                    span,
                    current,
                    &mut work.argmax[..span.len],
                    &mut work.motion,
                );
                pointers[row * stride..row * stride + span.len]
                    .copy_from_slice(&work.argmax[..span.len]);
                for (d, w) in current.iter_mut().zip(&work.weights[..span.len]) {
                    *d *= w;
                }
            } else {
                current.copy_from_slice(&work.weights[..span.len]);
            }
            let peak = current.iter().cloned().fold(0.0f64, f64::max);
            if peak > 0.0 && peak.is_finite() {
                let inverse = 1.0 / peak;
                current.iter_mut().for_each(|d| *d *= inverse);
            } else {
                // Nothing left on the path (cannot happen where the forward pass kept mass):
                // restart from the observation.
                current.copy_from_slice(&work.weights[..span.len]);
            }
        }
    }
}

/// The first index of the largest value.
fn first_argmax(values: &[f64]) -> usize {
    let mut best = (f64::NEG_INFINITY, 0);
    for (k, v) in values.iter().enumerate() {
        if *v > best.0 {
            best = (*v, k);
        }
    }
    best.1
}

/// The MAP rate (the first of equal peaks) and the standard deviation of a posterior on `span`.
fn map_and_std(grid: &RateGrid, span: WindowSpan, posterior: &[f64]) -> (f64, f64) {
    let step = grid.step_dps();
    let (mut s1, mut s2) = (0.0, 0.0);
    for (k, p) in posterior.iter().enumerate() {
        let d = k as f64 * step;
        s1 += p * d;
        s2 += p * d * d;
    }
    let var = (s2 - s1 * s1).max(0.0);
    (
        grid.rate_dps(span.start + first_argmax(posterior)),
        var.sqrt(),
    )
}

/// Run `smoothing` on a tape.
pub(crate) fn smooth<M: MotionModel>(
    passes: &Passes<'_, M>,
    smoothing: Smoothing,
) -> Result<Vec<RateEstimate>, SmoothingError> {
    Ok(match smoothing {
        Smoothing::FixedInterval => passes.fixed_interval(),
        Smoothing::FixedLag { lag_s } => passes.fixed_lag(lag_s),
        Smoothing::Viterbi => passes.viterbi(),
    })
}
