//! The Kalman filter's TOML config (`type = "kalman"`): the models' linear-Gaussian forms,
//! the keys that override them by name, validated on load, and `build`.

use raig_core::config::{
    BiasModelConfig, BuildContext, FilterConfig, MotionModelConfig, NoiseModelConfig,
    require_non_negative, require_positive,
};
use raig_core::{ConfigError, RateFilter};
use raig_models::{GaussianNoiseConfig, RateRandomWalkBiasConfig, UninformativeConfig};
use serde::{Deserialize, Serialize};

use super::{
    DEFAULT_P_RATE_DPS2, DEFAULT_Q_RATE_DPS2_PER_S, GainMode, KalmanAlgorithm, KalmanFilter,
    KalmanParams, NoiseLevel,
};
use crate::covariance::CorrelationSpec;
use crate::faults::{FaultConfig, FaultMonitor};

/// Config of the Kalman filter (TOML: `type = "kalman"`). The models give the linear-Gaussian
/// forms (Gaussian noise gives `R`, a random-walk bias `q_bias`, the uninformative motion
/// `q_rate`); the optional keys override them by name (short aliases: `sigma`, `q_rate`,
/// `q_bias`, `p_rate`, `p_bias`).
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KalmanFilterConfig {
    /// Noise model; `gaussian` (each gyro's calibration sigma) when absent.
    #[serde(default = "default_noise")]
    pub noise: Box<dyn NoiseModelConfig>,
    /// Bias model; `rate-random-walk` (24 deg/h/sqrt(h)) when absent.
    #[serde(default = "default_bias")]
    pub bias: Box<dyn BiasModelConfig>,
    /// Motion model; `uninformative` when absent.
    #[serde(default = "default_motion")]
    pub motion: Box<dyn MotionModelConfig>,
    /// Correlation between gyros used for both noise and drift unless overridden.
    #[serde(default)]
    pub correlation: CorrelationSpec,
    /// Override of the noise correlation `C_v`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub noise_correlation: Option<CorrelationSpec>,
    /// Override of the drift correlation `C_w`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub drift_correlation: Option<CorrelationSpec>,
    /// Override of the noise model's sigma, deg/s.
    #[serde(default, skip_serializing_if = "Option::is_none", alias = "sigma")]
    pub sigma_dps: Option<f64>,
    /// Override of the motion model's rate random walk, (deg/s)^2/s.
    #[serde(default, skip_serializing_if = "Option::is_none", alias = "q_rate")]
    pub q_rate_dps2_per_s: Option<f64>,
    /// Override of the bias model's random walk, (deg/s)^2/s.
    #[serde(default, skip_serializing_if = "Option::is_none", alias = "q_bias")]
    pub q_bias_dps2_per_s: Option<f64>,
    /// Initial rate variance, (deg/s)^2.
    #[serde(default = "default_p_rate", alias = "p_rate")]
    pub p_rate_dps2: f64,
    /// Initial bias variance, (deg/s)^2; absent: each gyro's sigma^2 / calibration frames.
    #[serde(default, skip_serializing_if = "Option::is_none", alias = "p_bias")]
    pub p_bias_dps2: Option<f64>,
    /// Where the noise levels come from without `sigma_dps`: `per-gyro` (each gyro's
    /// calibration sigma) or `pooled` (one level for all, the root mean square).
    #[serde(default)]
    pub noise_level: NoiseLevel,
    /// How the gain is obtained: `time-varying`, `steady-state` or `freeze`.
    #[serde(default)]
    pub gain: GainMode,
    /// The time-varying recursion: `auto` (structured when the model allows it), `dense` or
    /// `structured`.
    #[serde(default)]
    pub algorithm: KalmanAlgorithm,
    /// Relative gain change that freezes the gain in `freeze` mode.
    #[serde(default = "default_freeze_tolerance")]
    pub freeze_tolerance: f64,
    /// Fault detection and exclusion.
    #[serde(default)]
    pub faults: FaultConfig,
}

fn default_noise() -> Box<dyn NoiseModelConfig> {
    Box::new(GaussianNoiseConfig::default())
}
fn default_bias() -> Box<dyn BiasModelConfig> {
    Box::new(RateRandomWalkBiasConfig::default())
}
fn default_motion() -> Box<dyn MotionModelConfig> {
    Box::new(UninformativeConfig {})
}
fn default_p_rate() -> f64 {
    DEFAULT_P_RATE_DPS2
}
fn default_freeze_tolerance() -> f64 {
    1e-9
}

impl Default for KalmanFilterConfig {
    fn default() -> Self {
        Self {
            noise: default_noise(),
            bias: default_bias(),
            motion: default_motion(),
            correlation: CorrelationSpec::default(),
            noise_correlation: None,
            drift_correlation: None,
            sigma_dps: None,
            q_rate_dps2_per_s: None,
            q_bias_dps2_per_s: None,
            p_rate_dps2: DEFAULT_P_RATE_DPS2,
            p_bias_dps2: None,
            noise_level: NoiseLevel::PerGyro,
            gain: GainMode::TimeVarying,
            algorithm: KalmanAlgorithm::Auto,
            freeze_tolerance: default_freeze_tolerance(),
            faults: FaultConfig::default(),
        }
    }
}

