//! An attitude filter on the fused body rates and an array's specific force: the one frame
//! loop ([`AttitudeRun`]) behind `raig filter --attitude NAME`, batch and online alike.

use raig_core::attitude::Quaternion;
use raig_core::config::AttitudeConfig;
use raig_core::{AttitudeEstimate, AttitudeFilter, RateSampling};
use raig_io::array::SpecificForce;
use thiserror::Error;

/// Why an attitude filter cannot run.
#[derive(Debug, Error)]
pub enum AttitudeRunError {
    /// Its config does not build (the message names the key).
    #[error("attitude filter: {0}")]
    Config(#[from] raig_core::ConfigError),
    /// The specific force does not cover the fused frames.
    #[error(
        "attitude filter: the specific force has {force} samples from t = {force_start_s} s, the fused rates {rates} frames from t = {rates_start_s} s: expected one sample per fused frame, at the same times"
    )]
    Frames {
        /// Samples of specific force.
        force: usize,
        /// Its first time, s.
        force_start_s: f64,
        /// Fused frames.
        rates: usize,
        /// Their first time, s.
        rates_start_s: f64,
    },
    /// No frame of the calibration segment has a usable specific force.
    #[error(
        "attitude filter: no finite specific force in the calibration segment to take the initial tilt from"
    )]
    NoInitialForce,
}

/// An attitude filter stepped frame by frame on fused body rates (deg/s) and the specific
/// force (m/s^2), with the rate integration rule of the heading's (`RateSampling`): each step
/// turns by the mean of its two ends' rates (instantaneous samples) or by the rate logged at
/// its end (interval means). A step whose rates reach an axis's full scale (less the fault
/// monitor's default `saturation_margin`, as [`crate::score::saturated_samples`] counts) is
/// passed to the filter as clipped.
pub struct AttitudeRun {
    filter: Box<dyn AttitudeFilter>,
    sampling: RateSampling,
    previous: Option<(f64, [f64; 3], bool)>,
    initial_force_mps2: [f64; 3],
    clip_limit_dps: [f64; 3],
}

impl AttitudeRun {
    /// The filter of `config` for frames `sample_period_s` apart, started at rest on
    /// `initial_force_mps2` (the mean specific force of the stationary calibration segment),
    /// for gyros of full scale `full_scale_dps` on body x, y and z (deg/s; `None`: not known,
    /// no rate counts as clipped).
    pub fn new(
        config: &dyn AttitudeConfig,
        sample_period_s: f64,
        sampling: RateSampling,
        initial_force_mps2: [f64; 3],
        full_scale_dps: [Option<f64>; 3],
    ) -> Result<Self, AttitudeRunError> {
        let mut filter = config.build(sample_period_s)?;
        filter.reset(initial_force_mps2);
        let faults = raig_filters::FaultConfig::default();
        Ok(Self {
            filter,
            sampling,
            previous: None,
            initial_force_mps2,
            clip_limit_dps: full_scale_dps.map(|f| match f {
                Some(f) if f.is_finite() && f > 0.0 => faults.saturation_limit_dps(f),
                _ => f64::INFINITY,
            }),
        })
    }

    /// The registered name of the filter.
    pub fn name(&self) -> &str {
        self.filter.name()
    }

    /// The frame at `time_s`: the estimate there. The first frame is the start (the initial
    /// tilt, heading 0); a frame whose time does not advance is not integrated.
    pub fn push(
        &mut self,
        time_s: f64,
        rate_dps: [f64; 3],
        specific_force_mps2: [f64; 3],
    ) -> AttitudeEstimate {
        let clipped = (0..3).any(|i| rate_dps[i].abs() >= self.clip_limit_dps[i]);
        let estimate = match self.previous {
            Some((t_prev, prev, prev_clipped)) => {
                let (rate, clipped) = match self.sampling {
                    RateSampling::Instantaneous => (
                        [0, 1, 2].map(|i| 0.5 * (prev[i] + rate_dps[i])),
                        clipped || prev_clipped,
                    ),
                    RateSampling::IntervalMean => (rate_dps, clipped),
                };
                self.filter
                    .step(time_s - t_prev, rate, specific_force_mps2, clipped)
            }
            None => self
                .filter
                .step(0.0, [0.0; 3], self.initial_force_mps2, false),
        };
        self.previous = Some((time_s, rate_dps, clipped));
        estimate
    }
}

/// The mean of the finite samples of `force` (m/s^2): the initial specific force of a body at
/// rest over them.
pub fn mean_force(force: &[[f64; 3]]) -> Result<[f64; 3], AttitudeRunError> {
    let mut sum = [0.0; 3];
    let mut n = 0usize;
    for f in force.iter().filter(|f| f.iter().all(|v| v.is_finite())) {
        for (s, v) in sum.iter_mut().zip(f) {
            *s += v;
        }
        n += 1;
    }
    if n == 0 {
        return Err(AttitudeRunError::NoInitialForce);
    }
    Ok(sum.map(|s| s / n as f64))
}

