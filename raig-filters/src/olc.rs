//! The optimal linear combination (Vaccaro and Zaki, 2017): fixed weights
//! `w = S^-1 1 / (1^T S^-1 1)` from the gyros' covariance `S` at a chosen averaging time,
//! applied to bias-corrected readings; the minimum-variance unbiased combination for that `S`.

use faer::linalg::solvers::Solve;
use faer::{Mat, Side};
use raig_core::config::{BiasModelConfig, BuildContext, FilterConfig};
use raig_core::{
    ArrayShape, BiasModel, ConfigError, FilterDiagnostics, Frame, InitialConditions, RateEstimate,
    RateFilter, ResetError, Seconds,
};
use raig_models::{CalibratedBias, CalibratedBiasConfig};
use serde::{Deserialize, Serialize};

use crate::covariance::residual_covariance;
use crate::faults::{FaultConfig, FaultMonitor};

/// The minimum-variance weights for covariance `s`: `S^-1 1 / (1^T S^-1 1)`.
pub fn optimal_weights(s: &Mat<f64>) -> Result<Vec<f64>, ResetError> {
    let n = s.nrows();
    let llt = s
        .as_ref()
        .llt(Side::Lower)
        .map_err(|e| ResetError::NotPositiveDefinite {
            what: "the gyro covariance of the optimal linear combination".into(),
            detail: format!("{e:?}"),
        })?;
    let s_inv_ones = llt.solve(Mat::<f64>::ones(n, 1));
    let total: f64 = (0..n).map(|i| s_inv_ones[(i, 0)]).sum();
    Ok((0..n).map(|i| s_inv_ones[(i, 0)] / total).collect())
}

/// The optimal linear combination over bias-corrected readings.
#[derive(Clone, Debug)]
pub struct OptimalLinearCombination<B: BiasModel = CalibratedBias> {
    bias: B,
    averaging_samples: usize,
    weights: Vec<f64>,
    rate_std_dps: f64,
    steps: u64,
    faults: FaultMonitor,
    shape: ArrayShape,
}

impl<B: BiasModel> OptimalLinearCombination<B> {
    /// Weights from the calibration covariance at `averaging_samples` samples.
    pub fn new(bias: B, averaging_samples: usize) -> Self {
        Self {
            bias,
            averaging_samples,
            weights: Vec::new(),
            rate_std_dps: f64::NAN,
            steps: 0,
            faults: FaultMonitor::disabled(),
            shape: ArrayShape::default(),
        }
    }

    /// The same filter for an array of this shape (what its config's `build` knows): `reset`
    /// refuses initial conditions of another gyro count or sample period.
    pub fn with_shape(mut self, shape: ArrayShape) -> Self {
        self.shape = shape;
        self
    }

    /// The same filter with this fault monitor. A faulty gyro's weight is dropped and the
    /// others' renormalised (the minimum-variance weights of the remaining gyros only when
    /// their noise is uncorrelated).
    pub fn with_faults(mut self, faults: FaultMonitor) -> Self {
        self.faults = faults;
        self
    }

    /// The weights in use (after `reset`).
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }
}

impl<B: BiasModel> RateFilter for OptimalLinearCombination<B> {
    fn name(&self) -> &str {
        "olc"
    }

    fn reset(&mut self, init: &InitialConditions) -> Result<(), ResetError> {
        self.shape.check(init)?;
        let what = "the optimal linear combination's covariance";
        let s = residual_covariance(init, self.averaging_samples, what)?;
        // A silent gyro (constant over the calibration) has no variance to weigh: it gets
        // weight 0 and the others share the combination, as the other filters exclude it.
        let silent = crate::faults::silent_gyros(&init.noise_std_dps);
        let kept: Vec<usize> = (0..silent.len()).filter(|&i| !silent[i]).collect();
        if kept.is_empty() {
            return Err(ResetError::NotPositiveDefinite {
                what: "the gyro covariance of the optimal linear combination".into(),
                detail: "every gyro is constant over the calibration".into(),
            });
        }
        let sub = |m: &Mat<f64>| Mat::from_fn(kept.len(), kept.len(), |i, j| m[(kept[i], kept[j])]);
        let kept_weights = optimal_weights(&sub(&s))?;
        self.weights = vec![0.0; silent.len()];
        for (&i, w) in kept.iter().zip(kept_weights) {
            self.weights[i] = w;
        }
        // Per-sample spread of the combination, from the per-sample covariance.
        let s1 = if self.averaging_samples == 1 {
            s
        } else {
            residual_covariance(init, 1, what)?
        };
        let n = self.weights.len();
        let mut var = 0.0;
        for i in 0..n {
            for j in 0..n {
                var += self.weights[i] * s1[(i, j)] * self.weights[j];
            }
        }
        self.rate_std_dps = var.max(0.0).sqrt();
        self.bias.reset(&init.biases_dps);
        self.faults.reset(init);
        self.steps = 0;
        Ok(())
    }

