//! The tuning spec (`raig tune --spec`, an experiment's `[[tune]]`): the filter, its free
//! parameters and their bounds, the objective and the segments, validated on load (errors
//! name the key), and the map from the optimiser's unbounded space onto the bounds.

use std::collections::BTreeMap;
use std::path::Path;

use raig_core::Seconds;
use raig_core::config::{FilterConfig, apply_overrides};
use serde::{Deserialize, Serialize};

use super::{BoundSide, NEAR_BOUND, TuneError};

/// What `raig tune` minimises.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Objective {
    /// Minus the predictive log-likelihood of the readings per frame, nats.
    #[default]
    Likelihood,
    /// The absolute heading error over a segment, deg (needs a truth heading).
    Heading,
    /// The gravity-consistency error per move between rests, deg: no truth, only the
    /// accelerometers every IMU has (needs an array recording of three body axes).
    Gravity,
}

/// A tuning spec (TOML): the filter, the objective, the split and the parameters with bounds.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TuneSpec {
    /// The filter config to tune (a table with its `type`; default the RAIG filter).
    #[serde(default = "default_filter")]
    pub filter: toml::Table,
    /// `likelihood` (default), `heading` or `gravity`.
    #[serde(default)]
    pub objective: Objective,
    /// The stationary start every segment's filter is calibrated on.
    #[serde(default = "default_calibration")]
    pub calibration: Seconds,
    /// Length of a scored segment.
    #[serde(default = "default_segment")]
    pub segment: Seconds,
    /// Frames run before each segment and not scored (the biases re-learnt).
    #[serde(default = "default_warmup")]
    pub warmup: Seconds,
    /// Nelder-Mead iterations at most.
    #[serde(default = "default_iterations")]
    pub max_iterations: u64,
    /// Parameter key (as `--set` takes it) = `[low, high]`; default: the zero-velocity peak,
    /// sigma_b, the bias smoothing and a scale on the noise sigma.
    #[serde(default = "default_parameters")]
    pub parameters: BTreeMap<String, [f64; 2]>,
}

fn default_filter() -> toml::Table {
    let mut t = toml::Table::new();
    t.insert("type".into(), toml::Value::String("hmm".into()));
    t
}
fn default_calibration() -> Seconds {
    Seconds(30.0)
}
fn default_segment() -> Seconds {
    Seconds(120.0)
}
fn default_warmup() -> Seconds {
    Seconds(30.0)
}
fn default_iterations() -> u64 {
    60
}

/// The default tunable set of the RAIG filter, with bounds.
pub fn default_parameters() -> BTreeMap<String, [f64; 2]> {
    BTreeMap::from([
        ("motion.peak".to_string(), [1.0, 1000.0]),
        ("bias.sigma_b_dps_per_s".to_string(), [0.01, 100.0]),
        ("bias.smoothing_s".to_string(), [0.2, 120.0]),
        ("noise.sigma_scale".to_string(), [0.3, 3.0]),
    ])
}

impl Default for TuneSpec {
    fn default() -> Self {
        Self {
            filter: default_filter(),
            objective: Objective::default(),
            calibration: default_calibration(),
            segment: default_segment(),
            warmup: default_warmup(),
            max_iterations: default_iterations(),
            parameters: default_parameters(),
        }
    }
}

impl TuneSpec {
    /// Parse and check a spec (TOML text); errors name the key.
    pub fn from_toml(text: &str, origin: &str) -> Result<Self, TuneError> {
        let spec: Self = toml::from_str(text).map_err(|e| TuneError::Spec {
            origin: origin.to_string(),
            key: e
                .span()
                .map(|s| {
                    let line = text[..s.start].matches('\n').count() + 1;
                    format!("line {line}")
                })
                .unwrap_or_else(|| "spec".into()),
            message: e.message().to_string(),
        })?;
        spec.validate(origin)?;
        Ok(spec)
    }

