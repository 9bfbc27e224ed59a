//! The forward kernel of the RAIG filter, shared by the forward pass (`hmm`) and the offline
//! passes (`smooth`) so that both compute the same floats: the prior (`predict`), the scaled
//! recursion with its moments and argmax (`combine`), the Gaussian observation weights
//! (`gaussian_weights`), with `raig_core::lanes`' four-lane sums, whose fixed combination
//! order makes results independent of the CPU's vector width. The offline passes'
//! posterior summary (`map_and_std`, `first_argmax`) lives here too.

use raig_core::grid::{RateGrid, WindowSpan};
use raig_core::lanes::sum4;
use raig_core::{MotionModel, StepContext};

/// The prior of a step: the previous posterior propagated through the motion model into
/// `span` (uniform on the first step after a start or an off-grid frame). Returns the mass
/// that fell outside the window; `ctx` is the step's (the transition into it). The forward pass and the smoothing passes' recomputation
/// share it, so they produce the same floats.
pub(crate) fn predict<M: MotionModel>(
    motion: &M,
    grid: &RateGrid,
    ctx: &StepContext<'_>,
    previous: Option<(WindowSpan, &[f64])>,
    span: WindowSpan,
    predicted: &mut [f64],
    scratch: &mut [f64],
) -> f64 {
    match previous {
        Some((from, prior)) => {
            motion.propagate(grid, ctx, from, prior, span, predicted, scratch);
            (1.0 - sum4(predicted)).clamp(0.0, 1.0)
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

/// The first index of the largest value.
pub(crate) fn first_argmax(values: &[f64]) -> usize {
    let mut best = (f64::NEG_INFINITY, 0);
    for (k, v) in values.iter().enumerate() {
        if *v > best.0 {
            best = (*v, k);
        }
    }
    best.1
}

/// The MAP rate (the first of equal peaks) and the standard deviation of a posterior on `span`.
pub(crate) fn map_and_std(grid: &RateGrid, span: WindowSpan, posterior: &[f64]) -> (f64, f64) {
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
