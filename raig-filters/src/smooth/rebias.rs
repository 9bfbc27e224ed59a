//! The biases re-estimated non-causally from a smoothed pass: a correction common to all gyros
//! per step, from the rest frames before and after, weighted by a two-sided kernel of the bias
//! model's time constant.

use raig_core::{MotionModel, RateEstimate};

use super::{CHECKPOINT_EVERY, Observation, Passes, Rebiased, TapeStep};

/// A step's observation centre under the current biases and its standard deviation, deg/s
/// (`None` for a frame off the grid, on the window's edge, or without a quadratic observation).
fn observation(step: &TapeStep, shift_dps: f64) -> Option<(f64, f64)> {
    let Observation::Quadratic(q) = step.observation else {
        return None;
    };
    (step.span.len > 0 && !step.edge && q.curvature > 0.0)
        .then(|| (q.centre_dps - shift_dps, q.curvature.sqrt().recip()))
}

/// Half the span over which a step counts as at rest, in bias time constants.
const REST_HALF_WIDTH: f64 = 0.05;

/// Re-estimate the biases from a first smoothing (`first`, its estimates).
///
/// **Rests.** A step is *held* when its smoothed rate sits on the same state as a neighbour's:
/// the motion model holding the rate while the readings wander around it (in a move, the
/// estimate follows the readings from state to state). A step is at rest when at least half
/// of the steps within `REST_HALF_WIDTH` time constants of it are held, and its observation
/// lies within 4 standard deviations of the rate they are held at. Its bias observation is
/// `y = centre - held rate`: the error of the forward pass's mean bias as this frame tells it.
/// Every step of a rest counts, held itself or not: the held steps alone are those whose
/// readings lay closest to the held rate, and would say a lagged bias was nearer than it was.
///
/// **Kernel.** The correction at step `t` is `sum_s K(t, s) y_s / max(sum_s K(t, s), 1)` over
/// the rest steps before and after, with the two-sided kernel `K = exp(-|t_s - t| /
/// time_constant_s)`: the rests on both sides of a move say what the mean bias was during it,
/// where the forward pass had only the past and lagged a drifting bias by about the time
/// constant. Fewer than one frame's worth of weight in reach shrinks the correction towards 0
/// (the forward biases).
///
/// Then the forward posteriors under the corrected observations, for the second pass's
/// checkpoints. `None` when a step's observation is not a quadratic (a non-Gaussian noise
/// model): the passes keep the forward biases.
pub(crate) fn rebias<M: MotionModel>(
    passes: &Passes<'_, M>,
    first: &[RateEstimate],
    time_constant_s: f64,
) -> Option<Rebiased> {
    let tape = passes.tape;
    let steps = tape.steps.len();
    if tape
        .steps
        .iter()
        .any(|s| matches!(s.observation, Observation::Dense { .. }))
        || !(time_constant_s > 0.0 && time_constant_s.is_finite())
        || steps == 0
    {
        return None;
    }
    let current = |t: usize| passes.rebiased.map_or(0.0, |r| r.shift_dps[t]);
    // Held steps: the smoothed rate on the same state as a neighbour's (while the readings
    // wander around it), with running sums of them and of their rates.
    let rate = |t: usize| first[t].rate_dps;
    let valid = |t: usize| observation(&tape.steps[t], 0.0).is_some();
    let held = |t: usize| {
        valid(t)
            && ((t > 0 && valid(t - 1) && rate(t - 1) == rate(t))
                || (t + 1 < steps && valid(t + 1) && rate(t + 1) == rate(t)))
    };
    let mut held_sum = vec![0.0; steps + 1];
    let mut rate_sum = vec![0.0; steps + 1];
    for t in 0..steps {
        let h = if held(t) { 1.0 } else { 0.0 };
        held_sum[t + 1] = held_sum[t] + h;
        rate_sum[t + 1] = rate_sum[t] + h * rate(t);
    }
    let mean_dt = passes.duration_s() / (steps.max(2) - 1) as f64;
    let half = if mean_dt > 0.0 {
        (REST_HALF_WIDTH * time_constant_s / mean_dt).round() as usize
    } else {
        0
    };
    // The rest steps' bias observations (NaN: not at rest).
    let mut y = vec![f64::NAN; steps];
    for (t, y) in y.iter_mut().enumerate() {
        let Some((centre, std)) = observation(&tape.steps[t], current(t)) else {
            continue;
        };
        let (lo, hi) = (t.saturating_sub(half), (t + half + 1).min(steps));
        let count = held_sum[hi] - held_sum[lo];
        if count < 0.5 * (hi - lo) as f64 {
            continue;
        }
        let held_rate = (rate_sum[hi] - rate_sum[lo]) / count;
        if (centre - held_rate).abs() < 4.0 * std {
            *y = centre - held_rate;
        }
    }
    drop((held_sum, rate_sum));
    let keep = |t: usize| (-tape.steps[t].dt_s / time_constant_s).exp();
    // Forward sums (steps up to t), then backward ones (steps after t) added in place.
    let mut numerator = vec![0.0; steps];
    let mut weight = vec![0.0; steps];
    let (mut n, mut d) = (0.0, 0.0);
    for t in 0..steps {
        let a = keep(t);
        n *= a;
        d *= a;
        if y[t].is_finite() {
            n += y[t];
            d += 1.0;
        }
        numerator[t] = n;
        weight[t] = d;
    }
    let (mut n, mut d) = (0.0, 0.0);
    let mut shift_dps = numerator;
    for t in (0..steps).rev() {
        let total = weight[t] + d;
        shift_dps[t] = current(t) + (shift_dps[t] + n) / total.max(1.0);
        if y[t].is_finite() {
            n += y[t];
            d += 1.0;
        }
        let a = keep(t);
        n *= a;
        d *= a;
    }
    drop((weight, y));
    let mut rebiased = Rebiased {
        shift_dps,
        checkpoints: Vec::new(),
        checkpoint_offsets: vec![0],
    };
    let stride = passes.max_len;
    let mut alphas = vec![0.0; CHECKPOINT_EVERY * stride];
    let mut work = passes.work();
    for b in 0..steps / CHECKPOINT_EVERY {
        let range = b * CHECKPOINT_EVERY..(b + 1) * CHECKPOINT_EVERY;
        let second = Passes {
            rebiased: Some(&rebiased),
            ..*passes
        };
        second.forward_block(range.clone(), &mut alphas, &mut work);
        let last = range.end - 1;
        let len = tape.steps[last].span.len;
        let row = (last - range.start) * stride;
        rebiased
            .checkpoints
            .extend_from_slice(&alphas[row..row + len]);
        rebiased.checkpoint_offsets.push(rebiased.checkpoints.len());
    }
    Some(rebiased)
}
