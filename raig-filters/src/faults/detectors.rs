//! The detectors: one frame's check in stages (saturation and frozen readings, the consensus,
//! the motion allowance, the residual tests, the per-gyro state machine), and the pass-all
//! detector that detection off is.

// Per-gyro state lives in parallel vectors indexed by gyro; index loops read clearer here.
#![allow(clippy::needless_range_loop)]

use super::intervals::open_interval;
use super::median::{median, order_key, select_median};
use super::{FaultKind, FaultMonitor, FaultStep, HELD, RESIDUAL_FAULT};

/// What the first pass over a frame found: how many gyros are saturated, and the consensus's
/// candidates (neither saturated nor stuck) with the sum of their bias-corrected readings.
struct Scan {
    saturated: usize,
    candidates: usize,
    candidate_sum: f64,
}

impl FaultMonitor {
    /// Decide which gyros this frame may use: `rates_dps` are the readings, `biases_dps` the
    /// filter's current bias estimates, `dt_s` the time since the previous frame. With
    /// detection off every gyro is used (saturation is only counted).
    pub fn check(&mut self, rates_dps: &[f64], biases_dps: &[f64], dt_s: f64) -> FaultStep {
        let n = rates_dps.len();
        if self.started {
            self.time_s += dt_s;
        }
        self.started = true;
        self.frames += 1;
        // Without a full scale, a reading beyond any gyro's range is what saturation is with
        // one: that gyro's fault at this frame.
        let full_scale = Some(
            self.full_scale_dps
                .map_or(raig_core::PLAUSIBLE_RATE_DPS, |f| {
                    self.config.saturation_limit_dps(f)
                }),
        );
        if !self.config.enabled {
            return self.pass_everything(rates_dps, biases_dps, full_scale);
        }
        let scan = self.scan(rates_dps, biases_dps, dt_s, full_scale);
        let consensus = {
            let c = select_median(
                &mut self.scratch[..scan.candidates],
                scan.candidate_sum / scan.candidates as f64,
            );
            if c.is_finite() {
                c
            } else {
                median(&mut self.scratch, rates_dps, biases_dps, |_| true)
            }
        };
        let m = self.usable_count.max(1) as f64;
        let (lambda, average_scale) = self.follow_motion(consensus, dt_s);
        let residual_scale = (1.0 + std::f64::consts::FRAC_PI_2 / m).sqrt();
        let any_event = self.test_residuals(
            rates_dps,
            biases_dps,
            consensus,
            (lambda, average_scale),
            residual_scale,
        );
        let (mut active_count, usable_count) =
            self.update_states(n, any_event, consensus, residual_scale, dt_s);
        // The fallback rate only for a frame that needs it (no gyro active): its sums run in
        // gyro order, one chain of additions each, which would cost every frame.
        let mut fallback_dps = f64::NAN;
        if active_count == 0 {
            // The residual test rejected every gyro: the motion is beyond the tolerances (or
            // most of the array failed at once); a test against the others means nothing then,
            // so every gyro that is neither saturated nor stuck is used.
            self.frames_without_active += 1;
            self.active[..n].copy_from_slice(&self.usable[..n]);
            active_count = usable_count;
            fallback_dps = fallback_rate(
                rates_dps,
                biases_dps,
                &self.usable[..n],
                &self.saturated[..n],
            );
        }
        self.usable_count = usable_count;
        let step = FaultStep {
            active: active_count,
            saturated: scan.saturated,
            consensus_dps: consensus,
            fallback_dps,
        };
        self.match_gains(rates_dps, biases_dps, consensus, residual_scale);
        step
    }

    /// Detection off: every gyro, every frame (the filters as published); saturation is only
    /// counted, and the fallback is the mean of all bias-corrected readings.
    fn pass_everything(
        &mut self,
        rates_dps: &[f64],
        biases_dps: &[f64],
        full_scale: Option<f64>,
    ) -> FaultStep {
        let n = rates_dps.len();
        let mut saturated = 0;
        for ((z, flag), frames) in rates_dps
            .iter()
            .zip(&mut self.saturated[..n])
            .zip(&mut self.saturated_frames[..n])
        {
            let sat = is_saturated(*z, full_scale);
            *flag = sat;
            if sat {
                saturated += 1;
                *frames += 1;
            }
        }
        self.active[..n].fill(true);
        self.usable[..n].fill(true);
        self.usable_count = n;
        let all: f64 = rates_dps
            .iter()
            .zip(biases_dps)
            .fold(0.0, |a, (z, b)| a + (z - b));
        FaultStep {
            active: n,
            saturated,
            consensus_dps: f64::NAN,
            fallback_dps: all / n.max(1) as f64,
        }
    }

