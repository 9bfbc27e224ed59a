//! The `6d` attitude filter's TOML (`type = "6d"`): its parameters, each with its unit and its
//! source, validated on load.

use raig_core::ConfigError;
use raig_core::config::{AttitudeConfig, require_positive};
use serde::{Deserialize, Serialize};

use super::{SixD, SixDCoefficients};

/// The `6d` filter's parameters. The defaults are the published ones of VQF (Laidig and
/// Seel, 2023: `tauAcc`, `restThGyr`, `restThAcc`, `restMinT`, `restFilterTau`,
/// `biasForgettingTime`) and, for the recovery after clipped rates, Fusion's initial gain;
/// none is tuned on any recording here.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SixDConfig {
    /// Time constant of the specific force's low-pass in the inertial frame, s: how fast the
    /// tilt follows gravity (shorter: less gyro drift, more of the platform's accelerations).
    pub tau_acc_s: f64,
    /// Learn the horizontal residual bias from gravity in motion.
    pub motion_bias: bool,
    /// Time constant of that learning, s.
    pub motion_bias_tau_s: f64,
    /// Time constant of the residual bias's pull to the low-passed rates at rest, s.
    pub rest_bias_tau_s: f64,
    /// At rest the low-passed rates are below this, deg/s.
    pub rest_gyro_dps: f64,
    /// At rest the specific force stays within this of its low-passed value, m/s^2.
    pub rest_accel_mps2: f64,
    /// Stillness must last this long to be a rest, s.
    pub rest_min_s: f64,
    /// Time constant of the rest detector's low-pass, s.
    pub rest_filter_tau_s: f64,
    /// After rates clipped at full scale: time constant of the specific force's (first-order)
    /// low-pass while the tilt is re-acquired, s. The default 0.1 s is Fusion's initial gain
    /// (10 per second), which Fusion restarts when a gyro reaches its range.
    pub recovery_tau_acc_s: f64,
    /// The re-acquisition ends at the next rest, or this long after the last clipped frame
    /// without one, s (a platform that never rests, in flight, returns to `tau_acc_s`).
    pub recovery_max_s: f64,
}

impl Default for SixDConfig {
    fn default() -> Self {
        Self {
            tau_acc_s: 3.0,
            motion_bias: true,
            motion_bias_tau_s: 100.0,
            rest_bias_tau_s: 3.0,
            rest_gyro_dps: 2.0,
            rest_accel_mps2: 0.5,
            rest_min_s: 1.5,
            rest_filter_tau_s: 0.5,
            recovery_tau_acc_s: 0.1,
            recovery_max_s: 10.0,
        }
    }
}

#[typetag::serde(name = "6d")]
impl AttitudeConfig for SixDConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        require_positive("tau_acc_s", self.tau_acc_s, "s")?;
        require_positive("motion_bias_tau_s", self.motion_bias_tau_s, "s")?;
        require_positive("rest_bias_tau_s", self.rest_bias_tau_s, "s")?;
        require_positive("rest_gyro_dps", self.rest_gyro_dps, "deg/s")?;
        require_positive("rest_accel_mps2", self.rest_accel_mps2, "m/s^2")?;
        require_positive("rest_min_s", self.rest_min_s, "s")?;
        require_positive("rest_filter_tau_s", self.rest_filter_tau_s, "s")?;
        require_positive("recovery_tau_acc_s", self.recovery_tau_acc_s, "s")?;
        require_positive("recovery_max_s", self.recovery_max_s, "s")?;
        Ok(())
    }

    fn build(
        &self,
        sample_period_s: f64,
    ) -> Result<Box<dyn raig_core::AttitudeFilter>, ConfigError> {
        self.validate()?;
        require_positive("sample_period_s", sample_period_s, "s")?;
        // The bilinear transform needs the cut-off below Nyquist: tau above
        // sqrt(2) period / pi.
        for (key, tau) in [
            ("tau_acc_s", self.tau_acc_s),
            ("rest_filter_tau_s", self.rest_filter_tau_s),
        ] {
            let least = std::f64::consts::SQRT_2 * sample_period_s / std::f64::consts::PI;
            if tau <= least {
                return Err(ConfigError::Incompatible {
                    key: key.into(),
                    message: format!(
                        "{tau} s is too short for frames {sample_period_s} s apart: expected more than {least:.3e} s (the low-pass's cut-off must lie below the Nyquist frequency)"
                    ),
                });
            }
        }
        Ok(Box::new(SixD::new(SixDCoefficients::new(
            self,
            sample_period_s,
        ))))
    }
}
