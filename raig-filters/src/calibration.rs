//! The shared stationary-start calibration: every filter takes its initial per-gyro biases and
//! noise levels from the first `period` of a recording, the same way. The paper takes the period
//! from the Allan-deviation minimum; the default here is 30 s.

use raig_core::{InitialConditions, Recording, Seconds};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// The default averaging period of the stationary calibration, s.
pub const DEFAULT_CALIBRATION_S: f64 = 30.0;

/// A coherence ratio above this marks a calibration segment as moving (see
/// [`CalibrationWarning::Moving`]).
pub const MOVING_RATIO_THRESHOLD: f64 = 3.0;

/// What the gyros are assumed to read during calibration.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CalibrationReference {
    /// The platform is still: each bias is the mean reading.
    #[default]
    Stationary,
    /// The platform moves with a known (ground-truth) rate: each bias is the mean of reading
    /// minus truth. Experiments use it to start every filter from the same footing mid-motion.
    Truth,
}

/// How to calibrate.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationConfig {
    /// Length of the calibration segment (at the start of the recording for `raig filter`).
    pub period: Seconds,
    /// What the gyros read during it.
    #[serde(default)]
    pub reference: CalibrationReference,
}

impl Default for CalibrationConfig {
    fn default() -> Self {
        Self {
            period: Seconds(DEFAULT_CALIBRATION_S),
            reference: CalibrationReference::Stationary,
        }
    }
}

/// A calibration period to suggest for a recording of `duration_s`: 10 s when it is at least
/// twice that, else a third of it (rounded to two significant digits), as a duration.
fn suggested_period(duration_s: f64) -> String {
    if duration_s >= 20.0 {
        return "10s".into();
    }
    let third = duration_s / 3.0;
    if !(third.is_finite() && third > 0.0) {
        return "1s".into();
    }
    let digits = 1 - third.log10().floor() as i32;
    let rounded = (third * 10f64.powi(digits)).round() / 10f64.powi(digits);
    if rounded >= 1.0 {
        format!("{rounded}s")
    } else {
        format!("{}ms", (rounded * 1e3 * 1e6).round() / 1e6)
    }
}

/// Why a calibration could not be made.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum CalibrationError {
    /// The period is not positive.
    #[error("calibration period: expected a positive duration, found {0} s")]
    BadPeriod(f64),
    /// The recording is shorter than the period.
    #[error(
        "calibration period {period_s} s is longer than the recording ({duration_s} s); choose a period of the recording's stationary start, shorter than {duration_s} s (e.g. --calibration {})",
        suggested_period(*.duration_s)
    )]
    TooLong {
        /// Requested period, s.
        period_s: f64,
        /// Recording duration, s.
        duration_s: f64,
    },
    /// Truth-referenced calibration of a recording without truth.
    #[error("calibration against truth needs a truth-rate column; the recording has none")]
    NoTruth,
    /// Too few frames to estimate a spread.
    #[error(
        "calibration period {period_s} s holds {frames} frames; at least 10 are needed to estimate biases and noise"
    )]
    TooFewFrames {
        /// Requested period, s.
        period_s: f64,
        /// Frames in it.
        frames: usize,
    },
}

/// Something suspicious about the calibration segment; the calibration is still made.
#[derive(Clone, Debug, PartialEq)]
pub enum CalibrationWarning {
    /// The array-mean rate wanders far more than its sample-to-sample noise explains: the
    /// platform probably moved during calibration, and the biases absorb that motion.
    Moving {
        /// Standard deviation of the array-mean rate over the segment, deg/s.
        spread_dps: f64,
        /// Its white-noise level estimated from first differences, deg/s.
        noise_dps: f64,
        /// `spread_dps / noise_dps` (about 1 when still).
        ratio: f64,
    },
}

impl std::fmt::Display for CalibrationWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Moving {
                spread_dps,
                noise_dps,
                ratio,
            } => write!(
                f,
                "the calibration segment does not look stationary: the array-mean rate spreads \
                 {spread_dps:.4} deg/s, {ratio:.1} times its sample noise of {noise_dps:.4} deg/s; \
                 the platform probably moved, so the biases include motion (use a shorter \
                 --calibration that ends before the motion starts)"
            ),
        }
    }
}

/// The outcome of a stationary calibration.
#[derive(Clone, Debug, PartialEq)]
pub struct Calibration {
    /// Initial biases (the per-gyro mean over the segment) and noise (per-gyro standard
    /// deviation), deg/s, plus the recording's nominal sample period.
    pub initial: InitialConditions,
    /// Frames in the segment.
    pub frames: usize,
    /// Length of the segment actually used, s.
    pub period_s: f64,
    /// Anything suspicious, for the caller to show.
    pub warnings: Vec<CalibrationWarning>,
}