    /// One pass: saturation, frozen readings (bit-identical to the previous frame) and the
    /// consensus's candidates (neither saturated nor stuck), as ordering keys in the scratch.
    /// Their sum is only the median's first guess (the median is exact whatever the guess),
    /// so it is summed in four lanes, without one long chain of dependent additions.
    fn scan(
        &mut self,
        rates_dps: &[f64],
        biases_dps: &[f64],
        dt_s: f64,
        full_scale: Option<f64>,
    ) -> Scan {
        let n = rates_dps.len();
        let mut saturated = 0;
        let mut candidates = 0;
        let mut guess_sums = [0.0f64; 4];
        let rates = &rates_dps[..n];
        let biases = &biases_dps[..n];
        let flags = &mut self.saturated[..n];
        let saturated_frames = &mut self.saturated_frames[..n];
        let last = &mut self.last_reading[..n];
        let frozen = &mut self.frozen_s[..n];
        let open = &self.open[..n];
        let any_open = self.open_count > 0;
        let keys = &mut self.scratch[..n];
        for i in 0..n {
            let z = rates[i];
            let sat = is_saturated(z, full_scale);
            flags[i] = sat;
            if sat {
                saturated += 1;
                saturated_frames[i] += 1;
            }
            if z == last[i] {
                frozen[i] += dt_s;
            } else {
                frozen[i] = 0.0;
            }
            last[i] = z;
            let stuck =
                any_open && frozen[i] > 0.0 && open[i].is_some_and(|o| o.kind == FaultKind::Stuck);
            let c = z - biases[i];
            let candidate = !(sat || stuck) && c.is_finite();
            // Written every time, kept (counted) only for a candidate: no branch.
            keys[candidates] = order_key(c.to_bits() as i64);
            candidates += usize::from(candidate);
            guess_sums[i % 4] += if candidate { c } else { 0.0 };
        }
        Scan {
            saturated,
            candidates,
            candidate_sum: (guess_sums[0] + guess_sums[1]) + (guess_sums[2] + guess_sums[3]),
        }
    }

    /// Follow the motion with this frame's `consensus`: the rate and acceleration envelopes
    /// and the disagreement they allow (`spread_dps`). Returns the jump average's smoothing
    /// factor and noise scale for `dt_s`.
    fn follow_motion(&mut self, consensus: f64, dt_s: f64) -> (f64, f64) {
        let (lambda, average_scale, decay) = self.rates_for(dt_s);
        let acceleration = if self.previous_consensus_dps.is_finite() && dt_s > 0.0 {
            (consensus - self.previous_consensus_dps).abs() / dt_s
        } else {
            0.0
        };
        self.previous_consensus_dps = consensus;
        self.rate_envelope_dps = consensus.abs().max(self.rate_envelope_dps * decay);
        self.acceleration_envelope_dps2 = acceleration.max(self.acceleration_envelope_dps2 * decay);
        self.spread_dps = self.config.scale_factor_tolerance * self.rate_envelope_dps
            + self.config.time_skew_s * self.acceleration_envelope_dps2;
        (lambda, average_scale)
    }

    /// The arithmetic of the tests, without branches (it vectorises): each gyro's jump
    /// average and residual test, and what about it needs the state machine
    /// (`RESIDUAL_FAULT`; `HELD`: a saturated or repeated reading) into `events`. Returns the
    /// union of the events.
    fn test_residuals(
        &mut self,
        rates_dps: &[f64],
        biases_dps: &[f64],
        consensus: f64,
        (lambda, average_scale): (f64, f64),
        residual_scale: f64,
    ) -> u8 {
        let n = rates_dps.len();
        // Disjoint borrows of the per-gyro state, each sliced to n: no reloads, no index checks.
        let (k, spread, jump_min) = (self.k, self.spread_dps, self.config.jump_min_dps);
        let rates = &rates_dps[..n];
        let biases = &biases_dps[..n];
        let sigma = &self.sigma_dps[..n];
        let saturated_now = &self.saturated[..n];
        let frozen = &self.frozen_s[..n];
        let average = &mut self.average_dps[..n];
        let at_change = &mut self.consensus_at_change[..n];
        let events = &mut self.events[..n];
        let mut any_event = 0u8;
        for i in 0..n {
            let c = rates[i] - biases[i];
            let s = sigma[i] * residual_scale;
            let instant_limit = k * s + spread;
            let average_limit = k * s * average_scale + spread + jump_min;
            let r = c - consensus;
            let tested = !saturated_now[i] && r.is_finite();
            // The average follows only frames whose motion leaves the gyros agreeing to within
            // their noise (a jump is judged while the platform is slow), and its input is
            // Huber-limited: one wild reading cannot hold it up for long. (The clamp of a
            // finite `r`; `f64::clamp` checks its bounds every call.)
            let limited = r.max(-instant_limit).min(instant_limit);
            let updated = average[i] + lambda * (limited - average[i]);
            average[i] = if tested && spread <= k * s {
                updated
            } else {
                average[i]
            };
            let residual_fault = if tested {
                r.abs() > instant_limit || average[i].abs() > average_limit
            } else {
                !r.is_finite()
            };
            let moving = frozen[i] == 0.0;
            at_change[i] = if moving { consensus } else { at_change[i] };
            events[i] = (u8::from(residual_fault) * RESIDUAL_FAULT)
                | (u8::from(!moving || saturated_now[i]) * HELD);
            any_event |= events[i];
        }
        any_event
    }

