//! One frame screened for a filter: the readings its estimate should use, the gyros it may
//! use, their noise levels and which biases it may learn ([`FaultMonitor::screen`]). With
//! detection off the screen passes every gyro and every reading as it is.

use super::{FaultMonitor, FaultStep};

/// Which readings an estimate uses (set once by the filter, [`FaultMonitor::with_matching`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Matching {
    /// The readings as they are, except on frames that leave a gyro out, which rescale the
    /// used gyros to the array's mean gain ([`FaultMonitor::readings`]): filters whose
    /// biases are fixed or learnt at rest.
    #[default]
    WhileExcluding,
    /// Every frame rescaled to the array's mean gain
    /// ([`FaultMonitor::whole_array_readings`]): a filter whose biases follow its own
    /// estimate (the RAIG filter), so that they hold offsets, not gain disagreements.
    EveryFrame,
}

/// What the monitor decided for one frame, with what a filter needs to act on it.
#[derive(Debug)]
pub struct Screened<'a> {
    /// The counts and rates of the decision.
    pub step: FaultStep,
    /// The readings the estimate uses, deg/s (gain-matched as the monitor's [`Matching`]
    /// says; the frame's own with detection off). Bias updates use them too only under
    /// [`Matching::EveryFrame`].
    pub readings_dps: &'a [f64],
    /// The gyros used this frame.
    pub active: &'a [bool],
    /// Per-gyro noise levels the tests use, deg/s ([`FaultMonitor::sigma_dps`]).
    pub sigma_dps: &'a [f64],
    learning: Learning<'a>,
}

/// What decides, once the estimate is known, whose bias may be learnt.
#[derive(Debug)]
pub(super) struct Learning<'a> {
    pub(super) enabled: bool,
    pub(super) spread_dps: f64,
    pub(super) scale_factor_tolerance: f64,
    pub(super) k: f64,
    pub(super) usable: &'a [bool],
    pub(super) active: &'a [bool],
    pub(super) sigma_dps: &'a [f64],
    pub(super) frozen_s: &'a [f64],
    pub(super) learn: &'a mut [bool],
}

impl Learning<'_> {
    /// Mark the gyros whose bias may be learnt at the estimated rate `rate_dps` (see
    /// [`FaultMonitor::learnable_at`]); with detection off, every usable one is and nothing
    /// is written.
    pub(super) fn fill(&mut self, rate_dps: f64) {
        if !self.enabled {
            return;
        }
        let spread = self
            .spread_dps
            .max(self.scale_factor_tolerance * rate_dps.abs());
        let k = self.k;
        for ((((learn, usable), active), sigma), frozen) in self
            .learn
            .iter_mut()
            .zip(self.usable)
            .zip(self.active)
            .zip(self.sigma_dps)
            .zip(self.frozen_s)
        {
            // An excluded gyro whose reading repeats exactly may have just frozen (it is
            // flagged stuck only after `stuck_time_s`): a bias learnt from it would be wrong.
            *learn = *usable && (*active || (spread <= k * sigma && *frozen == 0.0));
        }
    }

    /// What the last [`Learning::fill`] marked.
    fn learnable(&self) -> &[bool] {
        if self.enabled {
            self.learn
        } else {
            self.usable
        }
    }
}

impl<'a> Screened<'a> {
    pub(super) fn new(
        step: FaultStep,
        readings_dps: &'a [f64],
        sigma_dps: &'a [f64],
        learning: Learning<'a>,
    ) -> Self {
        Self {
            step,
            readings_dps,
            active: learning.active,
            sigma_dps,
            learning,
        }
    }

    /// How many gyros are used this frame (0 only when every gyro is saturated or stuck).
    pub fn active_count(&self) -> usize {
        self.step.active
    }

    /// The gyros whose bias may be learnt from this frame at the estimated rate `rate_dps`
    /// (see [`FaultMonitor::learnable_at`]; every gyro with detection off).
    pub fn learnable_at(&mut self, rate_dps: f64) -> &[bool] {
        self.learning.fill(rate_dps);
        self.learning.learnable()
    }