/// The estimates of `config` over whole series: fused rates `rate_dps` (x, y, z) at `time_s`
/// and the array's specific force `force` (its mean over the IMUs; a recording's every
/// frame, in which the fused frames are found by time), the initial tilt from the force's
/// first `calibration_frames` samples, for gyros of full scale `full_scale_dps` (see
/// [`AttitudeRun::new`]).
#[allow(clippy::too_many_arguments)]
pub fn run_attitude(
    config: &dyn AttitudeConfig,
    time_s: &[f64],
    rate_dps: [&[f64]; 3],
    force: &SpecificForce,
    calibration_frames: usize,
    sample_period_s: f64,
    sampling: RateSampling,
    full_scale_dps: [Option<f64>; 3],
) -> Result<(String, Vec<AttitudeEstimate>), AttitudeRunError> {
    let (force_time_s, force_mps2) = (&force.time_s, &force.mean_mps2);
    let mismatch = || AttitudeRunError::Frames {
        force: force_time_s.len(),
        force_start_s: force_time_s.first().copied().unwrap_or(f64::NAN),
        rates: time_s.len(),
        rates_start_s: time_s.first().copied().unwrap_or(f64::NAN),
    };
    // The fused frames are the recording's from some frame on (`--after-calibration`).
    let offset = match time_s.first() {
        Some(t0) => force_time_s
            .iter()
            .position(|t| t == t0)
            .ok_or_else(mismatch)?,
        None => 0,
    };
    if force_time_s.len() != force_mps2.len()
        || force_time_s.len() < offset + time_s.len()
        || force_time_s[offset..offset + time_s.len()] != *time_s
    {
        return Err(mismatch());
    }
    let initial = mean_force(&force_mps2[..calibration_frames.min(force_mps2.len())])?;
    let mut run = AttitudeRun::new(config, sample_period_s, sampling, initial, full_scale_dps)?;
    let estimates = time_s
        .iter()
        .enumerate()
        .map(|(k, &t)| run.push(t, rate_dps.map(|r| r[k]), force_mps2[offset + k]))
        .collect();
    Ok((run.name().to_string(), estimates))
}

/// What an attitude run's frames were ([`AttitudeCounts::add`] one estimate at a time).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct AttitudeCounts {
    /// Frames estimated.
    pub frames: usize,
    /// Frames at which the specific force was used.
    pub accel_used: usize,
    /// Frames at which the body was taken to be at rest.
    pub rest: usize,
    /// Frames at which the tilt was being re-acquired after rates at full scale.
    pub recovering: usize,
}

impl AttitudeCounts {
    /// Count one more frame's estimate.
    pub fn add(&mut self, e: &AttitudeEstimate) {
        self.frames += 1;
        self.accel_used += usize::from(e.accel_used);
        self.rest += usize::from(e.rest);
        self.recovering += usize::from(e.recovering);
    }

    /// The counts of `estimates`.
    pub fn of(estimates: &[AttitudeEstimate]) -> Self {
        let mut counts = Self::default();
        for e in estimates {
            counts.add(e);
        }
        counts
    }
}

/// The quaternions of `estimates`.
pub fn quaternions(estimates: &[AttitudeEstimate]) -> Vec<Quaternion> {
    estimates.iter().map(|e| e.q).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Which frames start the filter's re-acquisition: a rate within the fault monitor's 1%
    /// of its axis's full scale, on that axis alone; none when the scale is not known.
    #[test]
    fn rates_at_full_scale_are_passed_as_clipped() {
        let config = crate::registry::attitude_config("6d").unwrap();
        let recovering = |full_scale_dps: [Option<f64>; 3], rate_dps: [f64; 3]| {
            let mut run = AttitudeRun::new(
                config.as_ref(),
                0.01,
                RateSampling::IntervalMean,
                [0.0, 0.0, 9.8],
                full_scale_dps,
            )
            .unwrap();
            run.push(0.0, [0.0; 3], [0.0, 0.0, 9.8]);
            run.push(0.01, rate_dps, [0.0, 0.0, 9.8]).recovering
        };
        let z_only = [None, None, Some(2000.0)];
        assert!(recovering(z_only, [0.0, 0.0, -1985.0]));
        assert!(!recovering(z_only, [0.0, 0.0, 1975.0]));
        assert!(!recovering(z_only, [5000.0, 0.0, 0.0]));
        assert!(!recovering([None; 3], [0.0, 0.0, 2000.0]));
    }
}