    /// The per-gyro state machine over the first `n` gyros: open, hold and close fault
    /// intervals from this frame's events, and mark the gyros used (`active`) and whose bias
    /// may be learnt (`usable`). Returns how many of each.
    fn update_states(
        &mut self,
        n: usize,
        any_event: u8,
        consensus: f64,
        residual_scale: f64,
        dt_s: f64,
    ) -> (usize, usize) {
        let (k, time_s) = (self.k, self.time_s);
        let (stuck_time, recover_time) = (self.config.stuck_time_s, self.config.recover_time_s);
        let sigma = &self.sigma_dps[..n];
        let saturated_now = &self.saturated[..n];
        let frozen = &self.frozen_s[..n];
        let events = &self.events[..n];
        let at_change = &self.consensus_at_change[..n];
        let open = &mut self.open[..n];
        let last_strike = &mut self.last_strike_s[..n];
        let active = &mut self.active[..n];
        let usable = &mut self.usable[..n];
        let excluded_frames = &mut self.excluded_frames[..n];
        let (intervals, unlisted) = (&mut self.intervals, &mut self.unlisted);
        // What the step reports: the gyros used, usable, and out after this frame.
        let (mut active_count, mut usable_count, mut open_count) = (0usize, 0usize, 0usize);
        if any_event == 0 && self.open_count == 0 {
            // Every gyro healthy, as on nearly every frame: all used, all usable.
            active.fill(true);
            usable.fill(true);
            self.open_count = 0;
            return (n, n);
        }
        // More than half the array failing the residual test at once is the platform, not the
        // gyros (a jolt the motion allowance, which follows the consensus, has not caught up
        // with; faults of separate gyros are separate events): against a median of mostly
        // "faulty" gyros the test means nothing, so it neither opens nor holds a fault this
        // frame. The stuck, frozen and saturation tests still apply.
        let failing = events.iter().filter(|e| **e & RESIDUAL_FAULT != 0).count();
        let jolt = 2 * failing > n;
        for i in 0..n {
            if events[i] == 0 && open[i].is_none() {
                // A healthy gyro, as nearly all are: used, usable, nothing to open.
                active[i] = true;
                usable[i] = true;
                active_count += 1;
                usable_count += 1;
                continue;
            }
            let s = sigma[i] * residual_scale;
            let residual_fault = !jolt && events[i] & RESIDUAL_FAULT != 0;
            // Stuck: the reading repeated exactly while the consensus moved more than a
            // healthy gyro's change could miss it by (the difference of two residuals,
            // standard deviation `sqrt(2) s`, beyond `k` of them): a frozen or clipped
            // reading is out from its second frame.
            let stuck = frozen[i] > 0.0
                && (consensus - at_change[i]).abs() > k * s * std::f64::consts::SQRT_2;
            // A reading unchanged for `stuck_time` carries nothing new: it teaches no bias,
            // and a gyro out for any fault is not readmitted while its reading stays frozen
            // (at rest the stuck test cannot tell a frozen reading from a still platform,
            // and a bias learnt from it is the frozen value's error once the gyro moves).
            // A shorter repeat while the consensus holds still is what a quantised gyro at
            // rest reads (the same code on two frames in a row, every few frames for a noise
            // of a few counts): it neither opens a fault nor holds one open, or a gyro once out
            // as stuck could not be readmitted at rest.
            let frozen_long = frozen[i] >= stuck_time;
            let mut transient = false;
            match open[i] {
                None => {
                    // A reading repeated while the others moved is stale this frame; it is a
                    // stuck gyro (an interval, readmitted only after `recover_time`) once it
                    // has stayed frozen for `stuck_time` (a single repeated sample in a fast
                    // move is a late sample, not a broken gyro).
                    if stuck && frozen_long {
                        open[i] = Some(open_interval(
                            intervals,
                            unlisted,
                            i,
                            FaultKind::Stuck,
                            time_s,
                        ));
                    } else if residual_fault && !stuck && time_s - last_strike[i] >= recover_time {
                        // A first failure after `recover_time` of passing is a transient
                        // (one wild frame, a jolt): that frame is left out, nothing opens. A
                        // second within `recover_time` is a fault, with its probation.
                        last_strike[i] = time_s;
                        transient = true;
                    } else if residual_fault && !stuck {
                        // (A stale reading's residual is its lateness, not a fault.)
                        open[i] = Some(open_interval(
                            intervals,
                            unlisted,
                            i,
                            FaultKind::Residual,
                            time_s,
                        ));
                    }
                }
                Some(mut o) => {
                    if stuck || residual_fault || saturated_now[i] || frozen_long {
                        o.clean_s = 0.0;
                        open[i] = Some(o);
                    } else {
                        o.clean_s += dt_s;
                        if o.clean_s >= recover_time {
                            if let Some(interval) = intervals.get_mut(o.interval) {
                                interval.end_s = Some(time_s);
                            }
                            open[i] = None;
                        } else {
                            open[i] = Some(o);
                        }
                    }
                }
            }
            let excluded = open[i].is_some();
            let stale = (stuck || transient) && !excluded;
            active[i] = !excluded && !saturated_now[i] && !stale;
            usable[i] = !saturated_now[i]
                && !stale
                && !frozen_long
                && !open[i].is_some_and(|o| o.kind == FaultKind::Stuck);
            if excluded || stale {
                excluded_frames[i] += 1;
            }
            active_count += usize::from(active[i]);
            usable_count += usize::from(usable[i]);
            open_count += usize::from(excluded);
        }
        self.open_count = open_count;
        (active_count, usable_count)
    }