    fn step(&mut self, frame: &Frame<'_>, dt_s: f64) -> RateEstimate {
        self.steps += 1;
        let mut screened = self
            .faults
            .screen(frame.rates_dps, self.bias.biases_dps(), dt_s);
        let biases = self.bias.biases_dps();
        if screened.active_count() < frame.rates_dps.len() {
            // A gyro left out: the others' weights, renormalised (the plain mean of the used
            // gyros when too little weight is left to renormalise).
            let (mut sum, mut total) = (0.0, 0.0);
            for (((w, z), b), on) in self
                .weights
                .iter()
                .zip(screened.readings_dps)
                .zip(biases)
                .zip(screened.active)
            {
                if *on {
                    sum += w * (z - b);
                    total += w;
                }
            }
            let (rate_dps, std) = if total > 0.1 {
                (sum / total, self.rate_std_dps / total)
            } else {
                screened.mean_and_std(biases, self.rate_std_dps)
            };
            if screened.active_count() > 0 {
                let learn = screened.learnable_at(rate_dps);
                self.bias
                    .update(&frame.context(dt_s), frame.rates_dps, learn, rate_dps);
            }
            return RateEstimate {
                rate_dps,
                rate_std_dps: std.is_finite().then_some(std),
            };
        }
        let rate_dps = frame
            .rates_dps
            .iter()
            .zip(biases)
            .zip(&self.weights)
            .map(|((z, b), w)| w * (z - b))
            .sum::<f64>();
        self.bias.update(
            &frame.context(dt_s),
            frame.rates_dps,
            screened.active,
            rate_dps,
        );
        RateEstimate {
            rate_dps,
            rate_std_dps: self.rate_std_dps.is_finite().then_some(self.rate_std_dps),
        }
    }

    fn diagnostics(&self) -> FilterDiagnostics {
        let largest = self.weights.iter().fold(0.0f64, |m, w| m.max(w.abs()));
        let mut d = FilterDiagnostics::from([
            ("steps".to_string(), self.steps as f64),
            ("largest_weight".to_string(), largest),
        ]);
        self.faults.add_diagnostics_when_detecting(&mut d);
        d
    }
}

/// Config of the optimal linear combination (TOML: `type = "olc"`).
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OlcFilterConfig {
    /// Averaging time of the covariance (Allan-covariance style); absent: one sample, the
    /// plain covariance of the calibration residuals.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub averaging: Option<Seconds>,
    /// The bias model; `calibrated` when absent.
    #[serde(default = "default_bias")]
    pub bias: Box<dyn BiasModelConfig>,
    /// Fault detection and exclusion.
    #[serde(default)]
    pub faults: FaultConfig,
}

fn default_bias() -> Box<dyn BiasModelConfig> {
    Box::new(CalibratedBiasConfig {})
}

impl Default for OlcFilterConfig {
    fn default() -> Self {
        Self {
            averaging: None,
            bias: default_bias(),
            faults: FaultConfig::default(),
        }
    }
}

#[typetag::serde(name = "olc")]
impl FilterConfig for OlcFilterConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        if let Some(a) = self.averaging {
            raig_core::config::require_positive("averaging", a.as_secs(), "s")?;
        }
        self.faults.validate().map_err(|e| e.within("faults"))?;
        self.bias.validate().map_err(|e| e.within("bias"))
    }

    fn build(&self, context: &BuildContext) -> Result<Box<dyn RateFilter>, ConfigError> {
        self.validate()?;
        let samples = match self.averaging {
            None => 1,
            Some(a) => {
                let m = (a.as_secs() / context.sample_period_s).round();
                if m < 1.0 {
                    return Err(ConfigError::invalid(
                        "averaging",
                        format!("at least one sample period ({} s)", context.sample_period_s),
                        format!("{} s", a.as_secs()),
                    ));
                }
                m as usize
            }
        };
        let bias = self.bias.build(context).map_err(|e| e.within("bias"))?;
        Ok(Box::new(
            OptimalLinearCombination::new(bias, samples)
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

    #[test]
    fn identical_uncorrelated_gyros_get_equal_weights() {
        let s = Mat::from_fn(5, 5, |i, j| if i == j { 0.04 } else { 0.0 });
        let w = optimal_weights(&s).unwrap();
        for wi in w {
            approx::assert_relative_eq!(wi, 0.2, max_relative = 1e-14);
        }
    }

    #[test]
    fn a_noisier_gyro_gets_less_weight_in_inverse_variance_proportion() {
        let s = Mat::from_fn(2, 2, |i, j| match (i, j) {
            (0, 0) => 1.0,
            (1, 1) => 4.0,
            _ => 0.0,
        });
        let w = optimal_weights(&s).unwrap();
        approx::assert_relative_eq!(w[0], 0.8, max_relative = 1e-14);
        approx::assert_relative_eq!(w[1], 0.2, max_relative = 1e-14);
    }

    #[test]
    fn with_the_exact_covariance_it_equals_the_mean_filter() {
        // Residuals whose sample covariance is exactly diagonal and equal: +-1 patterns.
        let n = 4;
        let patterns = [
            [1.0, 1.0, 1.0, 1.0],
            [1.0, -1.0, 1.0, -1.0],
            [1.0, 1.0, -1.0, -1.0],
            [1.0, -1.0, -1.0, 1.0],
        ];
        let mut residuals = Vec::new();
        for k in 0..64 {
            let sign = if (k / 4) % 2 == 0 { 1.0 } else { -1.0 };
            residuals.extend(patterns[k % 4].iter().map(|v| sign * 0.1 * v));
        }
        let init = InitialConditions {
            biases_dps: vec![0.1, -0.2, 0.3, 0.0],
            residuals_dps: residuals,
            ..InitialConditions::zero_bias(n, 0.1, 0.01)
        };
        let mut olc = OptimalLinearCombination::new(CalibratedBias::new(n), 1);
        olc.reset(&init).unwrap();
        let mut mean = crate::MeanFilter::new(n);
        mean.reset(&init).unwrap();
        let z = [1.0, 2.0, -0.5, 0.25];
        let frame = Frame {
            time_s: 0.0,
            rates_dps: &z,
            truth_rate_dps: None,
            truth_heading_deg: None,
            inputs: &[],
        };
        let a = olc.step(&frame, 0.01).rate_dps;
        let b = mean.step(&frame, 0.01).rate_dps;
        approx::assert_relative_eq!(a, b, max_relative = 1e-12);
    }
}
