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
mod detectors;
mod gains;
mod intervals;
mod median;
mod screen;

use raig_core::InitialConditions;

pub use config::FaultConfig;
use intervals::open_interval;
pub use intervals::{FaultInterval, FaultKind, MAX_LISTED_INTERVALS};
pub use screen::{Matching, Screened};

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
    /// When each gyro last failed a residual test alone (a transient: that frame left out,
    /// no interval), s; `-inf` before any.
    last_strike_s: Vec<f64>,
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
    /// Which readings [`FaultMonitor::screen`] hands the estimate, and the buffer of the
    /// whole-array matched ones.
    matching: Matching,
    matched_dps: Vec<f64>,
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
            last_strike_s: Vec::new(),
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
            matching: Matching::default(),
            matched_dps: Vec::new(),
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
        self.sigma_dps
            .extend(tested_noise_dps(&init.noise_std_dps, typical));
        for v in [
            &mut self.average_dps,
            &mut self.last_reading,
            &mut self.frozen_s,
            &mut self.last_strike_s,
            &mut self.consensus_at_change,
            &mut self.readings,
        ] {
            v.clear();
            v.resize(n, 0.0);
        }
        self.last_strike_s.fill(f64::NEG_INFINITY);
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
        self.matched_dps.clear();
        self.matched_dps.reserve(n);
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
        screen::Learning {
            enabled: self.config.enabled,
            spread_dps: self.spread_dps,
            scale_factor_tolerance: self.config.scale_factor_tolerance,
            k: self.k,
            usable: &self.usable,
            active: &self.active,
            sigma_dps: &self.sigma_dps,
            frozen_s: &self.frozen_s,
            learn: &mut self.learn,
        }
        .fill(rate_dps);
        if self.config.enabled {
            &self.learn
        } else {
            &self.usable
        }
    }

    /// Per-gyro noise levels the tests use (the calibration's, a zero one replaced by the
    /// median of the others), deg/s.
    pub fn sigma_dps(&self) -> &[f64] {
        &self.sigma_dps
    }

    /// The noise levels a filter should model for gyros of calibration noise
    /// `noise_std_dps`, deg/s: with detection on, the ones the tests use ([`sigma_dps`],
    /// a silent gyro's replaced by the median of the others) when any gyro has noise; the
    /// calibration's otherwise. (The Kalman filter's `R`; it needs them before a reset.)
    ///
    /// [`sigma_dps`]: FaultMonitor::sigma_dps
    pub fn modelled_noise_dps(&self, noise_std_dps: &[f64]) -> Vec<f64> {
        if self.config.enabled && noise_std_dps.iter().any(|s| s.is_finite() && *s > 0.0) {
            tested_noise_dps(noise_std_dps, typical_noise_dps(noise_std_dps)).collect()
        } else {
            noise_std_dps.to_vec()
        }
    }

    /// The threshold in standard deviations of the residual tests.
    pub fn threshold_sigmas(&self) -> f64 {
        self.k
    }
}

/// The noise levels the tests use: the calibration's, a silent gyro's replaced by `typical`.
fn tested_noise_dps(noise_std_dps: &[f64], typical: f64) -> impl Iterator<Item = f64> + '_ {
    noise_std_dps
        .iter()
        .map(move |s| if is_silent(*s, typical) { typical } else { *s })
}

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

#[cfg(test)]
mod tests;
