//! Noise models: `GaussianNoise`, the paper's angle-random-walk term (III-A). The product over
//! n Gaussian terms is one Gaussian in the state, so a window costs O(n + window), not
//! O(n x window).

use raig_core::config::{BuildContext, NoiseModelConfig, require_positive};
use raig_core::{
    ConfigError, InitialConditions, NoiseModel, Quadratic, RateGrid, StepContext, WindowSpan,
};
use serde::{Deserialize, Serialize};

/// `out[i] = 1 / sigma_i^2` for the fixed sigma or each gyro's calibration one. A gyro whose
/// calibration shows no spread (quantised, still) gets 1e-6 deg/s instead of an infinite
/// weight (the fault monitor leaves such a gyro out).
fn inverse_squares(out: &mut Vec<f64>, fixed_sigma_dps: Option<f64>, init: &InitialConditions) {
    out.clear();
    match fixed_sigma_dps {
        Some(s) => out.resize(init.n_gyros(), 1.0 / (s * s)),
        None => out.extend(init.noise_std_dps.iter().map(|s| 1.0 / s.max(1e-6).powi(2))),
    }
}

/// `ln(2 pi)`.
const LN_2PI: f64 = 1.837_877_066_409_345_5;

/// White Gaussian noise per gyro, a normalised density of the readings:
/// `log P(z | x) = sum_i [-(z_i - b_i - x)^2 / (2 sigma_i^2) - ln(sigma_i sqrt(2 pi))]`, with
/// `sigma_i` the fixed sigma or each gyro's calibration one, times `scale`.
#[derive(Clone, Debug, PartialEq)]
pub struct GaussianNoise {
    /// Fixed per-sample sigma for every gyro, deg/s; `None`: each gyro's from the calibration.
    fixed_sigma_dps: Option<f64>,
    /// Multiplies every sigma.
    scale: f64,
    inverse_variance: Vec<f64>,
    /// `ln(1 / sigma_i^2)` per gyro.
    log_inverse_variance: Vec<f64>,
}

impl GaussianNoise {
    /// Noise with one fixed per-sample sigma (deg/s) for all gyros, or from the calibration.
    pub fn new(n_gyros: usize, fixed_sigma_dps: Option<f64>) -> Self {
        let s = fixed_sigma_dps.unwrap_or(1.0);
        Self {
            fixed_sigma_dps,
            scale: 1.0,
            inverse_variance: vec![1.0 / (s * s); n_gyros],
            log_inverse_variance: vec![-2.0 * s.ln(); n_gyros],
        }
    }

    /// The same model with every sigma multiplied by `scale` (> 0).
    pub fn with_scale(mut self, scale: f64) -> Self {
        self.scale = scale;
        let k = 1.0 / (scale * scale);
        self.inverse_variance.iter_mut().for_each(|w| *w *= k);
        self.refresh_logs();
        self
    }

    fn refresh_logs(&mut self) {
        self.log_inverse_variance.clear();
        self.log_inverse_variance
            .extend(self.inverse_variance.iter().map(|w| w.ln()));
    }

    /// Per-gyro inverse variances in use, 1/(deg/s)^2.
    pub fn inverse_variance(&self) -> &[f64] {
        &self.inverse_variance
    }
}

impl NoiseModel for GaussianNoise {
    fn reset(&mut self, init: &InitialConditions) {
        inverse_squares(&mut self.inverse_variance, self.fixed_sigma_dps, init);
        let k = 1.0 / (self.scale * self.scale);
        self.inverse_variance.iter_mut().for_each(|w| *w *= k);
        self.refresh_logs();
    }

    fn add_log_likelihood(
        &self,
        grid: &RateGrid,
        _ctx: &StepContext<'_>,
        span: WindowSpan,
        rates_dps: &[f64],
        biases_dps: &[f64],
        active: &[bool],
        out: &mut [f64],
    ) {
        let q = self.quadratic(rates_dps, biases_dps, active);
        for (k, o) in out.iter_mut().enumerate() {
            let d = grid.rate_dps(span.start + k) - q.centre_dps;
            *o += q.offset - 0.5 * q.curvature * d * d;
        }
    }

    fn quadratic_log_likelihood(
        &self,
        _ctx: &StepContext<'_>,
        rates_dps: &[f64],
        biases_dps: &[f64],
        active: &[bool],
    ) -> Option<Quadratic> {
        Some(self.quadratic(rates_dps, biases_dps, active))
    }
}