    /// The mean of the used gyros' readings less `biases_dps`, deg/s (summed in gyro order
    /// from `-0.0`, the additive identity); when no gyro is used, the monitor's fallback rate
    /// (0 when it has none).
    pub fn mean_dps(&self, biases_dps: &[f64]) -> f64 {
        let (mut sum, mut m) = (-0.0f64, 0usize);
        for ((z, b), on) in self.readings_dps.iter().zip(biases_dps).zip(self.active) {
            if *on {
                sum += z - b;
                m += 1;
            }
        }
        if m > 0 {
            sum / m as f64
        } else if self.step.fallback_dps.is_finite() {
            self.step.fallback_dps
        } else {
            0.0
        }
    }

    /// [`Screened::mean_dps`] and its white-noise standard deviation, deg/s: `every_gyro_std_dps`
    /// (the calibration's, which the caller computed once) while every gyro is used,
    /// `sqrt(sum sigma_i^2) / m` over the `m` used ones otherwise, and the largest sigma when
    /// none is.
    pub fn mean_and_std(&self, biases_dps: &[f64], every_gyro_std_dps: f64) -> (f64, f64) {
        let rate = self.mean_dps(biases_dps);
        let m = self.step.active;
        if m == self.active.len() {
            return (rate, every_gyro_std_dps);
        }
        if m == 0 {
            return (rate, self.sigma_dps.iter().copied().fold(0.0, f64::max));
        }
        let mut var = 0.0f64;
        for (s, on) in self.sigma_dps.iter().zip(self.active) {
            if *on {
                var += s.powi(2);
            }
        }
        (rate, var.sqrt() / m as f64)
    }
}

impl Screened<'_> {
    /// The used gyros' combined noise, `1 / sqrt(sum 1 / sigma_i^2)`, deg/s (what the
    /// inverse-variance weighted mean would have); none when no gyro is used.
    pub fn combined_std_dps(&self) -> Option<f64> {
        if self.step.active == 0 {
            return None;
        }
        let mut inverse_variance = 0.0f64;
        for (on, s) in self.active.iter().zip(self.sigma_dps) {
            if *on {
                inverse_variance += 1.0 / (s * s);
            }
        }
        Some((1.0 / inverse_variance).sqrt())
    }
}

impl FaultMonitor {
    /// The readings an estimate uses from now on (the RAIG filter sets
    /// [`Matching::EveryFrame`]).
    pub fn with_matching(mut self, matching: Matching) -> Self {
        self.matching = matching;
        self
    }

    /// Screen one frame: [`FaultMonitor::check`] it, and hand the filter the readings to
    /// use, the gyros used, their noise levels and the bias learning to follow. The one call
    /// every filter makes per frame; with detection off every gyro and reading passes.
    pub fn screen<'a>(
        &'a mut self,
        rates_dps: &'a [f64],
        biases_dps: &[f64],
        dt_s: f64,
    ) -> Screened<'a> {
        let step = self.check(rates_dps, biases_dps, dt_s);
        let n = rates_dps.len();
        if self.matching == Matching::EveryFrame {
            let mut matched = std::mem::take(&mut self.matched_dps);
            self.whole_array_readings(rates_dps, &mut matched);
            self.matched_dps = matched;
        }
        let readings_dps: &'a [f64] = match self.matching {
            Matching::EveryFrame => &self.matched_dps[..n],
            Matching::WhileExcluding if self.gain_matched => &self.readings[..n],
            Matching::WhileExcluding => rates_dps,
        };
        let learning = Learning {
            enabled: self.config.enabled,
            spread_dps: self.spread_dps,
            scale_factor_tolerance: self.config.scale_factor_tolerance,
            k: self.k,
            usable: &self.usable[..n],
            active: &self.active[..n],
            sigma_dps: &self.sigma_dps[..n],
            frozen_s: &self.frozen_s[..n],
            learn: &mut self.learn[..n],
        };
        Screened::new(step, readings_dps, &self.sigma_dps[..n], learning)
    }
}
