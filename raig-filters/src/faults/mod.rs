//! Sensor faults, one monitor every filter shares: saturation (a reading at the sensor's full
//! scale), stuck gyros (no calibration variance, or a reading frozen while the others move) and
//! bias jumps or wild readings (a residual test against the other gyros). A faulty gyro is left
//! out of that step's estimate and bias update and readmitted once it passes the tests again;
//! each fault interval is kept for the diagnostics.
//!
//! The residual test is the parity idea of redundant-IMU fault detection reduced to one axis:
//! with every gyro measuring the same rate, `r_i = (z_i - b_i) - median_j (z_j - b_j)` is white
//! noise of variance `sigma_i^2 (1 + pi / (2 m))` (the median of `m` gyros has variance
//! `pi sigma^2 / (2 m)`) for a healthy gyro. Two statistics are tested against the normal
//! quantile `k` that a healthy gyro exceeds with probability `false_alarm` per frame:
//!
//! - the residual itself (`|r_i| > k s_i`, a wild reading), and
//! - its exponential average over `jump_time_s` (`|e_i| > k s_i sqrt(l / (2 - l))`, with
//!   `l = 1 - exp(-dt / jump_time_s)`, a bias jump too small to see in one frame).
//!
//! Both thresholds add `scale_factor_tolerance * |rate| + time_skew_s * |d rate / dt|` (gyros
//! that disagree by their scale factors during fast motion, or that are sampled a little apart
//! while the rate changes, are not faulty; rate and acceleration are envelopes that remember
//! the last `motion_memory_s`), and the averaged one adds `jump_min_dps` (slow bias drift of a
//! filter with fixed biases is not a jump) and is only updated while that allowance is within
//! the noise. On the MIMU4444 board of
//! `shared/data` (eight chips, uncalibrated) the residuals during motion average
//! `0.009 |rate| + 0.00016 s |d rate / dt|`; the defaults allow about three times that.

// Per-gyro state lives in parallel vectors indexed by gyro; index loops read clearer here.
#![allow(clippy::needless_range_loop)]

mod config;
mod gains;
mod intervals;
mod median;

use raig_core::InitialConditions;

pub use config::FaultConfig;
use intervals::open_interval;
pub use intervals::{FaultInterval, FaultKind, MAX_LISTED_INTERVALS};
use median::{median, order_key, select_median};

/// A gyro's residual test failed this frame (a bit of `FaultMonitor::events`).
const RESIDUAL_FAULT: u8 = 1;
/// A gyro's reading is saturated or repeats the previous frame's (a bit of
/// `FaultMonitor::events`): the state machine decides.
const HELD: u8 = 2;

#[derive(Clone, Copy, Debug, PartialEq)]
struct Open {
    kind: FaultKind,
    interval: usize,
    clean_s: f64,
}

/// What the monitor decided for one frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FaultStep {
    /// Gyros used this frame (0 only when every gyro is saturated or stuck).
    pub active: usize,
    /// Gyros at their full scale this frame.
    pub saturated: usize,
    /// The median of the bias-corrected readings of the gyros that are neither saturated nor
    /// stuck (all gyros' when none is left), deg/s: what the residual test compares with
    /// (NaN when detection is off: there is no test, and the median is not computed).
    pub consensus_dps: f64,
    /// The mean of the bias-corrected readings of the gyros that are neither saturated nor
    /// stuck (all gyros' when none is left), deg/s: the rate to report when no gyro passes the
    /// residual test (motion beyond the tolerances) or all are saturated. With detection on it
    /// is computed only for such a frame (`active == 0`), and NaN on any other.
    pub fallback_dps: f64,
}

