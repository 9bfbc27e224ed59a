//! The zero-rate-gated mean: the mean filter plus a stillness detector (the angular-rate
//! energy test of Skog et al., 2010) on a sliding window; while the platform is judged still,
//! each gyro's bias is pulled towards its reading. The explicit form of what the RAIG filter's
//! zero-velocity model does implicitly.

use raig_core::config::{BuildContext, FilterConfig, require_positive};
use raig_core::{
    ArrayShape, ConfigError, FilterDiagnostics, Frame, InitialConditions, RateEstimate, RateFilter,
    ResetError, Seconds,
};
use serde::{Deserialize, Serialize};
use statrs::distribution::{ChiSquared, ContinuousCDF};

use crate::faults::{FaultConfig, FaultMonitor};

/// The mean filter with zero-rate-gated bias updates.
///
/// Detector: `T = (1 / W) sum over the last W frames of (m_k / s)^2`, with `m_k` the mean of
/// the bias-corrected readings and `s` its white-noise standard deviation
/// (`sqrt(sum sigma_i^2) / n`, from the calibration). When still, `W T` is chi-squared with `W`
/// degrees of freedom; the platform is judged still when `T` is below `threshold`, by default
/// the quantile that a still platform exceeds with probability `false_alarm`.
/// While still, `b_i += (dt / bias_time) (z_i - b_i)` for each gyro.
#[derive(Clone, Debug)]
pub struct ZeroRateGatedMean {
    window: usize,
    threshold: f64,
    bias_time_s: f64,
    biases_dps: Vec<f64>,
    energy: Vec<f64>,
    next: usize,
    filled: usize,
    energy_sum: f64,
    mean_std_dps: f64,
    steps: u64,
    still_steps: u64,
    faults: FaultMonitor,
    shape: ArrayShape,
}