    /// The per-frame constants for a frame spacing of `dt_s` (kept for the last spacing seen:
    /// a uniformly sampled array computes its exponentials once): the jump average's
    /// smoothing factor, its noise scale `sqrt(lambda / (2 - lambda))`, and the motion
    /// envelopes' decay.
    fn rates_for(&mut self, dt_s: f64) -> (f64, f64, f64) {
        if dt_s.to_bits() != self.constants_dt_s.to_bits() {
            let lambda = 1.0 - (-dt_s.max(0.0) / self.config.jump_time_s).exp();
            let decay = if self.config.motion_memory_s > 0.0 {
                (-dt_s.max(0.0) / self.config.motion_memory_s).exp()
            } else {
                0.0
            };
            self.constants_dt_s = dt_s;
            self.constants = (lambda, (lambda / (2.0 - lambda)).sqrt(), decay);
        }
        self.constants
    }
}

/// Whether a reading is at the full scale (`None`: no saturation test); NaN compares false, so a
/// non-finite reading counts as saturated.
#[inline(always)]
fn is_saturated(z: f64, full_scale: Option<f64>) -> bool {
    full_scale.is_some_and(|f| z.abs() >= f || z.is_nan())
}

/// The rate to report when no gyro is active: the mean of the bias-corrected readings of the
/// gyros `usable` marks; when none is, of the gyros `saturated` marks (a saturated reading
/// still says the rate is at least the full scale; a stuck one, such as a dead gyro's
/// constant, says nothing); of all gyros only when neither marks any (summed in gyro order).
fn fallback_rate(
    rates_dps: &[f64],
    biases_dps: &[f64],
    usable: &[bool],
    saturated: &[bool],
) -> f64 {
    let (mut usable_sum, mut usable_count) = (0.0f64, 0usize);
    let (mut saturated_sum, mut saturated_count, mut all) = (0.0f64, 0usize, 0.0f64);
    for (((z, b), on), sat) in rates_dps.iter().zip(biases_dps).zip(usable).zip(saturated) {
        let c = z - b;
        all += c;
        if *on {
            usable_sum += c;
            usable_count += 1;
        }
        if *sat {
            saturated_sum += c;
            saturated_count += 1;
        }
    }
    if usable_count > 0 {
        usable_sum / usable_count as f64
    } else if saturated_count > 0 {
        saturated_sum / saturated_count as f64
    } else {
        all / rates_dps.len().max(1) as f64
    }
}