/// The fault monitor (see the module docs). Buffers are sized at `reset`; a check does not
/// allocate.
#[derive(Clone, Debug)]
pub struct FaultMonitor {
    config: FaultConfig,
    k: f64,
    full_scale_dps: Option<f64>,
    sigma_dps: Vec<f64>,
    average_dps: Vec<f64>,
    last_reading: Vec<f64>,
    frozen_s: Vec<f64>,
    consensus_at_change: Vec<f64>,
    open: Vec<Option<Open>>,
    /// How many gyros have an open interval (after the last check or reset): when none has,
    /// the check skips the per-gyro state machine on a frame without events.
    open_count: usize,
    active: Vec<bool>,
    saturated: Vec<bool>,
    usable: Vec<bool>,
    /// How many gyros the last check found usable.
    usable_count: usize,
    learn: Vec<bool>,
    /// Per gyro, what the last check's branch-free pass found (`RESIDUAL_FAULT`, `HELD`).
    events: Vec<u8>,
    scratch: Vec<i64>,
    gain_sums: Vec<(f64, f64)>,
    gains: Vec<f64>,
    gain_scale: f64,
    readings: Vec<f64>,
    gain_matched: bool,
    /// Per gyro, the array's mean gain over its own (the whole-array matching's factors), and
    /// whether a frame taught the gains since they were computed.
    match_factors: Vec<f64>,
    factors_stale: bool,
    /// `precision_of(sigma_i * gain_scale)` per gyro, for the `gain_scale` it was computed at.
    precisions: Vec<f64>,
    precisions_scale: f64,
    previous_consensus_dps: f64,
    rate_envelope_dps: f64,
    acceleration_envelope_dps2: f64,
    spread_dps: f64,
    time_s: f64,
    started: bool,
    constants_dt_s: f64,
    constants: (f64, f64, f64),
    intervals: Vec<FaultInterval>,
    unlisted: u64,
    excluded_frames: Vec<u64>,
    saturated_frames: Vec<u64>,
    frames: u64,
    frames_without_active: u64,
}

impl FaultMonitor {
    /// A monitor with `config` for a sensor of `full_scale_dps` (none: only readings beyond
    /// [`raig_core::PLAUSIBLE_RATE_DPS`] count as saturated).
    pub fn new(config: FaultConfig, full_scale_dps: Option<f64>) -> Self {
        let k = config.threshold_sigmas();
        Self {
            config,
            k,
            full_scale_dps,
            sigma_dps: Vec::new(),
            average_dps: Vec::new(),
            last_reading: Vec::new(),
            frozen_s: Vec::new(),
            consensus_at_change: Vec::new(),
            open: Vec::new(),
            open_count: 0,
            active: Vec::new(),
            saturated: Vec::new(),
            usable: Vec::new(),
            usable_count: 0,
            learn: Vec::new(),
            events: Vec::new(),
            scratch: Vec::new(),
            gain_sums: Vec::new(),
            gains: Vec::new(),
            gain_scale: 1.0,
            readings: Vec::new(),
            gain_matched: false,
            match_factors: Vec::new(),
            factors_stale: false,
            precisions: Vec::new(),
            precisions_scale: f64::NAN,
            previous_consensus_dps: f64::NAN,
            rate_envelope_dps: 0.0,
            acceleration_envelope_dps2: 0.0,
            spread_dps: 0.0,
            time_s: 0.0,
            started: false,
            constants_dt_s: f64::NAN,
            constants: (0.0, 0.0, 0.0),
            intervals: Vec::new(),
            unlisted: 0,
            excluded_frames: Vec::new(),
            saturated_frames: Vec::new(),
            frames: 0,
            frames_without_active: 0,
        }
    }

    /// A monitor that detects nothing: every gyro is used every frame (the paper's filters);
    /// filters built directly (not from a config) start with it.
    pub fn disabled() -> Self {
        Self::new(
            FaultConfig {
                enabled: false,
                ..FaultConfig::default()
            },
            None,
        )
    }

    /// Whether detection is on.
    pub fn enabled(&self) -> bool {
        self.config.enabled
    }

    /// The full scale in use, deg/s.
    pub fn full_scale_dps(&self) -> Option<f64> {
        self.full_scale_dps
    }

