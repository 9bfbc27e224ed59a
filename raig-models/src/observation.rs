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
///
/// With scale learning on ([`InputRate::learning_scale`]) the scale error `s` is a constant
/// of the run, `z = (1 + s) x + e`, with the prior `s ~ N(0, scale_sd^2)`, and each step the
/// filter learns from (its estimate `x`, an inlier reading `z`) updates its Gaussian posterior
/// exactly (Bayesian linear regression of `z - x` on `x`): precision `1 / scale_sd^2 + sum x^2 /
/// sigma^2`, mean `sum x (z - x) / sigma^2` over the precision. The likelihood then reads `z`
/// against `(1 + s_hat) x` with the posterior's variance in place of `scale_sd^2`, so a track
/// width known to a percent is learned within the first turns, and its error no longer leaks
/// into the estimate turn after turn (as a per-frame noise, which averages as if it were
/// independent, lets it). A reading more than 3 standard deviations from `(1 + s_hat) x` (a
/// slip) teaches nothing.
#[derive(Clone, Debug, PartialEq)]
pub struct InputRate {
    input: usize,
    sigma_dps: f64,
    scale_sd: f64,
    /// Scale learning: `(prior precision, sum x^2 / sigma^2, sum x (z - x) / sigma^2)`.
    learned: Option<[f64; 3]>,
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
            learned: None,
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

    /// The same learning its scale error from the run, `scale_sd` (> 0) its prior spread.
    pub fn learning_scale(mut self) -> Self {
        self.learned = Some([1.0 / (self.scale_sd * self.scale_sd), 0.0, 0.0]);
        self
    }

    /// The scale error's current estimate and its standard deviation (the prior's `(0,
    /// scale_sd)` without learning).
    pub fn scale(&self) -> (f64, f64) {
        match self.learned {
            Some([prior, xx, xr]) => {
                let precision = prior + xx;
                (xr / precision, precision.sqrt().recip())
            }
            None => (0.0, self.scale_sd),
        }
    }

