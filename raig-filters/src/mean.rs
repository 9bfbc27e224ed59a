//! The mean filter: the average of the bias-corrected gyros of each frame, generic over the
//! bias model (by default the fixed stationary calibration).

use raig_core::config::{BiasModelConfig, BuildContext, FilterConfig};
use raig_core::{
    ArrayShape, BiasModel, ConfigError, FilterDiagnostics, Frame, InitialConditions, RateEstimate,
    RateFilter, ResetError,
};
use raig_models::{CalibratedBias, CalibratedBiasConfig};
use serde::{Deserialize, Serialize};

use crate::faults::{FaultConfig, FaultMonitor};

/// Averages `z_i - b_i` over the gyros of each frame (the active ones, when a fault monitor
/// leaves some out; their median when it leaves none). The reported uncertainty is the
/// standard deviation of that average for independent white noise, `sqrt(sum sigma_i^2) / m`
/// over the `m` gyros averaged.
#[derive(Clone, Debug)]
pub struct MeanFilter<B: BiasModel = CalibratedBias> {
    bias: B,
    faults: FaultMonitor,
    rate_std_dps: f64,
    steps: u64,
    shape: ArrayShape,
}

impl MeanFilter<CalibratedBias> {
    /// A mean filter over `n_gyros` with fixed calibrated biases.
    pub fn new(n_gyros: usize) -> Self {
        Self::with_bias(CalibratedBias::new(n_gyros))
    }
}

impl<B: BiasModel> MeanFilter<B> {
    /// A mean filter with the given bias model and no fault detection.
    pub fn with_bias(bias: B) -> Self {
        Self {
            bias,
            faults: FaultMonitor::disabled(),
            rate_std_dps: f64::NAN,
            steps: 0,
            shape: ArrayShape::default(),
        }
    }

    /// The same filter for an array of this shape (what its config's `build` knows): `reset`
    /// refuses initial conditions of another gyro count or sample period.
    pub fn with_shape(mut self, shape: ArrayShape) -> Self {
        self.shape = shape;
        self
    }

    /// The same filter with this fault monitor.
    pub fn with_faults(mut self, faults: FaultMonitor) -> Self {
        self.faults = faults;
        self
    }
}

impl<B: BiasModel> RateFilter for MeanFilter<B> {
    fn name(&self) -> &str {
        "mean"
    }

    fn reset(&mut self, init: &InitialConditions) -> Result<(), ResetError> {
        self.shape.check(init)?;
        self.bias.reset(&init.biases_dps);
        let n = init.n_gyros().max(1) as f64;
        let sum_var: f64 = init.noise_std_dps.iter().map(|s| s * s).sum();
        self.rate_std_dps = sum_var.sqrt() / n;
        self.faults.reset(init);
        self.steps = 0;
        Ok(())
    }

    fn step(&mut self, frame: &Frame<'_>, dt_s: f64) -> RateEstimate {
        self.steps += 1;
        let mut screened = self
            .faults
            .screen(frame.rates_dps, self.bias.biases_dps(), dt_s);
        let (rate_dps, rate_std_dps) =
            screened.mean_and_std(self.bias.biases_dps(), self.rate_std_dps);
        if screened.active_count() > 0 {
            let learn = screened.learnable_at(rate_dps);
            self.bias
                .update(&frame.context(dt_s), frame.rates_dps, learn, rate_dps);
        }
        RateEstimate {
            rate_dps,
            rate_std_dps: rate_std_dps.is_finite().then_some(rate_std_dps),
        }
    }

    fn diagnostics(&self) -> FilterDiagnostics {
        let mut d = FilterDiagnostics::from([("steps".to_string(), self.steps as f64)]);
        self.faults.add_diagnostics_when_detecting(&mut d);
        d
    }
}

/// Config of the mean filter (TOML: `type = "mean"`).
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeanFilterConfig {
    /// The bias model; `calibrated` (fixed at the stationary calibration) when absent.
    #[serde(default = "default_bias")]
    pub bias: Box<dyn BiasModelConfig>,
    /// Fault detection and exclusion.
    #[serde(default)]
    pub faults: FaultConfig,
}

fn default_bias() -> Box<dyn BiasModelConfig> {
    Box::new(CalibratedBiasConfig {})
}

impl Default for MeanFilterConfig {
    fn default() -> Self {
        Self {
            bias: default_bias(),
            faults: FaultConfig::default(),
        }
    }
}

#[typetag::serde(name = "mean")]
impl FilterConfig for MeanFilterConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        self.faults.validate().map_err(|e| e.within("faults"))?;
        self.bias.validate().map_err(|e| e.within("bias"))
    }

    fn build(&self, context: &BuildContext) -> Result<Box<dyn RateFilter>, ConfigError> {
        self.validate()?;
        let bias = self.bias.build(context).map_err(|e| e.within("bias"))?;
        Ok(Box::new(
            MeanFilter::with_bias(bias)
                .with_faults(FaultMonitor::new(
                    self.faults.clone(),
                    context.full_scale_dps,
                ))
                .with_shape(ArrayShape::new(context.n_gyros, context.sample_period_s)),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use raig_core::config::{from_json_str, from_toml_str, to_toml_string};

    #[test]
    fn averages_bias_corrected_readings() {
        let mut filter = MeanFilter::new(3);
        filter
            .reset(&InitialConditions {
                biases_dps: vec![1.0, -1.0, 0.5],
                noise_std_dps: vec![0.3, 0.4, 0.0],
                sample_period_s: 0.01,
                residuals_dps: Vec::new(),
            })
            .unwrap();
        let frame = Frame {
            time_s: 0.0,
            rates_dps: &[11.0, 9.0, 10.5],
            truth_rate_dps: None,
            truth_heading_deg: None,
            inputs: &[],
        };
        let estimate = filter.step(&frame, 0.01);
        assert_eq!(estimate.rate_dps, 10.0);
        approx::assert_relative_eq!(
            estimate.rate_std_dps.unwrap(),
            0.5 / 3.0,
            max_relative = 1e-12
        );
        assert_eq!(filter.diagnostics()["steps"], 1.0);
    }

    #[test]
    fn config_round_trips_through_toml_and_json() {
        let config: Box<dyn FilterConfig> = Box::new(MeanFilterConfig::default());
        let toml_text = to_toml_string(&config).unwrap();
        assert!(toml_text.contains("type = \"mean\""), "{toml_text}");
        let back: Box<dyn FilterConfig> = from_toml_str(&toml_text, "<test>").unwrap();
        assert_eq!(to_toml_string(&back).unwrap(), toml_text);

        let json_text = serde_json::to_string(&config).unwrap();
        let back: Box<dyn FilterConfig> = from_json_str(&json_text, "<test>").unwrap();
        assert_eq!(serde_json::to_string(&back).unwrap(), json_text);
        assert!(
            json_text.starts_with(
                r#"{"type":"mean","bias":{"type":"calibrated"},"faults":{"enabled":true,"#
            ),
            "{json_text}"
        );
    }

    #[test]
    fn config_errors_name_the_key() {
        let err = from_toml_str::<Box<dyn FilterConfig>>("type = \"mean\"\nwindow = 3\n", "f.toml")
            .unwrap_err();
        let text = err.to_string();
        assert!(text.starts_with("f.toml"), "{text}");
        assert!(text.contains("window"), "{text}");
        let err = from_toml_str::<Box<dyn FilterConfig>>(
            "type = \"mean\"\n[bias]\ntype = \"wobbly\"\n",
            "f.toml",
        )
        .unwrap_err();
        assert!(err.to_string().contains("wobbly"), "{err}");
    }
}
