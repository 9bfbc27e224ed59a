//! Serializable configs: plain, non-generic data (serde; typetag where users may add their own
//! kinds) with `validate()` and a `build()` into the runtime objects (the Config/init split).
//! Loading always validates, so a config that loads is a config that builds.

use std::fmt::Debug;

use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::error::ConfigError;
use crate::filter::RateFilter;
use crate::grid::RateGrid;
use crate::models::{BiasModel, MotionModel, NoiseModel, StateWindow};

/// What a config needs to know to build its runtime object.
#[derive(Clone, Debug, PartialEq)]
pub struct BuildContext {
    /// Number of gyros the filter will see.
    pub n_gyros: usize,
    /// Nominal time between frames, s.
    pub sample_period_s: f64,
    /// The rate grid of the HMM (ignored by filters without one).
    pub grid: RateGrid,
}

impl BuildContext {
    /// A context on the default grid.
    pub fn new(n_gyros: usize, sample_period_s: f64) -> Self {
        Self {
            n_gyros,
            sample_period_s,
            grid: RateGrid::default(),
        }
    }
}

/// Checks a config's values; every error names the key at fault.
pub trait Validate {
    /// `Ok` when every value is usable.
    fn validate(&self) -> Result<(), ConfigError>;
}

/// A filter config: the label-free description of one filter with all its models.
#[typetag::serde(tag = "type")]
pub trait FilterConfig: Debug + Send + Sync {
    /// Check every value, naming the key at fault.
    fn validate(&self) -> Result<(), ConfigError>;
    /// Make the runtime filter.
    fn build(&self, context: &BuildContext) -> Result<Box<dyn RateFilter>, ConfigError>;
}

/// The linear-Gaussian form of a noise model: white Gaussian noise on each gyro.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GaussianNoiseForm {
    /// Per-sample standard deviation shared by all gyros, deg/s; `None`: each gyro's standard
    /// deviation over the calibration segment.
    pub sigma_dps: Option<f64>,
}

/// The linear-Gaussian form of a bias model: each bias a random walk.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BiasRandomWalkForm {
    /// Intensity of each bias's random walk, (deg/s)^2/s (a step of `dt` adds variance
    /// `q * dt`); 0 for constant biases.
    pub q_bias_dps2_per_s: f64,
}

/// The linear-Gaussian form of a motion model: the rate itself a random walk.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RateRandomWalkForm {
    /// Intensity of the rate's random walk, (deg/s)^2/s; `None`: the filter's own default for
    /// an uninformative model (large).
    pub q_rate_dps2_per_s: Option<f64>,
}

fn no_linear_form(kind: &str, name: &str, needed: &str) -> ConfigError {
    ConfigError::Incompatible {
        key: "type".into(),
        message: format!(
            "the `{name}` {kind} model has no linear-Gaussian form, which a Kalman-type filter needs; use {needed}"
        ),
    }
}

/// A noise-model config.
#[typetag::serde(tag = "type")]
pub trait NoiseModelConfig: Debug + Send + Sync {
    /// Check every value, naming the key at fault.
    fn validate(&self) -> Result<(), ConfigError>;
    /// Make the runtime model.
    fn build(&self, context: &BuildContext) -> Result<Box<dyn NoiseModel>, ConfigError>;
    /// The model's linear-Gaussian form, for filters that need one; models without one
    /// refuse with an error naming themselves.
    fn gaussian_form(&self) -> Result<GaussianNoiseForm, ConfigError> {
        Err(no_linear_form("noise", self.typetag_name(), "`gaussian`"))
    }
}

/// A bias-model config.
#[typetag::serde(tag = "type")]
pub trait BiasModelConfig: Debug + Send + Sync {
    /// Check every value, naming the key at fault.
    fn validate(&self) -> Result<(), ConfigError>;
    /// Make the runtime model.
    fn build(&self, context: &BuildContext) -> Result<Box<dyn BiasModel>, ConfigError>;
    /// The model's linear-Gaussian form at the context's sample period, for filters that need
    /// one; models without one refuse with an error naming themselves.
    fn random_walk_form(&self, context: &BuildContext) -> Result<BiasRandomWalkForm, ConfigError> {
        let _ = context;
        Err(no_linear_form(
            "bias",
            self.typetag_name(),
            "`calibrated`, `random-walk` or `rate-random-walk`",
        ))
    }
}

/// A motion-model config.
#[typetag::serde(tag = "type")]
pub trait MotionModelConfig: Debug + Send + Sync {
    /// Check every value, naming the key at fault.
    fn validate(&self) -> Result<(), ConfigError>;
    /// Make the runtime model.
    fn build(&self, context: &BuildContext) -> Result<Box<dyn MotionModel>, ConfigError>;
    /// The model's linear-Gaussian form, for filters that need one; models without one (the
    /// zero-velocity peak, a learned histogram) refuse with an error naming themselves.
    fn random_walk_form(&self) -> Result<RateRandomWalkForm, ConfigError> {
        Err(no_linear_form(
            "motion",
            self.typetag_name(),
            "`uninformative`",
        ))
    }
}

/// A state-window config.
#[typetag::serde(tag = "type")]
pub trait WindowConfig: Debug + Send + Sync {
    /// Check every value, naming the key at fault.
    fn validate(&self) -> Result<(), ConfigError>;
    /// Make the runtime window.
    fn build(&self, context: &BuildContext) -> Result<Box<dyn StateWindow>, ConfigError>;
}

impl Validate for Box<dyn FilterConfig> {
    fn validate(&self) -> Result<(), ConfigError> {
        (**self).validate()
    }
}

/// Parse TOML into a config and validate it. `origin` (a path or `<string>`) starts every
/// error message; TOML errors carry the line, column and key.
pub fn from_toml_str<T: DeserializeOwned + Validate>(
    text: &str,
    origin: &str,
) -> Result<T, ConfigError> {
    let value: T = toml::from_str(text).map_err(|e| ConfigError::Parse {
        origin: origin.to_string(),
        message: e.to_string().trim_end().to_string(),
    })?;
    value.validate()?;
    Ok(value)
}

/// Parse JSON into a config and validate it.
pub fn from_json_str<T: DeserializeOwned + Validate>(
    text: &str,
    origin: &str,
) -> Result<T, ConfigError> {
    let value: T = serde_json::from_str(text).map_err(|e| ConfigError::Parse {
        origin: origin.to_string(),
        message: e.to_string(),
    })?;
    value.validate()?;
    Ok(value)
}

/// Render a config as TOML.
pub fn to_toml_string<T: Serialize + ?Sized>(value: &T) -> Result<String, ConfigError> {
    toml::to_string_pretty(value).map_err(|e| ConfigError::Parse {
        origin: "<serialize>".into(),
        message: e.to_string(),
    })
}

/// Require `value` to be finite and positive.
pub fn require_positive(key: &str, value: f64, unit: &str) -> Result<(), ConfigError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(ConfigError::invalid(
            key,
            format!("a positive finite value in {unit}"),
            value,
        ))
    }
}

/// Require `value` to be finite and not negative.
pub fn require_non_negative(key: &str, value: f64, unit: &str) -> Result<(), ConfigError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(ConfigError::invalid(
            key,
            format!("a finite value >= 0 in {unit}"),
            value,
        ))
    }
}
