//! The dense forward algorithm: a scaled forward recursion over a small state space with a
//! full transition matrix (what generic HMM libraries such as hmmlearn do), used for exactness
//! checks and the side-by-side comparison with hmmlearn in `cargo xtask bench hmm`.
//!
//! Each step is `alpha_t = normalise((alpha_{t-1} A) .* f_t)`: the row-vector product is a sum
//! of scaled rows of `A` (row-major, so every update is a contiguous multiply-add, SIMD
//! dispatched at run time by pulp) into a buffer owned by the filter; the log-likelihood is the
//! sum of the logs of the normalisers.

/// A dense forward filter over `k` states.
#[derive(Clone, Debug)]
pub struct DenseForward {
    /// The transition matrix, row-major with rows `stride` apart, from `offset` on (both
    /// chosen so that every row starts on a 64-byte cache line: SIMD loads never straddle two).
    transition: Vec<f64>,
    offset: usize,
    stride: usize,
    alpha: Vec<f64>,
    next: Vec<f64>,
    log_likelihood: f64,
    started: bool,
    /// Whether the next product walks the matrix backwards (see [`RowCombination`]).
    reverse: bool,
    start: Vec<f64>,
}

/// Why a dense model cannot be used.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum DenseError {
    /// A row of the transition matrix does not sum to 1, or holds a negative or non-finite
    /// entry.
    #[error(
        "transition row {row}: expected non-negative finite entries summing to 1, the sum is {sum}"
    )]
    BadRow {
        /// The row.
        row: usize,
        /// Its sum.
        sum: f64,
    },
    /// Sizes that do not match.
    #[error("sizes: {0}")]
    Size(String),
}

impl DenseForward {
    /// A filter with row-stochastic `transition` (`k x k`, row-major: `P(to = j | from = i)` at
    /// `i * k + j`) and initial distribution `start`.
    pub fn new(transition: &[f64], start: &[f64]) -> Result<Self, DenseError> {
        let k = start.len();
        if transition.len() != k * k || k == 0 {
            return Err(DenseError::Size(format!(
                "{} transition entries for {k} states",
                transition.len()
            )));
        }
        for row in 0..k {
            let r = &transition[row * k..(row + 1) * k];
            let sum: f64 = r.iter().sum();
            if r.iter().any(|p| !p.is_finite() || *p < 0.0) || (sum - 1.0).abs() > 1e-9 {
                return Err(DenseError::BadRow { row, sum });
            }
        }
        const LINE_F64S: usize = 8;
        let stride = k.next_multiple_of(LINE_F64S);
        let mut storage = vec![0.0; stride * k + LINE_F64S];
        let offset = storage.as_ptr().align_offset(64).min(LINE_F64S);
        for (to, from) in storage[offset..]
            .chunks_exact_mut(stride)
            .zip(transition.chunks_exact(k))
        {
            to[..k].copy_from_slice(from);
        }
        Ok(Self {
            transition: storage,
            offset,
            stride,
            alpha: vec![0.0; k],
            next: vec![0.0; k],
            log_likelihood: 0.0,
            started: false,
            reverse: false,
            start: start.to_vec(),
        })
    }

    /// Number of states.
    pub fn states(&self) -> usize {
        self.start.len()
    }

    /// Forget everything.
    pub fn reset(&mut self) {
        self.log_likelihood = 0.0;
        self.started = false;
        self.reverse = false;
    }

    /// One step with the frame's likelihoods `f_t` (one per state, not logs). Returns the
    /// step's normaliser; when every state has zero likelihood the belief restarts from the
    /// frame alone (uniform prior) and the step returns 0.
    pub fn step(&mut self, likelihood: &[f64]) -> f64 {
        let k = self.states();
        if self.started {
            pulp::Arch::new().dispatch(RowCombination {
                weights: &self.alpha,
                rows: &self.transition[self.offset..self.offset + self.stride * k],
                stride: self.stride,
                out: &mut self.next,
                reverse: self.reverse,
            });
            self.reverse = !self.reverse;
        } else {
            self.next.copy_from_slice(&self.start);
            self.started = true;
        }
        let mut total = 0.0;
        for ((a, n), f) in self.alpha.iter_mut().zip(&self.next).zip(&likelihood[..k]) {
            *a = n * f;
            total += *a;
        }
        if total > 0.0 && total.is_finite() {
            let inv = 1.0 / total;
            self.alpha.iter_mut().for_each(|a| *a *= inv);
            self.log_likelihood += total.ln();
            total
        } else {
            let mass: f64 = likelihood[..k].iter().sum();
            for (a, f) in self.alpha.iter_mut().zip(&likelihood[..k]) {
                *a = if mass > 0.0 { f / mass } else { 1.0 / k as f64 };
            }
            0.0
        }
    }