impl GaussianNoise {
    /// `sum_i [-w_i (c_i - x)^2 / 2 + ln(w_i / 2 pi) / 2] = offset - A (x - mu)^2 / 2` over the
    /// active gyros (`c_i = z_i - b_i`), `A = sum w_i`, `mu = sum w_i c_i / A`,
    /// `offset = -sum w_i (c_i - mu)^2 / 2 + sum ln(w_i / 2 pi) / 2` (flat when none is active).
    fn quadratic(&self, rates_dps: &[f64], biases_dps: &[f64], active: &[bool]) -> Quadratic {
        let (mut a, mut b) = (0.0, 0.0);
        for (((z, bias), w), on) in rates_dps
            .iter()
            .zip(biases_dps)
            .zip(&self.inverse_variance)
            .zip(active)
        {
            if *on {
                a += w;
                b += w * (z - bias);
            }
        }
        if a == 0.0 {
            return Quadratic::FLAT;
        }
        let mu = b / a;
        // The spread about the centre in a second pass (no cancellation at high rates).
        let mut offset = 0.0;
        for ((((z, bias), w), lw), on) in rates_dps
            .iter()
            .zip(biases_dps)
            .zip(&self.inverse_variance)
            .zip(&self.log_inverse_variance)
            .zip(active)
        {
            if *on {
                let d = z - bias - mu;
                offset += 0.5 * (lw - LN_2PI) - 0.5 * w * d * d;
            }
        }
        Quadratic {
            curvature: a,
            centre_dps: mu,
            offset,
        }
    }
}

/// Config of [`GaussianNoise`] (TOML: `type = "gaussian"`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GaussianNoiseConfig {
    /// Per-sample sigma shared by all gyros, deg/s; absent: each gyro's standard deviation
    /// over the calibration segment.
    #[serde(default)]
    pub sigma_dps: Option<f64>,
    /// Multiplies every sigma (the RAIG filter's; 1: as given or calibrated). `raig tune`
    /// chooses it from the data.
    #[serde(default = "one")]
    pub sigma_scale: f64,
}

fn one() -> f64 {
    1.0
}

impl Default for GaussianNoiseConfig {
    fn default() -> Self {
        Self {
            sigma_dps: None,
            sigma_scale: 1.0,
        }
    }
}

#[typetag::serde(name = "gaussian")]
impl NoiseModelConfig for GaussianNoiseConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        require_positive("sigma_scale", self.sigma_scale, "(a factor)")?;
        match self.sigma_dps {
            Some(s) => require_positive("sigma_dps", s, "deg/s"),
            None => Ok(()),
        }
    }

    fn build(&self, context: &BuildContext) -> Result<Box<dyn NoiseModel>, ConfigError> {
        self.validate()?;
        Ok(Box::new(
            GaussianNoise::new(context.n_gyros, self.sigma_dps).with_scale(self.sigma_scale),
        ))
    }

    fn gaussian_form(&self) -> Result<raig_core::GaussianNoiseForm, ConfigError> {
        self.validate()?;
        if self.sigma_scale != 1.0 {
            return Err(ConfigError::invalid(
                "sigma_scale",
                "1 here: the Kalman filter takes its noise level from its own sigma_dps or the calibration",
                self.sigma_scale,
            ));
        }
        Ok(raig_core::GaussianNoiseForm {
            sigma_dps: self.sigma_dps,
        })
    }
}

/// Heavy-tailed noise per gyro (Student-t with `nu` degrees of freedom and scale `sigma_i`):
/// `log P(z | x) = -(nu + 1) / 2 sum_i ln(1 + (z_i - b_i - x)^2 / (nu sigma_i^2))`. A reading
/// far from the others costs only the log of its distance, so one wild gyro moves the estimate
/// little (the Gaussian's cost grows with the square). Not a quadratic in the rate: a window
/// costs `n x window` logarithms.
#[derive(Clone, Debug, PartialEq)]
pub struct StudentTNoise {
    nu: f64,
    fixed_sigma_dps: Option<f64>,
    inverse_scale2: Vec<f64>,
}

impl StudentTNoise {
    /// Student-t noise with `nu` degrees of freedom; scale `fixed_sigma_dps` for every gyro or,
    /// when `None`, each gyro's calibration standard deviation.
    pub fn new(n_gyros: usize, nu: f64, fixed_sigma_dps: Option<f64>) -> Self {
        let s = fixed_sigma_dps.unwrap_or(1.0);
        Self {
            nu,
            fixed_sigma_dps,
            inverse_scale2: vec![1.0 / (s * s); n_gyros],
        }
    }
}

impl NoiseModel for StudentTNoise {
    fn reset(&mut self, init: &InitialConditions) {
        inverse_squares(&mut self.inverse_scale2, self.fixed_sigma_dps, init);
    }

