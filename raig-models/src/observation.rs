//! Observations of the rate other than the gyros (`[[observations]]` in the HMM's config): a
//! rate read from one of the recording's inputs, such as a yaw rate from wheel odometry, with
//! its own Gaussian noise and a share of outliers (a wheel that slips reads a rate that has
//! nothing to do with the body's), and a scale error whose share of the noise grows with the
//! rate read (a wheel track known to a percent reads a turn a percent off).

use raig_core::config::{
    BuildContext, RateObservationConfig, require_input_name, require_positive,
};
use raig_core::{ConfigError, RateGrid, RateObservation, StepContext, WindowSpan};
use serde::{Deserialize, Serialize};

/// A rate read from input `input`: `z = x + e` with `e ~ N(0, s^2)` most of the time and, with
/// probability `outlier_probability`, `z` uniform over `+-outlier_half_range_dps` whatever `x`
/// (a slip): `P(z | x) = (1 - p) N(z; x, s^2) + p / (2 R)`, where `s^2 = sigma_dps^2 +
/// (scale_sd z)^2`: the white noise plus the scale error's share at the rate read (the
/// odometry's usual error model, its variance growing with the wheels' motion). The outlier
/// floor bounds what one wild reading can cost any state, so a slip moves the estimate no more
/// than the floor allows. A non-finite input (the sensor had no reading this frame) adds
/// nothing.
#[derive(Clone, Debug, PartialEq)]
pub struct InputRate {
    input: usize,
    sigma_dps: f64,
    scale_sd: f64,
    log_one_minus_p: f64,
    /// `-1 / (2 sigma^2)`, per (deg/s)^2.
    curvature: f64,
    /// `ln((1 - p) / (sigma sqrt(2 pi)))`.
    log_inlier: f64,
    /// `ln(p / (2 R))`.
    log_outlier: f64,
}

impl InputRate {
    /// The observation of input `input` (its index in every step's inputs).
    pub fn new(
        input: usize,
        sigma_dps: f64,
        outlier_probability: f64,
        outlier_half_range_dps: f64,
    ) -> Self {
        let p = outlier_probability;
        Self {
            input,
            sigma_dps,
            scale_sd: 0.0,
            log_one_minus_p: (1.0 - p).ln(),
            curvature: -0.5 / (sigma_dps * sigma_dps),
            log_inlier: (1.0 - p).ln() - (sigma_dps * (2.0 * std::f64::consts::PI).sqrt()).ln(),
            log_outlier: if p > 0.0 {
                (p / (2.0 * outlier_half_range_dps)).ln()
            } else {
                f64::NEG_INFINITY
            },
        }
    }

    /// The same with a scale error of standard deviation `scale_sd` (a fraction) in the
    /// reading: its noise at a reading `z` is `sqrt(sigma_dps^2 + (scale_sd z)^2)`.
    pub fn with_scale_sd(mut self, scale_sd: f64) -> Self {
        self.scale_sd = scale_sd;
        self
    }

    /// `(curvature, log_inlier)` at reading `z`.
    fn terms(&self, z: f64) -> (f64, f64) {
        if self.scale_sd == 0.0 {
            return (self.curvature, self.log_inlier);
        }
        let s = self.sigma_dps.hypot(self.scale_sd * z);
        (
            -0.5 / (s * s),
            self.log_one_minus_p - (s * (2.0 * std::f64::consts::PI).sqrt()).ln(),
        )
    }
}

impl RateObservation for InputRate {
    fn add_log_likelihood(
        &self,
        grid: &RateGrid,
        ctx: &StepContext<'_>,
        span: WindowSpan,
        out: &mut [f64],
    ) {
        let Some(&z) = ctx.inputs.get(self.input) else {
            return;
        };
        if !z.is_finite() {
            return;
        }
        let (x0, h) = (grid.rate_dps(span.start), grid.step_dps());
        let (curvature, log_inlier) = self.terms(z);
        for (k, o) in out.iter_mut().enumerate() {
            let d = z - (x0 + k as f64 * h);
            let inlier = log_inlier + curvature * d * d;
            // ln(e^a + e^b), the larger term first.
            let (hi, lo) = if inlier >= self.log_outlier {
                (inlier, self.log_outlier)
            } else {
                (self.log_outlier, inlier)
            };
            *o += hi + (lo - hi).exp().ln_1p();
        }
    }
}