    /// Forget everything; size the buffers for `init`'s gyros and take their noise levels. A
    /// gyro without calibration variance starts out stuck.
    pub fn reset(&mut self, init: &InitialConditions) {
        let n = init.n_gyros();
        let typical = typical_noise_dps(&init.noise_std_dps);
        self.sigma_dps.clear();
        self.sigma_dps.extend(
            init.noise_std_dps
                .iter()
                .map(|s| if is_silent(*s, typical) { typical } else { *s }),
        );
        for v in [
            &mut self.average_dps,
            &mut self.last_reading,
            &mut self.frozen_s,
            &mut self.consensus_at_change,
            &mut self.readings,
        ] {
            v.clear();
            v.resize(n, 0.0);
        }
        self.scratch.clear();
        self.scratch.resize(n, 0);
        self.events.clear();
        self.events.resize(n, 0);
        self.last_reading.fill(f64::NAN);
        self.gain_sums.clear();
        self.gain_sums.resize(n, (0.0, 0.0));
        self.gains.clear();
        self.gains.resize(n, 1.0);
        self.gain_scale = 1.0;
        self.gain_matched = false;
        self.match_factors.clear();
        self.match_factors.resize(n, 1.0);
        self.factors_stale = false;
        self.precisions.clear();
        // Sized here: the first frame that teaches a gain fills it without allocating.
        self.precisions.reserve(n);
        self.precisions_scale = f64::NAN;
        self.open.clear();
        self.open.resize(n, None);
        for v in [
            &mut self.active,
            &mut self.saturated,
            &mut self.usable,
            &mut self.learn,
        ] {
            v.clear();
            v.resize(n, true);
        }
        self.saturated.fill(false);
        self.usable_count = n;
        self.intervals.clear();
        self.intervals.reserve(MAX_LISTED_INTERVALS);
        self.unlisted = 0;
        for v in [&mut self.excluded_frames, &mut self.saturated_frames] {
            v.clear();
            v.resize(n, 0);
        }
        self.frames = 0;
        self.frames_without_active = 0;
        self.time_s = 0.0;
        self.started = false;
        self.previous_consensus_dps = f64::NAN;
        self.rate_envelope_dps = 0.0;
        self.acceleration_envelope_dps2 = 0.0;
        self.spread_dps = 0.0;
        if self.config.enabled {
            for (i, s) in init.noise_std_dps.iter().enumerate() {
                if is_silent(*s, typical) {
                    self.open_fault(i, FaultKind::Stuck);
                }
            }
        }
        self.open_count = self.open.iter().filter(|o| o.is_some()).count();
    }

    fn open_fault(&mut self, gyro: usize, kind: FaultKind) {
        self.open[gyro] = Some(open_interval(
            &mut self.intervals,
            &mut self.unlisted,
            gyro,
            kind,
            self.time_s,
        ));
    }

