//! Bias models: `CalibratedBias` holds the stationary-start calibration fixed for the whole run
//! and adds no likelihood term (the paper's baseline assumption, and the mean filter's).

use raig_core::config::{BiasModelConfig, BiasRandomWalkForm, BuildContext};
use raig_core::{BiasModel, ConfigError, Quadratic, RateGrid, StepContext, WindowSpan};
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
        _ctx: &StepContext<'_>,
        _span: WindowSpan,
        _rates_dps: &[f64],
        _active: &[bool],
        _out: &mut [f64],
    ) {
    }

    fn update(
        &mut self,
        _ctx: &StepContext<'_>,
        _rates_dps: &[f64],
        _learn: &[bool],
        _estimate_rate_dps: f64,
    ) {
    }

    fn quadratic_log_likelihood(
        &self,
        _ctx: &StepContext<'_>,
        _rates_dps: &[f64],
        _active: &[bool],
    ) -> Option<Quadratic> {
        Some(Quadratic::FLAT)
    }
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

    /// Constant biases: a random walk of intensity 0.
    fn random_walk_form(&self, _context: &BuildContext) -> Result<BiasRandomWalkForm, ConfigError> {
        Ok(BiasRandomWalkForm {
            q_bias_dps2_per_s: 0.0,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn holds_the_calibration() {
        let mut model = CalibratedBias::new(2);
        model.reset(&[0.5, -0.25]);
        model.update(
            &StepContext::new(0.0, 0.01),
            &[10.0, 10.0],
            &[true, true],
            3.0,
        );
        assert_eq!(model.biases_dps(), &[0.5, -0.25]);
        let mut out = vec![1.0; 4];
        model.add_log_likelihood(
            &RateGrid::default(),
            &StepContext::new(0.0, 0.01),
            WindowSpan { start: 0, len: 4 },
            &[0.0, 0.0],
            &[true, true],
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

/// The paper's implicit random-walk bias model (III-B): biases are not states. After each step
/// every gyro's bias follows from the estimate, `b_i = z_i - omega`, low-pass filtered with time
/// constant `smoothing_s` to remove the angle random walk; the observation term penalises the
/// bias change a candidate rate implies, `b_dot_i(x) = (1 - a) (z_i - x - b_i) / dt`, as a
/// Gaussian random walk with `sigma_b_dps_per_s`.
#[derive(Clone, Debug, PartialEq)]
pub struct RandomWalkBias {
    biases_dps: Vec<f64>,
    sigma_b_dps_per_s: f64,
    smoothing_s: f64,
}

impl RandomWalkBias {
    /// A model for `n_gyros` gyros.
    pub fn new(n_gyros: usize, sigma_b_dps_per_s: f64, smoothing_s: f64) -> Self {
        Self {
            biases_dps: vec![0.0; n_gyros],
            sigma_b_dps_per_s,
            smoothing_s,
        }
    }

    fn keep(&self, dt_s: f64) -> f64 {
        (-dt_s / self.smoothing_s).exp()
    }

    /// `sum_i (g (c_i - x))^2 / (2 s^2)` over the active gyros, with `c_i = z_i - b_i`: a
    /// Gaussian in x around their mean(c).
    fn quadratic(&self, rates_dps: &[f64], active: &[bool], dt_s: f64) -> Quadratic {
        let g = (1.0 - self.keep(dt_s)) / dt_s;
        let (mut n, mut sum) = (0usize, 0.0);
        for ((z, b), a) in rates_dps.iter().zip(&self.biases_dps).zip(active) {
            if *a {
                n += 1;
                sum += z - b;
            }
        }
        if n == 0 {
            return Quadratic::FLAT;
        }
        let n = n as f64;
        let mean_c = sum / n;
        Quadratic {
            curvature: n * g * g / (self.sigma_b_dps_per_s * self.sigma_b_dps_per_s),
            centre_dps: mean_c,
            offset: 0.0,
        }
    }
}

impl BiasModel for RandomWalkBias {
    fn reset(&mut self, initial_biases_dps: &[f64]) {
        self.biases_dps.clear();
        self.biases_dps.extend_from_slice(initial_biases_dps);
    }

    fn biases_dps(&self) -> &[f64] {
        &self.biases_dps
    }

    fn add_log_likelihood(
        &self,
        grid: &RateGrid,
        ctx: &StepContext<'_>,
        span: WindowSpan,
        rates_dps: &[f64],
        active: &[bool],
        out: &mut [f64],
    ) {
        let q = self.quadratic(rates_dps, active, ctx.dt_s);
        for (k, o) in out.iter_mut().enumerate() {
            let d = grid.rate_dps(span.start + k) - q.centre_dps;
            *o -= 0.5 * q.curvature * d * d;
        }
    }

    fn quadratic_log_likelihood(
        &self,
        ctx: &StepContext<'_>,
        rates_dps: &[f64],
        active: &[bool],
    ) -> Option<Quadratic> {
        Some(self.quadratic(rates_dps, active, ctx.dt_s))
    }

    /// The low-pass time constant `smoothing_s`.
    fn time_constant_s(&self) -> Option<f64> {
        Some(self.smoothing_s)
    }

    fn update(
        &mut self,
        ctx: &StepContext<'_>,
        rates_dps: &[f64],
        learn: &[bool],
        estimate_rate_dps: f64,
    ) {
        let keep = self.keep(ctx.dt_s);
        for ((b, z), l) in self.biases_dps.iter_mut().zip(rates_dps).zip(learn) {
            if *l {
                *b = keep * *b + (1.0 - keep) * (z - estimate_rate_dps);
            }
        }
    }
}

/// Config of [`RandomWalkBias`] (TOML: `type = "random-walk"`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RandomWalkBiasConfig {
    /// Standard deviation of the bias derivative, deg/s per s.
    #[serde(default = "default_sigma_b")]
    pub sigma_b_dps_per_s: f64,
    /// Low-pass time constant of the implied biases, s.
    #[serde(default = "default_smoothing")]
    pub smoothing_s: f64,
}

fn default_sigma_b() -> f64 {
    1.0
}

fn default_smoothing() -> f64 {
    5.0
}

impl Default for RandomWalkBiasConfig {
    fn default() -> Self {
        Self {
            sigma_b_dps_per_s: default_sigma_b(),
            smoothing_s: default_smoothing(),
        }
    }
}

#[typetag::serde(name = "random-walk")]
impl BiasModelConfig for RandomWalkBiasConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        raig_core::config::require_positive(
            "sigma_b_dps_per_s",
            self.sigma_b_dps_per_s,
            "deg/s per s",
        )?;
        raig_core::config::require_positive("smoothing_s", self.smoothing_s, "s")
    }

    fn build(&self, context: &BuildContext) -> Result<Box<dyn BiasModel>, ConfigError> {
        self.validate()?;
        Ok(Box::new(RandomWalkBias::new(
            context.n_gyros,
            self.sigma_b_dps_per_s,
            self.smoothing_s,
        )))
    }

    /// A derivative of standard deviation `sigma_b` held over one sample period `dt` moves the
    /// bias by `sigma_b * dt`: a random walk of intensity `sigma_b^2 * dt`.
    fn random_walk_form(&self, context: &BuildContext) -> Result<BiasRandomWalkForm, ConfigError> {
        self.validate()?;
        Ok(BiasRandomWalkForm {
            q_bias_dps2_per_s: self.sigma_b_dps_per_s.powi(2) * context.sample_period_s,
        })
    }
}

/// Degrees per hour per root hour (IEEE-952 rate random walk) in deg/s per root second.
const DEG_PER_H_PER_SQRT_H_IN_DPS_PER_SQRT_S: f64 = 1.0 / raig_core::units::RRW_FACTOR;

/// The same bias model as [`RandomWalkBiasConfig`], parameterised the way a noise
/// characterisation reports it (TOML: `type = "rate-random-walk"`): the IEEE-952 rate random
/// walk `rrw_deg_per_h_per_sqrt_h` (what `raig noise` prints as RRW). The default, 24
/// deg/h/sqrt(h), is that of an MPU-6000-class MEMS gyro (the paper's testbed and the
/// simulator's `paper-servo` preset). For the HMM it becomes `sigma_b = sqrt(q / dt)` with
/// `q = rrw^2`; for the Kalman filter it is `q_bias` directly.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RateRandomWalkBiasConfig {
    /// Rate random walk, deg/h/sqrt(h).
    #[serde(default = "default_rrw")]
    pub rrw_deg_per_h_per_sqrt_h: f64,
    /// Low-pass time constant of the implied biases in the HMM, s.
    #[serde(default = "default_smoothing")]
    pub smoothing_s: f64,
}

fn default_rrw() -> f64 {
    24.0
}

impl Default for RateRandomWalkBiasConfig {
    fn default() -> Self {
        Self {
            rrw_deg_per_h_per_sqrt_h: default_rrw(),
            smoothing_s: default_smoothing(),
        }
    }
}

impl RateRandomWalkBiasConfig {
    /// The random-walk intensity, (deg/s)^2/s.
    pub fn q_bias_dps2_per_s(&self) -> f64 {
        (self.rrw_deg_per_h_per_sqrt_h * DEG_PER_H_PER_SQRT_H_IN_DPS_PER_SQRT_S).powi(2)
    }
}

#[typetag::serde(name = "rate-random-walk")]
impl BiasModelConfig for RateRandomWalkBiasConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        raig_core::config::require_positive(
            "rrw_deg_per_h_per_sqrt_h",
            self.rrw_deg_per_h_per_sqrt_h,
            "deg/h/sqrt(h)",
        )?;
        raig_core::config::require_positive("smoothing_s", self.smoothing_s, "s")
    }

    fn build(&self, context: &BuildContext) -> Result<Box<dyn BiasModel>, ConfigError> {
        self.validate()?;
        let sigma_b = (self.q_bias_dps2_per_s() / context.sample_period_s).sqrt();
        Ok(Box::new(RandomWalkBias::new(
            context.n_gyros,
            sigma_b,
            self.smoothing_s,
        )))
    }

    fn random_walk_form(&self, _context: &BuildContext) -> Result<BiasRandomWalkForm, ConfigError> {
        self.validate()?;
        Ok(BiasRandomWalkForm {
            q_bias_dps2_per_s: self.q_bias_dps2_per_s(),
        })
    }
}
