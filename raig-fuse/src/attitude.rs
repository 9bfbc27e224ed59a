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
/// its end (interval means).
pub struct AttitudeRun {
    filter: Box<dyn AttitudeFilter>,
    sampling: RateSampling,
    previous: Option<(f64, [f64; 3])>,
    initial_force_mps2: [f64; 3],
}

impl AttitudeRun {
    /// The filter of `config` for frames `sample_period_s` apart, started at rest on
    /// `initial_force_mps2` (the mean specific force of the stationary calibration segment).
    pub fn new(
        config: &dyn AttitudeConfig,
        sample_period_s: f64,
        sampling: RateSampling,
        initial_force_mps2: [f64; 3],
    ) -> Result<Self, AttitudeRunError> {
        let mut filter = config.build(sample_period_s)?;
        filter.reset(initial_force_mps2);
        Ok(Self {
            filter,
            sampling,
            previous: None,
            initial_force_mps2,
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
        let estimate = match self.previous {
            Some((t_prev, prev)) => {
                let rate = match self.sampling {
                    RateSampling::Instantaneous => [0, 1, 2].map(|i| 0.5 * (prev[i] + rate_dps[i])),
                    RateSampling::IntervalMean => rate_dps,
                };
                self.filter.step(time_s - t_prev, rate, specific_force_mps2)
            }
            None => self.filter.step(0.0, [0.0; 3], self.initial_force_mps2),
        };
        self.previous = Some((time_s, rate_dps));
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
/// first `calibration_frames` samples.
pub fn run_attitude(
    config: &dyn AttitudeConfig,
    time_s: &[f64],
    rate_dps: [&[f64]; 3],
    force: &SpecificForce,
    calibration_frames: usize,
    sample_period_s: f64,
    sampling: RateSampling,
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
    let mut run = AttitudeRun::new(config, sample_period_s, sampling, initial)?;
    let estimates = time_s
        .iter()
        .enumerate()
        .map(|(k, &t)| run.push(t, rate_dps.map(|r| r[k]), force_mps2[offset + k]))
        .collect();
    Ok((run.name().to_string(), estimates))
}

/// The quaternions of `estimates`.
pub fn quaternions(estimates: &[AttitudeEstimate]) -> Vec<Quaternion> {
    estimates.iter().map(|e| e.q).collect()
}