    /// Decide which gyros this frame may use: `rates_dps` are the readings, `biases_dps` the
    /// filter's current bias estimates, `dt_s` the time since the previous frame.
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
                    f * (1.0 - self.config.saturation_margin)
                }),
        );
        let mut saturated = 0;
        if !self.config.enabled {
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
            // The filters as published: every gyro, every frame (saturation is only counted).
            self.active[..n].fill(true);
            self.usable[..n].fill(true);
            self.usable_count = n;
            let all: f64 = rates_dps
                .iter()
                .zip(biases_dps)
                .fold(0.0, |a, (z, b)| a + (z - b));
            return FaultStep {
                active: n,
                saturated,
                consensus_dps: f64::NAN,
                fallback_dps: all / n.max(1) as f64,
            };
        }
        // One pass: saturation, frozen readings (bit-identical to the previous frame) and the
        // consensus's candidates (neither saturated nor stuck), as ordering keys. Their sum is
        // only the median's first guess (the median is exact whatever the guess), so it is
        // summed in four lanes, without one long chain of dependent additions.
        let mut candidates = 0;
        let mut guess_sums = [0.0f64; 4];
        {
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
                let stuck = any_open
                    && frozen[i] > 0.0
                    && open[i].is_some_and(|o| o.kind == FaultKind::Stuck);
                let c = z - biases[i];
                let candidate = !(sat || stuck) && c.is_finite();
                // Written every time, kept (counted) only for a candidate: no branch.
                keys[candidates] = order_key(c.to_bits() as i64);
                candidates += usize::from(candidate);
                guess_sums[i % 4] += if candidate { c } else { 0.0 };
            }
        }
        let candidate_sum = (guess_sums[0] + guess_sums[1]) + (guess_sums[2] + guess_sums[3]);
        let stuck_time = self.config.stuck_time_s;
        let consensus = {
            let c = select_median(
                &mut self.scratch[..candidates],
                candidate_sum / candidates as f64,
            );
            if c.is_finite() {
                c
            } else {
                median(&mut self.scratch, rates_dps, biases_dps, |_| true)
            }
        };
        let m = self.usable_count.max(1) as f64;
        let (lambda, average_scale, decay) = self.rates_for(dt_s);
        let acceleration = if self.previous_consensus_dps.is_finite() && dt_s > 0.0 {
            (consensus - self.previous_consensus_dps).abs() / dt_s
        } else {
            0.0
        };
        self.previous_consensus_dps = consensus;
        self.rate_envelope_dps = consensus.abs().max(self.rate_envelope_dps * decay);
        self.acceleration_envelope_dps2 = acceleration.max(self.acceleration_envelope_dps2 * decay);
        let spread = self.config.scale_factor_tolerance * self.rate_envelope_dps
            + self.config.time_skew_s * self.acceleration_envelope_dps2;
        self.spread_dps = spread;
        let residual_scale = (1.0 + std::f64::consts::FRAC_PI_2 / m).sqrt();
        // Disjoint borrows of the per-gyro state, each sliced to n: no reloads, no index checks.
        let (k, time_s) = (self.k, self.time_s);
        let (jump_min, recover_time) = (self.config.jump_min_dps, self.config.recover_time_s);
        let rates = &rates_dps[..n];
        let biases = &biases_dps[..n];
        let sigma = &self.sigma_dps[..n];
        let saturated_now = &self.saturated[..n];
        let frozen = &self.frozen_s[..n];
        let average = &mut self.average_dps[..n];
        let at_change = &mut self.consensus_at_change[..n];
        let events = &mut self.events[..n];
        let mut any_event = 0u8;
        // The arithmetic of the tests, without branches (it vectorises): each gyro's jump
        // average and residual test, and what about it needs the state machine below
        // (`RESIDUAL_FAULT`; `HELD`: a saturated or repeated reading).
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
        let events = &self.events[..n];
        let at_change = &self.consensus_at_change[..n];
        let open = &mut self.open[..n];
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
            (active_count, usable_count) = (n, n);
        } else {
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
                let residual_fault = events[i] & RESIDUAL_FAULT != 0;
                // Stuck: the reading repeated exactly while the consensus moved more than a
                // healthy gyro's change could miss it by (the difference of two residuals,
                // standard deviation `sqrt(2) s`, beyond `k` of them): a frozen or clipped
                // reading is out from its second frame.
                let stuck = frozen[i] > 0.0
                    && (consensus - at_change[i]).abs() > k * s * std::f64::consts::SQRT_2;
                let stuck = stuck
                    || (frozen[i] > 0.0 && open[i].is_some_and(|o| o.kind == FaultKind::Stuck));
                // A reading unchanged for `stuck_time` carries nothing new: it teaches no bias,
                // and a gyro out for any fault is not readmitted while its reading stays frozen
                // (at rest the stuck test cannot tell a frozen reading from a still platform,
                // and a bias learnt from it is the frozen value's error once the gyro moves).
                let frozen_long = frozen[i] >= stuck_time;
                match open[i] {
                    None => {
                        if stuck {
                            open[i] = Some(open_interval(
                                intervals,
                                unlisted,
                                i,
                                FaultKind::Stuck,
                                time_s,
                            ));
                        } else if residual_fault {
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
                active[i] = !excluded && !saturated_now[i];
                usable[i] = !saturated_now[i]
                    && !frozen_long
                    && !open[i].is_some_and(|o| o.kind == FaultKind::Stuck);
                if excluded {
                    excluded_frames[i] += 1;
                }
                active_count += usize::from(active[i]);
                usable_count += usize::from(usable[i]);
                open_count += usize::from(excluded);
            }
        }
        self.open_count = open_count;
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
            saturated,
            consensus_dps: consensus,
            fallback_dps,
        };
        self.match_gains(rates_dps, biases_dps, consensus, residual_scale);
        step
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

    /// Gyros used by the last check.
    pub fn active(&self) -> &[bool] {
        &self.active
    }

    /// Gyros at full scale in the last check.
    pub fn saturated(&self) -> &[bool] {
        &self.saturated
    }

    /// Gyros whose bias may be learnt from the last frame: neither saturated nor stuck (a gyro
    /// excluded for its residual keeps learning its bias against the others' estimate, which
    /// is how it recovers from a bias jump).
    pub fn learnable(&self) -> &[bool] {
        &self.usable
    }

    /// The gyros whose bias may be learnt from the last frame at the estimated rate
    /// `rate_dps`: the active ones, and the ones excluded for their residual (a bias jump
    /// recovers by learning the new bias against the others' estimate) only while the
    /// disagreement the motion allows (`scale_factor_tolerance * |rate| + time_skew_s *
    /// |d rate / dt|`) stays within the test's threshold (beyond it `b = z - rate` would absorb
    /// scale-factor and timing error). Never a saturated or stuck gyro.
    pub fn learnable_at(&mut self, rate_dps: f64) -> &[bool] {
        if !self.config.enabled {
            return &self.usable;
        }
        let spread = self
            .spread_dps
            .max(self.config.scale_factor_tolerance * rate_dps.abs());
        let k = self.k;
        for ((((learn, usable), active), sigma), frozen) in self
            .learn
            .iter_mut()
            .zip(&self.usable)
            .zip(&self.active)
            .zip(&self.sigma_dps)
            .zip(&self.frozen_s)
        {
            // An excluded gyro whose reading repeats exactly may have just frozen (it is
            // flagged stuck only after `stuck_time_s`): a bias learnt from it would be wrong.
            *learn = *usable && (*active || (spread <= k * sigma && *frozen == 0.0));
        }
        &self.learn
    }

    /// Per-gyro noise levels the tests use (the calibration's, a zero one replaced by the
    /// median of the others), deg/s.
    pub fn sigma_dps(&self) -> &[f64] {
        &self.sigma_dps
    }

    /// The threshold in standard deviations of the residual tests.
    pub fn threshold_sigmas(&self) -> f64 {
        self.k
    }
}