    /// The filtered distribution after the last step.
    pub fn belief(&self) -> &[f64] {
        &self.alpha
    }

    /// Sum of the logs of the normalisers so far (the sequence's log-likelihood).
    pub fn log_likelihood(&self) -> f64 {
        self.log_likelihood
    }
}

/// `out = sum_i weights[i] * rows[i, :]` for row-major `rows`, `stride` apart.
///
/// A 128-state matrix (128 KiB) does not fit the 32 KiB L1 cache, so the product streams it from
/// L2 and L2 bandwidth bounds the step. Successive steps walk the matrix in opposite orders
/// (`reverse`): the part the previous step touched last, still in L1, is read first. The sums
/// then run in opposite orders too, which changes results only by rounding.
struct RowCombination<'a> {
    weights: &'a [f64],
    rows: &'a [f64],
    stride: usize,
    out: &'a mut [f64],
    reverse: bool,
}

impl pulp::WithSimd for RowCombination<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, simd: S) {
        // Columns in blocks of eight vectors held in registers while every row is added, so
        // each output is stored once.
        const BLOCK: usize = 8;
        let k = self.out.len();
        let lanes = S::F64_LANES;
        let width = BLOCK * lanes;
        let zero = simd.splat_f64s(0.0);
        let blocks = k / width;
        let block_sum = |start: usize, acc: &mut [S::f64s; BLOCK], row: &[f64], w: f64| {
            let (r, _) = S::as_simd_f64s(&row[start..start + width]);
            let wv = simd.splat_f64s(w);
            for l in 0..BLOCK {
                acc[l] = simd.mul_add_f64s(wv, r[l], acc[l]);
            }
        };
        for b in 0..blocks {
            let block = if self.reverse { blocks - 1 - b } else { b };
            let start = block * width;
            let mut acc = [zero; BLOCK];
            let rows = self.rows.chunks_exact(self.stride).zip(self.weights);
            if self.reverse {
                rows.rev()
                    .for_each(|(row, w)| block_sum(start, &mut acc, row, *w));
            } else {
                rows.for_each(|(row, w)| block_sum(start, &mut acc, row, *w));
            }
            let (out, _) = S::as_mut_simd_f64s(&mut self.out[start..start + width]);
            out.copy_from_slice(&acc);
        }
        // The remaining columns, one at a time.
        for j in blocks * width..k {
            let mut acc = 0.0;
            for (i, w) in self.weights.iter().enumerate() {
                acc = w.mul_add(self.rows[i * self.stride + j], acc);
            }
            self.out[j] = acc;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A two-state chain checked against the forward recursion written out by hand.
    #[test]
    fn two_state_chain_matches_the_hand_recursion() {
        let a = [0.9, 0.1, 0.2, 0.8];
        let start = [0.5, 0.5];
        let frames = [[0.3, 0.6], [0.5, 0.1], [0.2, 0.9]];
        let mut f = DenseForward::new(&a, &start).unwrap();
        let mut alpha = [start[0] * frames[0][0], start[1] * frames[0][1]];
        let mut log_p = (alpha[0] + alpha[1]).ln();
        let s = alpha[0] + alpha[1];
        alpha = [alpha[0] / s, alpha[1] / s];
        f.step(&frames[0]);
        for fr in &frames[1..] {
            let p0 = alpha[0] * a[0] + alpha[1] * a[2];
            let p1 = alpha[0] * a[1] + alpha[1] * a[3];
            let (u0, u1) = (p0 * fr[0], p1 * fr[1]);
            log_p += (u0 + u1).ln();
            alpha = [u0 / (u0 + u1), u1 / (u0 + u1)];
            f.step(fr);
        }
        approx::assert_relative_eq!(f.log_likelihood(), log_p, max_relative = 1e-14);
        approx::assert_relative_eq!(f.belief()[0], alpha[0], max_relative = 1e-14);
        assert!(DenseForward::new(&[0.5, 0.4, 0.5, 0.5], &start).is_err());
    }
}