impl Calibration {
    /// Calibrate from the frames in the first `period_s` of `recording`.
    pub fn from_recording(
        recording: &Recording,
        config: &CalibrationConfig,
    ) -> Result<Self, CalibrationError> {
        let period_s = config.period.as_secs();
        if !(period_s.is_finite() && period_s > 0.0) {
            return Err(CalibrationError::BadPeriod(period_s));
        }
        let sample_period_s = recording.sample_period_s().unwrap_or(f64::NAN);
        // A period equal to the duration up to one sample still fits.
        if period_s > recording.duration_s() + sample_period_s.max(0.0) || recording.len() < 2 {
            return Err(CalibrationError::TooLong {
                period_s,
                duration_s: recording.duration_s(),
            });
        }
        let frames = recording.index_after(period_s);
        let mut calibration = Self::from_segment(recording, 0..frames, config.reference)?;
        calibration.period_s = period_s;
        Ok(calibration)
    }

    /// Calibrate from the frames in `range` of `recording` (used by experiments, which start
    /// runs anywhere in a long recording). Needs at least 10 frames.
    pub fn from_segment(
        recording: &Recording,
        range: std::ops::Range<usize>,
        reference: CalibrationReference,
    ) -> Result<Self, CalibrationError> {
        let frames = range.len();
        let period_s = match (
            recording.time_s().get(range.start),
            recording.time_s().get(range.end.saturating_sub(1)),
        ) {
            (Some(a), Some(b)) => b - a + recording.sample_period_s().unwrap_or(0.0),
            _ => 0.0,
        };
        if frames < 10 || range.end > recording.len() {
            return Err(CalibrationError::TooFewFrames { period_s, frames });
        }
        let n = recording.n_gyros();
        let rates = &recording.rates_dps()[range.start * n..range.end * n];
        let truth = match reference {
            CalibrationReference::Stationary => None,
            CalibrationReference::Truth => Some(
                &recording
                    .truth_rate_dps()
                    .ok_or(CalibrationError::NoTruth)?[range.clone()],
            ),
        };
        // Against truth, each gyro is fitted as z = gain * truth + bias, so a scale-factor
        // error does not leak into the bias when the platform moves during calibration; with
        // too little motion to fit a gain (truth spread below 1 deg/s) the gain is taken as 1.
        let (truth_mean, truth_var) = truth.map_or((0.0, 0.0), |t| {
            let m = t.iter().sum::<f64>() / frames as f64;
            (
                m,
                t.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / frames as f64,
            )
        });
        let fit_gain = truth_var > 1.0;
        let truth_at = |k: usize| truth.map_or(0.0, |t| t[k]);
        let mut mean_z = vec![0.0; n];
        for frame in rates.chunks_exact(n) {
            for (m, r) in mean_z.iter_mut().zip(frame) {
                *m += r;
            }
        }
        mean_z.iter_mut().for_each(|m| *m /= frames as f64);
        let gain: Vec<f64> = if fit_gain {
            let mut cov = vec![0.0; n];
            for (k, frame) in rates.chunks_exact(n).enumerate() {
                let dt = truth_at(k) - truth_mean;
                for ((c, r), m) in cov.iter_mut().zip(frame).zip(&mean_z) {
                    *c += (r - m) * dt;
                }
            }
            cov.iter().map(|c| c / frames as f64 / truth_var).collect()
        } else {
            vec![1.0; n]
        };
        let mean: Vec<f64> = mean_z
            .iter()
            .zip(&gain)
            .map(|(m, g)| m - g * truth_mean)
            .collect();
        let mut var = vec![0.0; n];
        let mut residuals_dps = Vec::with_capacity(rates.len());
        for (k, frame) in rates.chunks_exact(n).enumerate() {
            for (((v, r), m), g) in var.iter_mut().zip(frame).zip(&mean).zip(&gain) {
                let e = r - g * truth_at(k) - m;
                *v += e * e;
                residuals_dps.push(e);
            }
        }
        let noise_std_dps: Vec<f64> = var
            .iter()
            .map(|v| (v / (frames - 1) as f64).sqrt())
            .collect();
        let warnings = match reference {
            CalibrationReference::Stationary => moving_check(rates, n).into_iter().collect(),
            CalibrationReference::Truth => Vec::new(),
        };
        Ok(Self {
            initial: InitialConditions {
                biases_dps: mean,
                noise_std_dps,
                sample_period_s: recording.sample_period_s().unwrap_or(f64::NAN),
                residuals_dps,
            },
            frames,
            period_s,
            warnings,
        })
    }
}

