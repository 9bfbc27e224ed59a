//! The fault monitor's settings: the `faults` table of every filter config, validated on
//! load (errors name the key), and the residual test's threshold it implies.

use raig_core::ConfigError;
use raig_core::config::{require_non_negative, require_positive};
use serde::{Deserialize, Serialize};
use statrs::distribution::{ContinuousCDF, Normal};

/// Fault handling settings (TOML: the `faults` table of every filter config).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FaultConfig {
    /// Whether faults are detected and excluded (false: every gyro is used every frame, the
    /// paper's filters as published).
    pub enabled: bool,
    /// Probability per frame that a healthy gyro fails a residual test.
    pub false_alarm: f64,
    /// Averaging time of the bias-jump test, s.
    pub jump_time_s: f64,
    /// Smallest averaged residual that counts as a bias jump, deg/s.
    pub jump_min_dps: f64,
    /// Relative disagreement allowed between gyros at rate (scale factor and misalignment).
    pub scale_factor_tolerance: f64,
    /// Sampling-time difference allowed between gyros, s: at angular acceleration `a` their
    /// readings may differ by `a * time_skew_s`.
    pub time_skew_s: f64,
    /// How long the tolerances remember the motion, s: the rate and acceleration they scale
    /// are envelopes decaying with this time constant, since a filter's bias estimates lag
    /// the motion (the RAIG filter's implicit biases are smoothed over seconds) and keep part
    /// of the gyros' disagreement for about as long.
    pub motion_memory_s: f64,
    /// A reading frozen this long while the others move means a stuck gyro, s.
    pub stuck_time_s: f64,
    /// A faulty gyro passes every test this long before it is readmitted, s.
    pub recover_time_s: f64,
    /// A reading within this fraction of the full scale counts as saturated (a 16-bit
    /// converter's last code lies just below its nominal range: 32767 / 16.4 = 1998 deg/s).
    pub saturation_margin: f64,
    /// Whether frames with excluded gyros rescale the others to the array's mean gain (each
    /// gyro's gain relative to the consensus is estimated from the frames it was used in):
    /// without it a gyro excluded only on some legs of a motion changes the array's scale
    /// factor on those legs, and back-and-forth turns no longer cancel. The mean, OLC,
    /// zero-rate-gated and Kalman filters rescale the frames that leave a gyro out
    /// ([`FaultMonitor::readings`]). The RAIG filter, whose implicit biases follow its own
    /// estimate, reads every frame rescaled and learns its biases from those readings
    /// ([`FaultMonitor::whole_array_readings`]): its biases then hold offsets, not gain
    /// disagreements (rescaling only the frames with a gyro out, with biases learnt from the
    /// raw readings, made faulted runs about 3x worse: `tests/faults_sim.rs` at n = 10).
    pub gain_matching: bool,
}

impl Default for FaultConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            false_alarm: 1e-6,
            jump_time_s: 1.0,
            jump_min_dps: 0.05,
            scale_factor_tolerance: 0.03,
            time_skew_s: 0.002,
            motion_memory_s: 10.0,
            stuck_time_s: 0.1,
            recover_time_s: 1.0,
            saturation_margin: 0.01,
            gain_matching: true,
        }
    }
}

impl FaultConfig {
    /// The rate at and beyond which a reading of gyros of full scale `full_scale_dps` counts
    /// as saturated: the full scale less `saturation_margin` of it, deg/s.
    pub fn saturation_limit_dps(&self, full_scale_dps: f64) -> f64 {
        full_scale_dps * (1.0 - self.saturation_margin)
    }

    /// Every value usable; errors name the key (relative to the `faults` table).
    pub fn validate(&self) -> Result<(), ConfigError> {
        if !(self.false_alarm > 0.0 && self.false_alarm < 0.5) {
            return Err(ConfigError::invalid(
                "false_alarm",
                "a probability in (0, 0.5)",
                self.false_alarm,
            ));
        }
        require_positive("jump_time_s", self.jump_time_s, "s")?;
        require_non_negative("jump_min_dps", self.jump_min_dps, "deg/s")?;
        require_non_negative("scale_factor_tolerance", self.scale_factor_tolerance, "")?;
        require_non_negative("time_skew_s", self.time_skew_s, "s")?;
        require_non_negative("motion_memory_s", self.motion_memory_s, "s")?;
        require_positive("stuck_time_s", self.stuck_time_s, "s")?;
        require_non_negative("recover_time_s", self.recover_time_s, "s")?;
        if !(0.0..0.5).contains(&self.saturation_margin) {
            return Err(ConfigError::invalid(
                "saturation_margin",
                "a fraction in [0, 0.5)",
                self.saturation_margin,
            ));
        }
        Ok(())
    }

    /// The normal quantile a healthy gyro exceeds with probability `false_alarm` (two-sided).
    pub fn threshold_sigmas(&self) -> f64 {
        let normal = Normal::standard();
        normal.inverse_cdf(1.0 - 0.5 * self.false_alarm)
    }
}