    /// `(gain, curvature, log_inlier)` at reading `z`: the reading is `gain x` plus noise.
    fn terms(&self, z: f64) -> (f64, f64, f64) {
        let (s_hat, s_sd) = self.scale();
        if s_sd == 0.0 {
            return (1.0, self.curvature, self.log_inlier);
        }
        let s = self.sigma_dps.hypot(s_sd * z);
        (
            1.0 + s_hat,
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
        let (gain, curvature, log_inlier) = self.terms(z);
        for (k, o) in out.iter_mut().enumerate() {
            let d = z - gain * (x0 + k as f64 * h);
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

    fn update(&mut self, ctx: &StepContext<'_>, estimate_rate_dps: f64) {
        let Some(&z) = ctx.inputs.get(self.input) else {
            return;
        };
        let x = estimate_rate_dps;
        if self.learned.is_none() || !z.is_finite() || !x.is_finite() {
            return;
        }
        let (s_hat, s_sd) = self.scale();
        let d = z - (1.0 + s_hat) * x;
        let var = self.sigma_dps * self.sigma_dps + (s_sd * x).powi(2);
        if d * d > 9.0 * var {
            return;
        }
        if let Some([_, xx, xr]) = &mut self.learned {
            let w = 1.0 / (self.sigma_dps * self.sigma_dps);
            *xx += w * x * x;
            *xr += w * x * (z - x);
        }
    }

    fn reset(&mut self) {
        if let Some([_, xx, xr]) = &mut self.learned {
            (*xx, *xr) = (0.0, 0.0);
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
    /// Learn the scale error from the run (`scale_sd` its prior spread, which must be > 0):
    /// the odometry calibrated against the gyros as the robot turns. Default: off.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub learn_scale: bool,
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
        if self.learn_scale && self.scale_sd == 0.0 {
            return Err(ConfigError::invalid(
                "learn_scale",
                "scale_sd > 0 beside it (the prior spread of the scale it learns)",
                "scale_sd = 0",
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
        let model = InputRate::new(input, self.sigma_dps, self.outlier_probability, half_range)
            .with_scale_sd(self.scale_sd);
        Ok(Box::new(if self.learn_scale {
            model.learning_scale()
        } else {
            model
        }))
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

    /// Scale learning is the exact Gaussian posterior of a constant scale: fed readings
    /// `(1 + s) x + e` over turns it finds `s` to within three of its own standard deviations,
    /// which shrink as `sigma / sqrt(sum x^2)`; slips (1.5 x) teach nothing; the likelihood
    /// then centres each reading on `x = z / (1 + s_hat)`; a reset forgets.
    #[test]
    fn a_learned_scale_is_the_posterior_of_a_constant_scale_and_ignores_slips() {
        let (sigma, k, s_true) = (0.5, 0.01, 0.013);
        let mut model = InputRate::new(0, sigma, 0.02, 300.0)
            .with_scale_sd(k)
            .learning_scale();
        assert_eq!(model.scale(), (0.0, k));
        // A deterministic noise sequence (a fixed-seed LCG mapped to +-sqrt(3) sigma, the
        // uniform of variance sigma^2) and a 60 deg/s turn's rates.
        let mut state = 12345u64;
        let mut noise = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 2.0 * 3f64.sqrt() * sigma
        };
        let mut sum_xx = 0.0;
        for step in 0..2000 {
            let x = 60.0 * ((step as f64) * 0.01).sin();
            let slip = step % 97 == 0;
            let z = if slip {
                1.5 * x
            } else {
                (1.0 + s_true) * x + noise()
            };
            let inputs = [z];
            let ctx = StepContext::new(step as f64 * 0.01, 0.01).with_inputs(&inputs);
            model.update(&ctx, x);
            if !slip || x.abs() < 1.0 {
                sum_xx += x * x;
            }
        }
        let (s_hat, s_sd) = model.scale();
        let expected_sd = (1.0 / (k * k) + sum_xx / (sigma * sigma)).sqrt().recip();
        assert!(
            (s_sd - expected_sd).abs() < 0.05 * expected_sd,
            "{s_sd} against {expected_sd}"
        );
        assert!(s_sd < 0.001, "{s_sd}");
        assert!(
            (s_hat - s_true).abs() < 3.0 * s_sd,
            "{s_hat} against {s_true} (sd {s_sd})"
        );
        // The likelihood peaks where (1 + s_hat) x = z.
        let grid = RateGrid::default();
        let z = 45.0;
        let span = WindowSpan {
            start: grid.nearest_index(z / (1.0 + s_hat)).unwrap() - 64,
            len: 128,
        };
        let inputs = [z];
        let ctx = StepContext::new(0.0, 0.01).with_inputs(&inputs);
        let mut out = vec![0.0; 128];
        model.add_log_likelihood(&grid, &ctx, span, &mut out);
        let best = (0..128).max_by(|&a, &b| out[a].total_cmp(&out[b])).unwrap();
        let peak = grid.rate_dps(span.start + best);
        assert!(
            (peak - z / (1.0 + s_hat)).abs() <= grid.step_dps(),
            "{peak}"
        );
        model.reset();
        assert_eq!(model.scale(), (0.0, k));
        // Without learning, update changes nothing.
        let mut plain = InputRate::new(0, sigma, 0.02, 300.0).with_scale_sd(k);
        let before = plain.clone();
        plain.update(&ctx, 44.0);
        assert_eq!(plain, before);
    }

    #[test]
    fn keys_are_checked_and_the_input_resolved_by_name() {
        let text = "type = \"input-rate\"\ninput = \"odom_yaw_dps\"\nsigma_dps = 1.5\n";
        let err = raig_core::config::from_toml_str::<Box<dyn RateObservationConfig>>(
            &format!("{text}learn_scale = true\n"),
            "o.toml",
        )
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
        assert!(
            err.contains("learn_scale") && err.contains("scale_sd"),
            "{err}"
        );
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
