//! Noise models: `GaussianNoise`, the paper's angle-random-walk term (III-A). The product over
//! n Gaussian terms is one Gaussian in the state, so a window costs O(n + window), not
//! O(n x window).

use raig_core::config::{BuildContext, NoiseModelConfig, require_positive};
use raig_core::{ConfigError, InitialConditions, NoiseModel, Quadratic, RateGrid, WindowSpan};
use serde::{Deserialize, Serialize};

/// White Gaussian noise per gyro: `log P(z | x) = -sum_i (z_i - b_i - x)^2 / (2 sigma_i^2)`.
#[derive(Clone, Debug, PartialEq)]
pub struct GaussianNoise {
    /// Fixed per-sample sigma for every gyro, deg/s; `None`: each gyro's from the calibration.
    fixed_sigma_dps: Option<f64>,
    inverse_variance: Vec<f64>,
}

impl GaussianNoise {
    /// Noise with one fixed per-sample sigma (deg/s) for all gyros, or from the calibration.
    pub fn new(n_gyros: usize, fixed_sigma_dps: Option<f64>) -> Self {
        let s = fixed_sigma_dps.unwrap_or(1.0);
        Self {
            fixed_sigma_dps,
            inverse_variance: vec![1.0 / (s * s); n_gyros],
        }
    }

    /// Per-gyro inverse variances in use, 1/(deg/s)^2.
    pub fn inverse_variance(&self) -> &[f64] {
        &self.inverse_variance
    }
}

impl NoiseModel for GaussianNoise {
    fn reset(&mut self, init: &InitialConditions) {
        self.inverse_variance.clear();
        match self.fixed_sigma_dps {
            Some(s) => self.inverse_variance.resize(init.n_gyros(), 1.0 / (s * s)),
            None => self.inverse_variance.extend(
                init.noise_std_dps
                    .iter()
                    // A gyro whose calibration shows no spread (quantised, still) gets the
                    // resolution of the grid as its noise instead of an infinite weight.
                    .map(|s| 1.0 / s.max(1e-6).powi(2)),
            ),
        }
    }

    fn add_log_likelihood(
        &self,
        grid: &RateGrid,
        span: WindowSpan,
        rates_dps: &[f64],
        biases_dps: &[f64],
        out: &mut [f64],
    ) {
        let q = self.quadratic(rates_dps, biases_dps);
        for (k, o) in out.iter_mut().enumerate() {
            let d = grid.rate_dps(span.start + k) - q.centre_dps;
            *o -= 0.5 * q.curvature * d * d;
        }
    }

    fn quadratic_log_likelihood(&self, rates_dps: &[f64], biases_dps: &[f64]) -> Option<Quadratic> {
        Some(self.quadratic(rates_dps, biases_dps))
    }
}

impl GaussianNoise {
    /// `sum_i w_i (c_i - x)^2 = A (x - mu)^2 + const`, `A = sum w_i`, `mu = sum w_i c_i / A`.
    fn quadratic(&self, rates_dps: &[f64], biases_dps: &[f64]) -> Quadratic {
        let (mut a, mut b) = (0.0, 0.0);
        for ((z, bias), w) in rates_dps.iter().zip(biases_dps).zip(&self.inverse_variance) {
            a += w;
            b += w * (z - bias);
        }
        Quadratic {
            curvature: a,
            centre_dps: b / a,
            offset: 0.0,
        }
    }
}

/// Config of [`GaussianNoise`] (TOML: `type = "gaussian"`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GaussianNoiseConfig {
    /// Per-sample sigma shared by all gyros, deg/s; absent: each gyro's standard deviation
    /// over the calibration segment.
    #[serde(default)]
    pub sigma_dps: Option<f64>,
}

#[typetag::serde(name = "gaussian")]
impl NoiseModelConfig for GaussianNoiseConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        match self.sigma_dps {
            Some(s) => require_positive("sigma_dps", s, "deg/s"),
            None => Ok(()),
        }
    }

    fn build(&self, context: &BuildContext) -> Result<Box<dyn NoiseModel>, ConfigError> {
        self.validate()?;
        Ok(Box::new(GaussianNoise::new(
            context.n_gyros,
            self.sigma_dps,
        )))
    }

    fn gaussian_form(&self) -> Result<raig_core::GaussianNoiseForm, ConfigError> {
        self.validate()?;
        Ok(raig_core::GaussianNoiseForm {
            sigma_dps: self.sigma_dps,
        })
    }
}