/// `[[observations]] type = "input-rate"`: a rate in deg/s read from the recording's input
/// `input` (declared with `--inputs` or `[inputs]`), with Gaussian noise `sigma_dps` and a
/// share `outlier_probability` (default 0.01) of readings unrelated to the rate, uniform over
/// `+-outlier_half_range_dps` (default: the filter grid's extent). For wheel odometry:
/// `sigma_dps` is the yaw rate's noise at the log rate (encoder quantisation over the track
/// width), `scale_sd` (default 0) the track width's uncertainty as a fraction (the noise at a
/// reading `z` is `sqrt(sigma_dps^2 + (scale_sd z)^2)`), the outliers its slips.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InputRateConfig {
    /// The input's column name (deg/s).
    pub input: String,
    /// The reading's noise, deg/s (one standard deviation per frame).
    pub sigma_dps: f64,
    /// Standard deviation of the reading's scale error, a fraction (0.01: a percent); 0, the
    /// default: none.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub scale_sd: f64,
    /// The probability that a reading is an outlier (a slip), in [0, 1).
    #[serde(default = "default_outlier_probability")]
    pub outlier_probability: f64,
    /// The half width of the outliers' uniform spread, deg/s (absent: the grid's largest
    /// absolute rate).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub outlier_half_range_dps: Option<f64>,
}

fn default_outlier_probability() -> f64 {
    0.01
}

fn is_zero(value: &f64) -> bool {
    *value == 0.0
}

