//! Fixed-lag smoothing and the most probable rate path (Viterbi) over the tape, with the same
//! block recomputation of the forward posteriors as fixed-interval smoothing.

use raig_core::{MotionModel, RateEstimate};

use super::{CHECKPOINT_EVERY, Passes, Work};
use crate::kernel::first_argmax;

impl<M: MotionModel> Passes<'_, M> {
    /// Fixed-lag smoothing: each step's posterior given the steps up to `lag_s` later (the
    /// frames whose time is at most the step's plus `lag_s`), as an online filter that waits
    /// `lag_s` would report it. O(lag) per step.
    pub fn fixed_lag(&self, lag_s: f64) -> Vec<RateEstimate> {
        let steps = self.tape.steps.len();
        if lag_s >= self.duration_s() {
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
                        out[t] = self.forward(t);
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
                        self.forward(t)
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
                    out[t] = self.forward(t);
                    state = None;
                    continue;
                }
                let linked = t + 1 < steps && self.tape.linked(t);
                let k = match (state, linked) {
                    (Some(k), true) => k,
                    _ => first_argmax(&deltas[row..row + step.span.len]),
                };
                out[t] = if step.edge {
                    self.forward(t)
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
                    &self.tape.context(t),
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