    /// Check every value, naming the key.
    pub fn validate(&self, origin: &str) -> Result<(), TuneError> {
        let bad = |key: &str, message: String| TuneError::Spec {
            origin: origin.to_string(),
            key: key.to_string(),
            message,
        };
        for (key, value) in [
            ("segment", self.segment.as_secs()),
            ("calibration", self.calibration.as_secs()),
        ] {
            if value <= 0.0 {
                return Err(bad(key, "a positive duration".into()));
            }
        }
        if self.max_iterations == 0 {
            return Err(bad("max_iterations", "at least 1".into()));
        }
        if self.parameters.is_empty() {
            return Err(bad("parameters", "at least one parameter to tune".into()));
        }
        let base = self.base_config(origin)?;
        for (key, [low, high]) in &self.parameters {
            let name = format!("parameters.{key}");
            if !(low.is_finite() && high.is_finite() && low < high) {
                return Err(bad(
                    &name,
                    format!(
                        "bounds [low, high] with low < high, both finite; found [{low}, {high}]"
                    ),
                ));
            }
            for end in [*low, *high] {
                let config = apply_overrides(&base, &[format!("{key}={end}")])
                    .map_err(|e| bad(&name, format!("{e}")))?;
                config.validate().map_err(|e| {
                    bad(
                        &name,
                        format!("the bound {end} is refused by the filter: {e}"),
                    )
                })?;
            }
        }
        Ok(())
    }

    /// The filter config the spec starts from, validated.
    pub fn base_config(&self, origin: &str) -> Result<Box<dyn FilterConfig>, TuneError> {
        raig_filters::link_registered_configs();
        let mut table = self.filter.clone();
        if self.objective == Objective::Likelihood {
            let kind = table.get("type").and_then(|t| t.as_str()).unwrap_or("");
            if kind != "hmm" {
                return Err(TuneError::Spec {
                    origin: origin.to_string(),
                    key: "objective".into(),
                    message: format!(
                        "`likelihood` is the RAIG filter's predictive log-likelihood (filter.type = \"hmm\"); to tune `{kind}` use objective = \"gravity\" (accelerometers) or \"heading\" (a truth heading)"
                    ),
                });
            }
            table.insert("evidence".into(), toml::Value::Boolean(true));
        }
        let config: Box<dyn FilterConfig> =
            toml::Value::Table(table)
                .try_into()
                .map_err(|e: toml::de::Error| TuneError::Spec {
                    origin: origin.to_string(),
                    key: "filter".into(),
                    message: e.message().to_string(),
                })?;
        config.validate().map_err(|e| TuneError::Spec {
            origin: origin.to_string(),
            key: "filter".into(),
            message: e.to_string(),
        })?;
        Ok(config)
    }
}

/// A bounded parameter as the optimiser sees it: `value = map(u)` for an unbounded `u`.
#[derive(Clone, Copy, Debug)]
pub(super) struct Bound {
    pub(super) low: f64,
    pub(super) high: f64,
    pub(super) log: bool,
}

impl Bound {
    pub(super) fn new(low: f64, high: f64) -> Self {
        Self {
            low,
            high,
            log: low > 0.0,
        }
    }
    pub(super) fn ends(&self) -> (f64, f64) {
        if self.log {
            (self.low.ln(), self.high.ln())
        } else {
            (self.low, self.high)
        }
    }
    pub(super) fn value(&self, u: f64) -> f64 {
        let (a, b) = self.ends();
        let t = a + (b - a) / (1.0 + (-u).exp());
        let v = if self.log { t.exp() } else { t };
        v.clamp(self.low, self.high)
    }
    /// Where `value` lies in the searched range, 0 at `low` and 1 at `high`.
    pub(super) fn fraction(&self, value: f64) -> f64 {
        let (a, b) = self.ends();
        let t = if self.log { value.ln() } else { value };
        (t - a) / (b - a)
    }
    /// The bound `value` is within [`NEAR_BOUND`] of, if any.
    pub(super) fn near_bound(&self, value: f64) -> Option<BoundSide> {
        let f = self.fraction(value);
        if f <= NEAR_BOUND {
            Some(BoundSide::Low)
        } else if f >= 1.0 - NEAR_BOUND {
            Some(BoundSide::High)
        } else {
            None
        }
    }
    pub(super) fn unbounded(&self, value: f64) -> f64 {
        let (a, b) = self.ends();
        let t = if self.log { value.ln() } else { value };
        let f = ((t - a) / (b - a)).clamp(1e-6, 1.0 - 1e-6);
        (f / (1.0 - f)).ln()
    }
}

/// Load a spec file.
pub fn load_spec(path: &Path) -> Result<TuneSpec, TuneError> {
    let text = std::fs::read_to_string(path).map_err(|e| TuneError::Spec {
        origin: path.display().to_string(),
        key: "file".into(),
        message: e.to_string(),
    })?;
    TuneSpec::from_toml(&text, &path.display().to_string())
}