impl KalmanFilterConfig {
    /// The time-varying filter with a uniform correlation `rho`.
    pub fn uniform(rho: f64) -> Self {
        Self {
            correlation: CorrelationSpec::Uniform { rho },
            ..Self::default()
        }
    }

    /// Resolve the models' linear-Gaussian forms and the overrides into numbers.
    pub fn params(&self, context: &BuildContext) -> Result<KalmanParams, ConfigError> {
        self.validate()?;
        let noise = self.noise.gaussian_form().map_err(|e| e.within("noise"))?;
        let bias = self
            .bias
            .random_walk_form(context)
            .map_err(|e| e.within("bias"))?;
        let motion = self
            .motion
            .random_walk_form()
            .map_err(|e| e.within("motion"))?;
        let noise_correlation = self
            .noise_correlation
            .clone()
            .unwrap_or_else(|| self.correlation.clone());
        let drift_correlation = self
            .drift_correlation
            .clone()
            .unwrap_or_else(|| self.correlation.clone());
        let noise_key = if self.noise_correlation.is_some() {
            "noise_correlation"
        } else {
            "correlation"
        };
        let drift_key = if self.drift_correlation.is_some() {
            "drift_correlation"
        } else {
            "correlation"
        };
        noise_correlation.validate_for(context.n_gyros, noise_key, true)?;
        drift_correlation.validate_for(context.n_gyros, drift_key, false)?;
        let sigma_dps = self.sigma_dps.or(noise.sigma_dps);
        if self.algorithm == KalmanAlgorithm::Structured {
            let refuse = |key: &str, why: &str| {
                Err(ConfigError::invalid(
                    key,
                    format!(
                        "a model with the structured form ({why}), or algorithm = \"auto\" or \"dense\""
                    ),
                    "algorithm = \"structured\"",
                ))
            };
            if self.gain == GainMode::SteadyState {
                return refuse("gain", "a steady-state gain has no recursion to structure");
            }
            if noise_correlation != drift_correlation {
                let key = if self.drift_correlation.is_some() {
                    "drift_correlation"
                } else {
                    noise_key
                };
                return refuse(key, "noise and drift need one correlation: C_v = C_w");
            }
            if sigma_dps.is_none() && self.noise_level == NoiseLevel::PerGyro {
                return refuse(
                    "noise_level",
                    "every gyro needs one noise level: set noise_level = \"pooled\" or sigma_dps",
                );
            }
            if self.p_bias_dps2.is_some() && noise_correlation == CorrelationSpec::Empirical {
                return refuse(
                    "p_bias_dps2",
                    "an empirical correlation needs the default bias prior R / frames: leave out p_bias_dps2",
                );
            }
        }
        Ok(KalmanParams {
            sigma_dps,
            q_rate_dps2_per_s: self
                .q_rate_dps2_per_s
                .or(motion.q_rate_dps2_per_s)
                .unwrap_or(DEFAULT_Q_RATE_DPS2_PER_S),
            q_bias_dps2_per_s: self.q_bias_dps2_per_s.unwrap_or(bias.q_bias_dps2_per_s),
            p_rate_dps2: self.p_rate_dps2,
            p_bias_dps2: self.p_bias_dps2,
            noise_level: self.noise_level,
            noise_correlation,
            drift_correlation,
            gain: self.gain,
            freeze_tolerance: self.freeze_tolerance,
            algorithm: self.algorithm,
        })
    }
}

#[typetag::serde(name = "kalman")]
impl FilterConfig for KalmanFilterConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        self.noise.validate().map_err(|e| e.within("noise"))?;
        self.bias.validate().map_err(|e| e.within("bias"))?;
        self.motion.validate().map_err(|e| e.within("motion"))?;
        if let Some(s) = self.sigma_dps {
            require_positive("sigma_dps", s, "deg/s")?;
        }
        if let Some(q) = self.q_rate_dps2_per_s {
            require_positive("q_rate_dps2_per_s", q, "(deg/s)^2/s")?;
        }
        if let Some(q) = self.q_bias_dps2_per_s {
            require_non_negative("q_bias_dps2_per_s", q, "(deg/s)^2/s")?;
        }
        require_positive("p_rate_dps2", self.p_rate_dps2, "(deg/s)^2")?;
        if let Some(p) = self.p_bias_dps2 {
            require_positive("p_bias_dps2", p, "(deg/s)^2")?;
        }
        require_positive("freeze_tolerance", self.freeze_tolerance, "(relative)")?;
        self.faults.validate().map_err(|e| e.within("faults"))?;
        for (key, spec) in [
            ("correlation", Some(&self.correlation)),
            ("noise_correlation", self.noise_correlation.as_ref()),
            ("drift_correlation", self.drift_correlation.as_ref()),
        ] {
            if let Some(CorrelationSpec::Uniform { rho }) = spec
                && !(rho.is_finite() && *rho > -1.0 && *rho <= 1.0)
            {
                return Err(ConfigError::invalid(
                    format!("{key}.rho"),
                    "a correlation in (-1, 1]",
                    rho,
                ));
            }
        }
        Ok(())
    }

    fn build(&self, context: &BuildContext) -> Result<Box<dyn RateFilter>, ConfigError> {
        let params = self.params(context)?;
        Ok(Box::new(
            KalmanFilter::new(params, context.n_gyros, context.sample_period_s).with_faults(
                FaultMonitor::new(self.faults.clone(), context.full_scale_dps),
            ),
        ))
    }
}