#[typetag::serde(name = "input-rate")]
impl RateObservationConfig for InputRateConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        require_input_name("input", &self.input)?;
        require_positive("sigma_dps", self.sigma_dps, "deg/s")?;
        if !(self.scale_sd.is_finite() && (0.0..1.0).contains(&self.scale_sd)) {
            return Err(ConfigError::invalid(
                "scale_sd",
                "a fraction in [0, 1) (0.01: a percent)",
                self.scale_sd,
            ));
        }
        if !(0.0..1.0).contains(&self.outlier_probability) {
            return Err(ConfigError::invalid(
                "outlier_probability",
                "a probability in [0, 1)",
                self.outlier_probability,
            ));
        }
        if let Some(r) = self.outlier_half_range_dps {
            require_positive("outlier_half_range_dps", r, "deg/s")?;
        }
        Ok(())
    }

    fn build(&self, context: &BuildContext) -> Result<Box<dyn RateObservation>, ConfigError> {
        self.validate()?;
        let input = context.input_index("input", &self.input)?;
        let grid = &context.grid;
        let half_range = self.outlier_half_range_dps.unwrap_or_else(|| {
            grid.min_dps()
                .abs()
                .max(grid.rate_dps(grid.len() - 1).abs())
        });
        Ok(Box::new(
            InputRate::new(input, self.sigma_dps, self.outlier_probability, half_range)
                .with_scale_sd(self.scale_sd),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The log-likelihood is the mixture's, state by state, up to nothing: checked against
    /// the density written out; a far reading costs every state about the same (the floor);
    /// a NaN or absent input adds nothing.
    #[test]
    fn the_log_likelihood_is_the_mixture_and_bounded_by_the_outlier_floor() {
        let grid = RateGrid::default();
        let (sigma, p, r) = (0.8, 0.05, 300.0);
        let model = InputRate::new(1, sigma, p, r);
        let span = WindowSpan {
            start: grid.nearest_index(9.0).unwrap(),
            len: 128,
        };
        for z in [9.1, 9.0 + 60.0 / 512.0, 150.0] {
            let inputs = [1.0, z];
            let ctx = StepContext::new(0.0, 0.01).with_inputs(&inputs);
            let mut out = vec![0.5; 128];
            model.add_log_likelihood(&grid, &ctx, span, &mut out);
            for (k, o) in out.iter().enumerate() {
                let x = grid.rate_dps(span.start + k);
                let density = (1.0 - p) * (-0.5 * ((z - x) / sigma).powi(2)).exp()
                    / (sigma * (2.0 * std::f64::consts::PI).sqrt())
                    + p / (2.0 * r);
                assert!((o - 0.5 - density.ln()).abs() < 1e-12, "z {z}, k {k}");
            }
            if z > 100.0 {
                let spread = out.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
                    - out.iter().cloned().fold(f64::INFINITY, f64::min);
                assert!(
                    spread < 1e-9,
                    "a slip costs every state the floor: {spread}"
                );
            }
        }
        for inputs in [vec![1.0, f64::NAN], vec![1.0]] {
            let ctx = StepContext::new(0.0, 0.01).with_inputs(&inputs);
            let mut out = vec![0.25; 128];
            model.add_log_likelihood(&grid, &ctx, span, &mut out);
            assert!(out.iter().all(|&o| o == 0.25));
        }
    }

    /// With a scale error the noise at a reading z is sqrt(sigma^2 + (k z)^2): the density
    /// written out, at rest (where it is the white noise's alone) and in a turn.
    #[test]
    fn a_scale_error_widens_the_noise_with_the_rate_read() {
        let grid = RateGrid::default();
        let (sigma, k, p, r) = (0.5, 0.01, 0.02, 300.0);
        let plain = InputRate::new(0, sigma, p, r);
        let model = InputRate::new(0, sigma, p, r).with_scale_sd(k);
        for z in [0.0, 60.0, -45.0] {
            let span = WindowSpan {
                start: grid.nearest_index(z).unwrap() - 64,
                len: 128,
            };
            let inputs = [z];
            let ctx = StepContext::new(0.0, 0.01).with_inputs(&inputs);
            let mut out = vec![0.0; 128];
            model.add_log_likelihood(&grid, &ctx, span, &mut out);
            let mut flat = vec![0.0; 128];
            plain.add_log_likelihood(&grid, &ctx, span, &mut flat);
            let s = (sigma * sigma + (k * z).powi(2)).sqrt();
            for (k, o) in out.iter().enumerate() {
                let x = grid.rate_dps(span.start + k);
                let density = (1.0 - p) * (-0.5 * ((z - x) / s).powi(2)).exp()
                    / (s * (2.0 * std::f64::consts::PI).sqrt())
                    + p / (2.0 * r);
                assert!((o - density.ln()).abs() < 1e-12, "z {z}, k {k}");
            }
            assert_eq!(out == flat, z == 0.0, "z {z}");
        }
    }

    #[test]
    fn keys_are_checked_and_the_input_resolved_by_name() {
        let text = "type = \"input-rate\"\ninput = \"odom_yaw_dps\"\nsigma_dps = 1.5\n";
        for bad in ["-0.1", "1.0", "nan"] {
            let err = raig_core::config::from_toml_str::<Box<dyn RateObservationConfig>>(
                &format!("{text}scale_sd = {bad}\n"),
                "o.toml",
            )
            .and_then(|c| c.validate().map(|_| c))
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
            assert!(err.contains("scale_sd"), "{bad}: {err}");
        }
        let config: Box<dyn RateObservationConfig> =
            raig_core::config::from_toml_str(text, "o.toml").unwrap();
        let context =
            BuildContext::new(2, 0.01).with_inputs(vec!["motors_on".into(), "odom_yaw_dps".into()]);
        assert!(config.build(&context).is_ok());
        let err = config
            .build(&BuildContext::new(2, 0.01).with_inputs(vec!["motors_on".into()]))
            .err()
            .unwrap()
            .to_string();
        assert!(
            err.contains("`input`") && err.contains("odom_yaw_dps") && err.contains("motors_on"),
            "{err}"
        );
        for (bad, key) in [
            ("sigma_dps = 0.0", "sigma_dps"),
            (
                "sigma_dps = 1.0\noutlier_probability = 1.0",
                "outlier_probability",
            ),
            (
                "sigma_dps = 1.0\noutlier_half_range_dps = -2.0",
                "outlier_half_range_dps",
            ),
        ] {
            let text = format!("type = \"input-rate\"\ninput = \"odom\"\n{bad}\n");
            let err =
                raig_core::config::from_toml_str::<Box<dyn RateObservationConfig>>(&text, "o.toml")
                    .err()
                    .unwrap()
                    .to_string();
            assert!(err.contains(key), "{err}");
        }
    }
}