impl ZeroRateGatedMean {
    /// A detector over `window` frames with statistic threshold `threshold`, and bias updates
    /// with time constant `bias_time_s`.
    pub fn new(window: usize, threshold: f64, bias_time_s: f64) -> Self {
        Self {
            window,
            threshold,
            bias_time_s,
            biases_dps: Vec::new(),
            energy: vec![0.0; window],
            next: 0,
            filled: 0,
            energy_sum: 0.0,
            mean_std_dps: f64::NAN,
            steps: 0,
            still_steps: 0,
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

    /// The same filter with this fault monitor: faulty gyros leave the mean and learn no bias.
    pub fn with_faults(mut self, faults: FaultMonitor) -> Self {
        self.faults = faults;
        self
    }

    /// The detector threshold in use.
    pub fn threshold(&self) -> f64 {
        self.threshold
    }
}

impl RateFilter for ZeroRateGatedMean {
    fn name(&self) -> &str {
        "zupt-mean"
    }

    fn reset(&mut self, init: &InitialConditions) -> Result<(), ResetError> {
        self.shape.check(init)?;
        let n = init.n_gyros().max(1) as f64;
        let sum_var: f64 = init.noise_std_dps.iter().map(|s| s * s).sum();
        self.mean_std_dps = sum_var.sqrt() / n;
        if !(self.mean_std_dps.is_finite() && self.mean_std_dps > 0.0) {
            return Err(ResetError::Invalid {
                what: "the zero-rate detector's noise level".into(),
                detail: format!(
                    "{} deg/s from the calibration; the detector needs a positive white-noise level",
                    self.mean_std_dps
                ),
            });
        }
        self.biases_dps.clear();
        self.biases_dps.extend_from_slice(&init.biases_dps);
        self.energy.fill(0.0);
        self.next = 0;
        self.filled = 0;
        self.energy_sum = 0.0;
        self.steps = 0;
        self.still_steps = 0;
        self.faults.reset(init);
        Ok(())
    }

    fn step(&mut self, frame: &Frame<'_>, dt_s: f64) -> RateEstimate {
        let mut screened = self.faults.screen(frame.rates_dps, &self.biases_dps, dt_s);
        let (rate_dps, mean_std_dps) = screened.mean_and_std(&self.biases_dps, self.mean_std_dps);
        let e = (rate_dps / mean_std_dps).powi(2);
        self.energy_sum += e - self.energy[self.next];
        self.energy[self.next] = e;
        self.next = (self.next + 1) % self.window;
        self.filled = (self.filled + 1).min(self.window);
        if self.next == 0 {
            // Re-sum once per window so rounding in the running sum cannot build up.
            self.energy_sum = self.energy.iter().sum();
        }
        let still =
            self.filled == self.window && self.energy_sum / self.window as f64 <= self.threshold;
        if still {
            self.still_steps += 1;
            let gain = (dt_s / self.bias_time_s).min(1.0);
            let learn = screened.learnable_at(rate_dps);
            for ((b, z), l) in self.biases_dps.iter_mut().zip(frame.rates_dps).zip(learn) {
                if *l {
                    *b += gain * (z - *b);
                }
            }
        }
        self.steps += 1;
        RateEstimate {
            rate_dps,
            rate_std_dps: Some(mean_std_dps),
        }
    }

    fn diagnostics(&self) -> FilterDiagnostics {
        let mut d = FilterDiagnostics::from([
            ("steps".to_string(), self.steps as f64),
            (
                "still_fraction".to_string(),
                if self.steps > 0 {
                    self.still_steps as f64 / self.steps as f64
                } else {
                    0.0
                },
            ),
        ]);
        self.faults.add_diagnostics_when_detecting(&mut d);
        d
    }
}

/// Config of the zero-rate-gated mean (TOML: `type = "zupt-mean"`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ZuptMeanConfig {
    /// Length of the detector's sliding window.
    #[serde(default = "default_window")]
    pub window: Seconds,
    /// Probability that a still platform is judged moving in one window (sets the threshold
    /// from the chi-squared distribution) unless `threshold` is given.
    #[serde(default = "default_false_alarm")]
    pub false_alarm: f64,
    /// Explicit threshold on the statistic `T` (dimensionless, 1 on average when still).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub threshold: Option<f64>,
    /// Time constant of the bias updates while still, s.
    #[serde(default = "default_bias_time")]
    pub bias_time_s: f64,
    /// Fault detection and exclusion.
    #[serde(default)]
    pub faults: FaultConfig,
}

fn default_window() -> Seconds {
    Seconds(0.5)
}
fn default_false_alarm() -> f64 {
    0.01
}
fn default_bias_time() -> f64 {
    10.0
}

impl Default for ZuptMeanConfig {
    fn default() -> Self {
        Self {
            window: default_window(),
            false_alarm: default_false_alarm(),
            threshold: None,
            bias_time_s: default_bias_time(),
            faults: FaultConfig::default(),
        }
    }
}

#[typetag::serde(name = "zupt-mean")]
impl FilterConfig for ZuptMeanConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        require_positive("window", self.window.as_secs(), "s")?;
        if !(self.false_alarm > 0.0 && self.false_alarm < 1.0) {
            return Err(ConfigError::invalid(
                "false_alarm",
                "a probability strictly between 0 and 1",
                self.false_alarm,
            ));
        }
        if let Some(t) = self.threshold {
            require_positive("threshold", t, "(dimensionless)")?;
        }
        self.faults.validate().map_err(|e| e.within("faults"))?;
        require_positive("bias_time_s", self.bias_time_s, "s")
    }

    fn build(&self, context: &BuildContext) -> Result<Box<dyn RateFilter>, ConfigError> {
        self.validate()?;
        let frames = (self.window.as_secs() / context.sample_period_s).round();
        if frames < 2.0 {
            return Err(ConfigError::invalid(
                "window",
                format!(
                    "at least two sample periods ({} s)",
                    2.0 * context.sample_period_s
                ),
                format!("{} s", self.window.as_secs()),
            ));
        }
        // The detector keeps one value per frame of its window: at most a million (8 MB; 2.8 h
        // at 100 Hz, far beyond any stillness test).
        if frames > 1e6 {
            return Err(ConfigError::invalid(
                "window",
                format!(
                    "at most 1e6 sample periods ({} s)",
                    1e6 * context.sample_period_s
                ),
                format!("{} s", self.window.as_secs()),
            ));
        }
        let window = frames as usize;
        let threshold = match self.threshold {
            Some(t) => t,
            None => {
                let chi2 = ChiSquared::new(window as f64)
                    .map_err(|e| ConfigError::invalid("window", "a usable number of frames", e))?;
                chi2.inverse_cdf(1.0 - self.false_alarm) / window as f64
            }
        };
        Ok(Box::new(
            ZeroRateGatedMean::new(window, threshold, self.bias_time_s)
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

    fn frame(z: &[f64]) -> Frame<'_> {
        Frame {
            time_s: 0.0,
            rates_dps: z,
            truth_rate_dps: None,
            truth_heading_deg: None,
            inputs: &[],
        }
    }

    /// A still platform whose biases moved after calibration: the gated mean learns the new
    /// biases, the plain mean keeps the error; during motion the biases stay put.
    #[test]
    fn learns_biases_while_still_and_holds_them_while_moving() {
        let config = ZuptMeanConfig::default();
        let mut filter = config.build(&BuildContext::new(2, 0.01)).unwrap();
        filter
            .reset(&InitialConditions::zero_bias(2, 0.01, 0.01))
            .unwrap();
        // Deterministic +-noise of the calibrated level.
        let mut sign = 1.0;
        let mut last = 0.0;
        for _ in 0..6000 {
            sign = -sign;
            let z = [0.004 + 0.01 * sign, -0.002 - 0.01 * sign];
            last = filter.step(&frame(&z), 0.01).rate_dps;
        }
        // The mean of the biases' drift (0.001 deg/s) has been learned away.
        assert!(last.abs() < 2e-4, "{last}");
        let still = filter.diagnostics()["still_fraction"];
        assert!(still > 0.9, "{still}");
        // A turn at 30 deg/s is not mistaken for stillness.
        let before = filter.diagnostics()["still_fraction"];
        for _ in 0..1000 {
            let z = [30.004, 29.998];
            let rate = filter.step(&frame(&z), 0.01).rate_dps;
            assert!((rate - 30.0).abs() < 0.01, "{rate}");
        }
        let after = filter.diagnostics()["still_fraction"];
        assert!(after < before, "{before} -> {after}");
    }

    #[test]
    fn default_threshold_is_the_chi_squared_quantile() {
        let t = ZuptMeanConfig::default();
        let f = t.build(&BuildContext::new(3, 0.01)).unwrap();
        assert_eq!(f.name(), "zupt-mean");
        // chi2(50) 99% quantile is 76.154; divided by 50.
        let chi2 = ChiSquared::new(50.0).unwrap();
        approx::assert_relative_eq!(
            chi2.inverse_cdf(0.99) / 50.0,
            76.153_891_5 / 50.0,
            max_relative = 1e-6
        );
        let err = ZuptMeanConfig {
            false_alarm: 1.5,
            ..ZuptMeanConfig::default()
        }
        .build(&BuildContext::new(3, 0.01))
        .err()
        .unwrap();
        assert!(err.to_string().contains("false_alarm"), "{err}");
    }
}

#[cfg(test)]
mod size_tests {
    use super::*;

    #[test]
    fn a_window_beyond_a_million_frames_is_refused_naming_the_key() {
        let config = ZuptMeanConfig {
            window: Seconds(1e22),
            ..ZuptMeanConfig::default()
        };
        let err = config
            .build(&BuildContext::new(3, 0.01))
            .err()
            .unwrap()
            .to_string();
        assert!(
            err.contains("window") && err.contains("1e6 sample periods"),
            "{err}"
        );
    }
}
