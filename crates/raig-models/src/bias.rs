//! Bias models: `CalibratedBias` holds the stationary-start calibration fixed for the whole run
//! and adds no likelihood term (the paper's baseline assumption, and the mean filter's).

use raig_core::config::{BiasModelConfig, BuildContext};
use raig_core::{BiasModel, ConfigError, RateGrid, WindowSpan};
use serde::{Deserialize, Serialize};

/// Biases fixed at their initial (calibrated) values: no penalty, no update.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CalibratedBias {
    biases_dps: Vec<f64>,
}

impl CalibratedBias {
    /// A model for `n_gyros` gyros, at zero bias until `reset`.
    pub fn new(n_gyros: usize) -> Self {
        Self {
            biases_dps: vec![0.0; n_gyros],
        }
    }
}

impl BiasModel for CalibratedBias {
    fn reset(&mut self, initial_biases_dps: &[f64]) {
        self.biases_dps.clear();
        self.biases_dps.extend_from_slice(initial_biases_dps);
    }

    fn biases_dps(&self) -> &[f64] {
        &self.biases_dps
    }

    fn add_log_likelihood(
        &self,
        _grid: &RateGrid,
        _span: WindowSpan,
        _rates_dps: &[f64],
        _dt_s: f64,
        _out: &mut [f64],
    ) {
    }

    fn update(&mut self, _rates_dps: &[f64], _estimate_rate_dps: f64, _dt_s: f64) {}
}

/// Config of [`CalibratedBias`] (TOML: `type = "calibrated"`). It has no parameters.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibratedBiasConfig {}

#[typetag::serde(name = "calibrated")]
impl BiasModelConfig for CalibratedBiasConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        Ok(())
    }

    fn build(&self, context: &BuildContext) -> Result<Box<dyn BiasModel>, ConfigError> {
        Ok(Box::new(CalibratedBias::new(context.n_gyros)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn holds_the_calibration() {
        let mut model = CalibratedBias::new(2);
        model.reset(&[0.5, -0.25]);
        model.update(&[10.0, 10.0], 3.0, 0.01);
        assert_eq!(model.biases_dps(), &[0.5, -0.25]);
        let mut out = vec![1.0; 4];
        model.add_log_likelihood(
            &RateGrid::default(),
            WindowSpan { start: 0, len: 4 },
            &[0.0, 0.0],
            0.01,
            &mut out,
        );
        assert_eq!(out, vec![1.0; 4], "adds no term");
    }

    #[test]
    fn config_refuses_unknown_keys() {
        let err = serde_json::from_str::<Box<dyn BiasModelConfig>>(
            r#"{"type": "calibrated", "sigma": 1.0}"#,
        )
        .unwrap_err();
        assert!(err.to_string().contains("sigma"), "{err}");
        let err = serde_json::from_str::<Box<dyn BiasModelConfig>>(r#"{"type": "nonesuch"}"#)
            .unwrap_err();
        assert!(err.to_string().contains("nonesuch"), "{err}");
    }
}