    fn add_log_likelihood(
        &self,
        grid: &RateGrid,
        _ctx: &StepContext<'_>,
        span: WindowSpan,
        rates_dps: &[f64],
        biases_dps: &[f64],
        active: &[bool],
        out: &mut [f64],
    ) {
        let half = 0.5 * (self.nu + 1.0);
        let inv_nu = 1.0 / self.nu;
        for i in 0..rates_dps.len() {
            if !active[i] {
                continue;
            }
            let c = rates_dps[i] - biases_dps[i];
            let w = self.inverse_scale2[i] * inv_nu;
            for (k, o) in out.iter_mut().enumerate() {
                let d = c - grid.rate_dps(span.start + k);
                *o -= half * (d * d * w).ln_1p();
            }
        }
    }
}

/// Config of [`StudentTNoise`] (TOML: `type = "student-t"`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudentTNoiseConfig {
    /// Degrees of freedom (small: heavy tails; large: close to Gaussian). Default 4.
    #[serde(default = "default_nu")]
    pub nu: f64,
    /// Scale shared by all gyros, deg/s; absent: each gyro's calibration standard deviation.
    #[serde(default)]
    pub sigma_dps: Option<f64>,
}

fn default_nu() -> f64 {
    4.0
}

impl Default for StudentTNoiseConfig {
    fn default() -> Self {
        Self {
            nu: default_nu(),
            sigma_dps: None,
        }
    }
}

#[typetag::serde(name = "student-t")]
impl NoiseModelConfig for StudentTNoiseConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        require_positive("nu", self.nu, "degrees of freedom")?;
        match self.sigma_dps {
            Some(s) => require_positive("sigma_dps", s, "deg/s"),
            None => Ok(()),
        }
    }

    fn build(&self, context: &BuildContext) -> Result<Box<dyn NoiseModel>, ConfigError> {
        self.validate()?;
        Ok(Box::new(StudentTNoise::new(
            context.n_gyros,
            self.nu,
            self.sigma_dps,
        )))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The argmax over a fine grid of the noise term alone.
    fn best_rate(model: &dyn NoiseModel, rates: &[f64]) -> f64 {
        let grid = RateGrid::symmetric(20.0, 0.01).unwrap();
        let span = grid.full_span();
        let mut out = vec![0.0; span.len];
        let active = vec![true; rates.len()];
        model.add_log_likelihood(
            &grid,
            &StepContext::new(0.0, 0.01),
            span,
            rates,
            &vec![0.0; rates.len()],
            &active,
            &mut out,
        );
        let k = (0..out.len())
            .max_by(|a, b| out[*a].total_cmp(&out[*b]))
            .unwrap();
        grid.rate_dps(k)
    }

    #[test]
    fn one_wild_gyro_moves_student_t_little_and_gaussian_much() {
        let init = InitialConditions::zero_bias(10, 0.1, 0.01);
        let mut t = StudentTNoise::new(10, 4.0, None);
        t.reset(&init);
        let mut g = GaussianNoise::new(10, None);
        g.reset(&init);
        let mut rates = vec![1.0; 10];
        rates[3] = 15.0;
        // The Gaussian's optimum is the mean, 2.4; the Student-t stays at the nine others' 1.0.
        assert!((best_rate(&g, &rates) - 2.4).abs() < 0.011);
        assert!(
            (best_rate(&t, &rates) - 1.0).abs() < 0.011,
            "{}",
            best_rate(&t, &rates)
        );
    }

    #[test]
    fn inactive_gyros_do_not_enter() {
        let init = InitialConditions::zero_bias(3, 0.1, 0.01);
        let mut g = GaussianNoise::new(3, None);
        g.reset(&init);
        let q = g
            .quadratic_log_likelihood(
                &StepContext::new(0.0, 0.01),
                &[1.0, 2.0, 100.0],
                &[0.0; 3],
                &[true, true, false],
            )
            .unwrap();
        assert!((q.centre_dps - 1.5).abs() < 1e-12);
        let flat = g
            .quadratic_log_likelihood(
                &StepContext::new(0.0, 0.01),
                &[1.0, 2.0, 100.0],
                &[0.0; 3],
                &[false; 3],
            )
            .unwrap();
        assert_eq!(flat, Quadratic::FLAT);
    }

    #[test]
    fn student_t_config_names_its_keys() {
        let bad = StudentTNoiseConfig {
            nu: 0.0,
            sigma_dps: None,
        };
        assert!(bad.validate().unwrap_err().to_string().contains("nu"));
    }
}