/// Whether a reading is at the full scale (`None`: no saturation test); NaN compares false, so a
/// non-finite reading counts as saturated.
#[inline(always)]
/// The median of the gyros' positive calibration noise, deg/s (1 when none is positive).
fn typical_noise_dps(noise_std_dps: &[f64]) -> f64 {
    let mut positive: Vec<f64> = noise_std_dps
        .iter()
        .copied()
        .filter(|s| s.is_finite() && *s > 0.0)
        .collect();
    positive.sort_by(f64::total_cmp);
    positive.get(positive.len() / 2).copied().unwrap_or(1.0)
}

/// Whether a gyro of calibration noise `s` is silent (constant, or a thousand times quieter
/// than the `typical` gyro): stuck from the start.
fn is_silent(s: f64, typical: f64) -> bool {
    !(s.is_finite() && s > 1e-3 * typical)
}

/// The gyros that are silent over the calibration (a constant reading): what every filter
/// excludes from the start, whether fault handling is on or off for the rest of the run.
pub fn silent_gyros(noise_std_dps: &[f64]) -> Vec<bool> {
    let typical = typical_noise_dps(noise_std_dps);
    noise_std_dps
        .iter()
        .map(|s| is_silent(*s, typical))
        .collect()
}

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

#[cfg(test)]
mod tests {
    use super::gains::MATCHED_GAIN_MIN;
    use super::*;