/// Compare the spread of the array-mean rate with its white noise, estimated from first
/// differences (which smooth motion barely touches): for a still platform the two agree.
fn moving_check(rates: &[f64], n: usize) -> Option<CalibrationWarning> {
    let array_mean: Vec<f64> = rates
        .chunks_exact(n)
        .map(|f| f.iter().sum::<f64>() / n as f64)
        .collect();
    let len = array_mean.len() as f64;
    let mu = array_mean.iter().sum::<f64>() / len;
    let spread_dps =
        (array_mean.iter().map(|x| (x - mu) * (x - mu)).sum::<f64>() / (len - 1.0)).sqrt();
    let diff_var = array_mean
        .windows(2)
        .map(|w| (w[1] - w[0]) * (w[1] - w[0]))
        .sum::<f64>()
        / (len - 1.0);
    let noise_dps = (diff_var / 2.0).sqrt();
    if spread_dps == 0.0 {
        return None;
    }
    // A quantised, noise-free signal can have zero differences almost everywhere.
    let ratio = if noise_dps > 0.0 {
        spread_dps / noise_dps
    } else {
        f64::INFINITY
    };
    (ratio > MOVING_RATIO_THRESHOLD).then_some(CalibrationWarning::Moving {
        spread_dps,
        noise_dps,
        ratio,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use raig_core::Metadata;

    /// Deterministic pseudo-noise in [-0.5, 0.5) (a small LCG: no dependency needed here).
    fn noise(state: &mut u64) -> f64 {
        *state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*state >> 11) as f64 / (1u64 << 53) as f64) - 0.5
    }

    fn recording(motion: impl Fn(f64) -> f64) -> Recording {
        let names = vec!["a".to_string(), "b".to_string()];
        let mut rec = Recording::new(names, Metadata::default()).unwrap();
        let mut state = 7;
        for k in 0..6000 {
            let t = k as f64 * 0.01;
            let rates = [
                0.3 + motion(t) + 0.1 * noise(&mut state),
                -0.2 + motion(t) + 0.1 * noise(&mut state),
            ];
            rec.push_frame(t, &rates, None, None).unwrap();
        }
        rec
    }

    #[test]
    fn still_segment_gives_biases_and_noise() {
        let rec = recording(|_| 0.0);
        let cal = Calibration::from_recording(&rec, &CalibrationConfig::default()).unwrap();
        assert_eq!(cal.frames, 3000);
        approx::assert_abs_diff_eq!(cal.initial.biases_dps[0], 0.3, epsilon = 0.005);
        approx::assert_abs_diff_eq!(cal.initial.biases_dps[1], -0.2, epsilon = 0.005);
        // Uniform noise of width 0.1 has standard deviation 0.1/sqrt(12).
        let expected = 0.1 / 12f64.sqrt();
        for s in &cal.initial.noise_std_dps {
            approx::assert_relative_eq!(*s, expected, max_relative = 0.05);
        }
        assert!(cal.warnings.is_empty(), "{:?}", cal.warnings);
    }

    #[test]
    fn moving_segment_is_flagged() {
        let rec = recording(|t| 5.0 * (t * 0.5).sin());
        let cal = Calibration::from_recording(&rec, &CalibrationConfig::default()).unwrap();
        assert_eq!(cal.warnings.len(), 1);
        let text = cal.warnings[0].to_string();
        assert!(text.contains("does not look stationary"), "{text}");
    }

    #[test]
    fn impossible_periods_are_refused() {
        let rec = recording(|_| 0.0);
        let too_long = CalibrationConfig {
            period: Seconds(120.0),
            ..CalibrationConfig::default()
        };
        let err = Calibration::from_recording(&rec, &too_long).unwrap_err();
        assert!(
            err.to_string().contains("longer than the recording"),
            "{err}"
        );
        let tiny = CalibrationConfig {
            period: Seconds(0.05),
            ..CalibrationConfig::default()
        };
        let err = Calibration::from_recording(&rec, &tiny).unwrap_err();
        assert!(matches!(
            err,
            CalibrationError::TooFewFrames { frames: 5, .. }
        ));
        let zero = CalibrationConfig {
            period: Seconds(0.0),
            ..CalibrationConfig::default()
        };
        assert!(Calibration::from_recording(&rec, &zero).is_err());
    }
}