    fn init(sigmas: &[f64]) -> InitialConditions {
        InitialConditions {
            biases_dps: vec![0.0; sigmas.len()],
            noise_std_dps: sigmas.to_vec(),
            sample_period_s: 0.01,
            residuals_dps: Vec::new(),
        }
    }

    #[test]
    fn threshold_matches_the_false_alarm_rate() {
        let c = FaultConfig::default();
        // Phi^-1(1 - 5e-7) = 4.8916...
        assert!((c.threshold_sigmas() - 4.8916).abs() < 1e-3);
    }

    #[test]
    fn a_zero_variance_gyro_is_stuck_from_the_start() {
        let mut m = FaultMonitor::new(FaultConfig::default(), None);
        m.reset(&init(&[0.1, 0.0, 0.1]));
        m.check(&[0.0, 0.0, 0.0], &[0.0; 3], 0.01);
        assert_eq!(m.active(), &[true, false, true]);
        assert_eq!(m.intervals()[0].gyro, 1);
        assert_eq!(m.intervals()[0].kind, FaultKind::Stuck);
    }

    #[test]
    fn the_fallback_rate_is_computed_only_for_a_frame_without_an_active_gyro() {
        let mut m = FaultMonitor::new(FaultConfig::default(), Some(2000.0));
        m.reset(&init(&[0.1; 3]));
        let biases = [1.0, -2.0, 0.5];
        // Gyros in use: no fallback (NaN), the consensus is their median.
        let step = m.check(&[11.0, 8.0, 10.5], &biases, 0.01);
        assert_eq!(step.active, 3);
        assert!(step.fallback_dps.is_nan());
        assert_eq!(step.consensus_dps, 10.0);
        // Every gyro saturated: none usable, the fallback is the mean of all the bias-corrected
        // readings, summed in gyro order.
        let z = [2001.0, -2000.0, 1999.5];
        let step = m.check(&z, &biases, 0.01);
        assert_eq!((step.active, step.saturated), (0, 3));
        let all = ((z[0] - biases[0]) + (z[1] - biases[1])) + (z[2] - biases[2]);
        assert_eq!(step.fallback_dps, all / 3.0);
    }

    #[test]
    fn saturation_uses_the_margin() {
        let mut m = FaultMonitor::new(FaultConfig::default(), Some(2000.0));
        m.reset(&init(&[0.1, 0.1]));
        m.check(&[1998.0, 1970.0], &[0.0; 2], 0.01);
        assert_eq!(m.saturated(), &[true, false]);
        assert_eq!(m.learnable(), &[false, true]);
    }

    #[test]
    fn gain_matching_keeps_the_whole_arrays_gain_while_a_gyro_is_out() {
        let gains = [1.0, 1.01, 0.99, 1.008];
        let mean_gain = gains.iter().sum::<f64>() / 4.0;
        let mut m = FaultMonitor::new(FaultConfig::default(), None);
        m.reset(&init(&[0.01; 4]));
        let biases = [0.0; 4];
        // Noise-free readings of a ramp from 5 to 50 deg/s: every frame teaches the gains.
        for k in 0..300 {
            let rate = 5.0 + 0.15 * k as f64;
            let z: Vec<f64> = gains.iter().map(|g| g * rate).collect();
            m.check(&z, &biases, 0.01);
            assert_eq!(m.readings(&z), &z[..], "all gyros in: the raw readings");
        }
        // Gyro 3 reads wild: it is out, and the others stand in for the whole array's gain.
        let rate = 50.0;
        let mut z: Vec<f64> = gains.iter().map(|g| g * rate).collect();
        z[3] += 100.0;
        m.check(&z, &biases, 0.01);
        assert_eq!(m.active(), &[true, true, true, false]);
        let readings = m.readings(&z);
        let matched = (readings[0] + readings[1] + readings[2]) / 3.0;
        let raw = (z[0] + z[1] + z[2]) / 3.0;
        assert!(
            (matched / rate - mean_gain).abs() < 1e-5,
            "matched gain {} against the array's {mean_gain}",
            matched / rate
        );
        assert!(
            (raw / rate - mean_gain).abs() > 1e-3,
            "the raw mean differs"
        );
        // Switched off: the raw readings.
        let mut off = matching_off(&[0.01; 4]);
        off.check(&z, &biases, 0.01);
        assert_eq!(off.readings(&z), &z[..]);
    }

    /// A monitor with gain matching off, reset for gyros of these noise levels.
    fn matching_off(sigmas: &[f64]) -> FaultMonitor {
        let mut off = FaultMonitor::new(
            FaultConfig {
                gain_matching: false,
                ..FaultConfig::default()
            },
            None,
        );
        off.reset(&init(sigmas));
        off
    }

    #[test]
    fn whole_array_readings_give_every_gyro_the_arrays_mean_gain_on_every_frame() {
        let gains = [1.0, 1.01, 0.99, 1.008];
        let mean_gain = gains.iter().sum::<f64>() / 4.0;
        let mut m = FaultMonitor::new(FaultConfig::default(), None);
        m.reset(&init(&[0.01; 4]));
        let mut out = Vec::new();
        // Before the array moves no gain is known: the readings as they are.
        m.check(&[0.001, -0.002, 0.0, 0.003], &[0.0; 4], 0.01);
        m.whole_array_readings(&[0.001, -0.002, 0.0, 0.003], &mut out);
        assert_eq!(out, [0.001, -0.002, 0.0, 0.003]);
        for k in 0..300 {
            let rate = 5.0 + 0.15 * k as f64;
            let z: Vec<f64> = gains.iter().map(|g| g * rate).collect();
            m.check(&z, &[0.0; 4], 0.01);
        }
        // Every gyro in use, none left out: each reading still rescaled, to within the gain
        // estimates' error (the prior pulls them a little towards 1).
        let rate = 50.0;
        let z: Vec<f64> = gains.iter().map(|g| g * rate).collect();
        m.check(&z, &[0.0; 4], 0.01);
        assert_eq!(m.active(), &[true; 4]);
        assert_eq!(
            m.readings(&z),
            &z[..],
            "the other filters read the raw readings"
        );
        m.whole_array_readings(&z, &mut out);
        for (i, r) in out.iter().enumerate() {
            assert!(
                (r / rate - mean_gain).abs() < 2e-4,
                "gyro {i}: matched gain {} against the array's {mean_gain}",
                r / rate
            );
        }
        // Off: the raw readings.
        let mut off = matching_off(&[0.01; 4]);
        off.check(&z, &[0.0; 4], 0.01);
        off.whole_array_readings(&z, &mut out);
        assert_eq!(out, z);
    }

    #[test]
    fn a_gain_beyond_a_factor_of_two_is_not_divided_by() {
        let mut m = FaultMonitor::new(
            FaultConfig {
                // A weak prior, so that the regression can follow a wild gyro.
                scale_factor_tolerance: 10.0,
                ..FaultConfig::default()
            },
            None,
        );
        m.reset(&init(&[0.01; 3]));
        for k in 0..300 {
            let rate = 5.0 + 0.15 * k as f64;
            m.check(&[rate, rate, 1e-3 * rate], &[0.0; 3], 0.01);
        }
        assert!(m.gain(2) < MATCHED_GAIN_MIN, "gain {}", m.gain(2));
        let z = [50.0, 50.0, 0.05];
        m.check(&z, &[0.0; 3], 0.01);
        let mut out = Vec::new();
        m.whole_array_readings(&z, &mut out);
        assert_eq!(out[2], z[2], "the wild gyro's reading is left as it is");
        assert!((out[0] - 50.0).abs() < 1e-6 && (out[1] - 50.0).abs() < 1e-6);
    }

    #[test]
    fn a_repeated_reading_teaches_no_bias_and_a_frozen_one_is_stuck_at_once() {
        let mut m = FaultMonitor::new(FaultConfig::default(), None);
        m.reset(&init(&[0.05; 5]));
        let biases = [0.0; 5];
        let still = |k: usize| -> Vec<f64> {
            (0..5)
                .map(|i| 0.01 * (((k * 7 + i * 3) % 5) as f64 - 2.0))
                .collect()
        };
        for k in 0..50 {
            m.check(&still(k), &biases, 0.01);
        }
        // Gyro 0 jumps by 1 deg/s and then repeats that reading on a still platform: out for
        // its residual, and while its reading repeats it teaches no bias.
        let mut z = still(50);
        z[0] = 1.0;
        m.check(&z, &biases, 0.01);
        assert!(!m.active()[0]);
        for k in 51..60 {
            let mut z = still(k);
            z[0] = 1.0;
            m.check(&z, &biases, 0.01);
            assert!(!m.learnable_at(0.0)[0], "frame {k}: a repeated reading");
        }
        let z = still(60);
        m.check(&z, &biases, 0.01);
        assert!(m.learnable_at(0.0)[0], "a changing reading may teach again");
        // A reading that stops changing while the platform starts to turn is stuck from the
        // frame the others have moved beyond the noise, not after `stuck_time_s`.
        let mut fresh = FaultMonitor::new(FaultConfig::default(), None);
        fresh.reset(&init(&[0.05; 5]));
        for k in 0..50 {
            fresh.check(&still(k), &biases, 0.01);
        }
        let frozen = still(49)[1];
        for k in 0..5 {
            let mut z: Vec<f64> = still(50 + k).iter().map(|v| v + 0.5 * k as f64).collect();
            z[1] = frozen;
            fresh.check(&z, &biases, 0.01);
        }
        let interval = fresh.intervals()[0];
        assert_eq!((interval.gyro, interval.kind), (1, FaultKind::Stuck));
        assert!(interval.start_s < 0.5 + 0.04, "{}", interval.start_s);
    }

    #[test]
    fn validation_names_the_key() {
        let c = FaultConfig {
            false_alarm: 0.7,
            ..FaultConfig::default()
        };
        assert!(
            c.validate()
                .unwrap_err()
                .to_string()
                .contains("false_alarm")
        );
    }

    /// The median by sorting: the definition [`median`] must match bit for bit.
    fn sorted_median(values: &[f64]) -> f64 {
        let mut v = values.to_vec();
        v.sort_by(f64::total_cmp);
        let m = v.len();
        if m % 2 == 1 {
            v[m / 2]
        } else {
            0.5 * (v[m / 2 - 1] + v[m / 2])
        }
    }

    proptest::proptest! {
        /// The selection median equals the sorted median bit for bit, for odd and even counts,
        /// on readings from a few levels (ties) plus jitter.
        #[test]
        fn median_is_the_sorted_median(
            levels in proptest::collection::vec((-4i32..=4, 0u8..3), 1..90),
        ) {
            let values: Vec<f64> = levels
                .iter()
                .map(|(l, j)| *l as f64 * 0.25 + *j as f64 * 1e-3)
                .collect();
            let zeros = vec![0.0; values.len()];
            let mut scratch = vec![0; values.len()];
            let got = median(&mut scratch, &values, &zeros, |_| true);
            proptest::prop_assert_eq!(got.to_bits(), sorted_median(&values).to_bits());
        }

        /// The guided selection equals the sorted median bit for bit whatever its guess: far
        /// off (the selection runs) or within a level or so of the median, above or below it
        /// (the buffer passes, from either side), on many ties.
        #[test]
        fn guided_median_is_the_sorted_median_for_any_guess(
            levels in proptest::collection::vec((-40i32..=40, 0u8..3), 1..120),
            far in -12.0f64..12.0,
            near in -0.6f64..0.6,
        ) {
            let values: Vec<f64> = levels
                .iter()
                .map(|(l, j)| *l as f64 * 0.25 + *j as f64 * 1e-3)
                .collect();
            let expected = sorted_median(&values).to_bits();
            for guess in [far, f64::from_bits(expected) + near, f64::NAN] {
                let mut keys: Vec<i64> =
                    values.iter().map(|v| order_key(v.to_bits() as i64)).collect();
                proptest::prop_assert_eq!(select_median(&mut keys, guess).to_bits(), expected);
            }
        }
    }
}
