//! Fusing a recording: choose a filter config (by name, motion model, TOML text, overrides),
//! calibrate on the stationary start, build and run the filter. The one pipeline behind
//! `raig filter` and the Python package's `raig.filter` / `raig.Filter`.

use raig_core::attitude::Axis;
use raig_core::config::{BuildContext, FilterConfig, apply_overrides, from_toml_str};
use raig_core::heading::{heading_change_deg, signed_heading_error_deg};
use raig_core::{
    ConfigError, Frame, RateEstimate, RateFilter, RateSampling, Recording, ResetError, Seconds,
    Smoothing, SmoothingError,
};
use raig_filters::{
    Calibration, CalibrationConfig, CalibrationError, FilterOutput, run_filter_range, smooth_output,
};
use thiserror::Error;

use crate::registry;

/// Why a recording could not be fused.
#[derive(Debug, Error)]
pub enum FuseError {
    /// The filter name, motion model or their combination is not known.
    #[error("{0}")]
    Name(String),
    /// The filter config (TOML text or an override) is wrong; the message names the key.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The calibration segment cannot be used.
    #[error(transparent)]
    Calibration(#[from] CalibrationError),
    /// A nominal sample period that is not a positive finite number.
    #[error("sample_period_s: expected a positive finite period in s, found {0}")]
    SamplePeriod(f64),
    /// A full scale that is not a positive finite rate.
    #[error("full_scale_dps: expected a positive finite rate in deg/s, found {0}")]
    FullScale(f64),
    /// The filter cannot start from the calibration.
    #[error("filter `{filter}`")]
    Reset {
        /// The filter's name.
        filter: String,
        /// What the filter refused.
        #[source]
        source: ResetError,
    },
    /// The offline pass (`--smooth`) cannot run.
    #[error("--smooth")]
    Smoothing(#[source] SmoothingError),
    /// Body axes whose fused frames differ (they share one recording's times).
    #[error(
        "body axis {axis}: its fused frames differ from the first axis's (frames per axis: {frames:?})"
    )]
    AxisFrames {
        /// The first axis that differs.
        axis: Axis,
        /// Frames per axis.
        frames: Vec<usize>,
    },
    /// Attitude estimates that are not one per fused frame.
    #[error("attitude filter: {estimates} estimates for {frames} fused frames")]
    AttitudeFrames {
        /// Estimates given.
        estimates: usize,
        /// Fused frames.
        frames: usize,
    },
}

/// How the filter is chosen: the CLI's `--filter`, `--motion`, `--config` and `--set`.
#[derive(Clone, Debug, Default)]
pub struct FilterChoice<'a> {
    /// A registry name (`mean`, `hmm`, ...; see [`registry::FILTERS`]).
    pub name: &'a str,
    /// The hmm filter's motion model: `zero-velocity`, `uninformative` or `learned:PATH`.
    pub motion: Option<&'a str>,
    /// A full filter config as TOML text and where it came from (a path, `<string>`); it
    /// replaces `name` and `motion`.
    pub toml: Option<(&'a str, &'a str)>,
    /// `key=value` overrides applied last.
    pub overrides: &'a [String],
}

impl FilterChoice<'_> {
    /// The config this choice describes, validated.
    pub fn config(&self) -> Result<Box<dyn FilterConfig>, FuseError> {
        raig_filters::link_registered_configs();
        let config: Box<dyn FilterConfig> = match (self.toml, self.motion) {
            (Some((_, origin)), Some(motion)) => {
                return Err(FuseError::Name(format!(
                    "--motion {motion} conflicts with the config {origin}: set the motion model there (`[motion]`)"
                )));
            }
            (Some((text, origin)), None) => from_toml_str(text, origin)?,
            (None, Some(motion)) => {
                registry::hmm_with_motion(self.name, motion).map_err(FuseError::Name)?
            }
            (None, None) => registry::filter_config(self.name).map_err(FuseError::Name)?,
        };
        if self.overrides.is_empty() {
            Ok(config)
        } else {
            Ok(apply_overrides(&config, self.overrides)?)
        }
    }
}

/// A filter built for a recording's array and the calibration it starts from ([`prepare`]
/// returns it reset, ready to step).
pub struct Prepared {
    /// The stationary calibration the filter starts from.
    pub calibration: Calibration,
    /// The filter.
    pub filter: Box<dyn RateFilter>,
    /// The full scale the filter was built with, deg/s (given, or detected from clipping).
    pub full_scale_dps: Option<f64>,
}

/// The sensors' range a filter is built for: the full scale given (`--full-scale`) or, when
/// none is, the recording's clipping level when it is obviously clipped
/// ([`Recording::clipping_level_dps`]); and the rate range to cover (the full scale when there
/// is one, else the largest plausible reading: readings beyond
/// [`raig_core::PLAUSIBLE_RATE_DPS`] are faults of their gyro at their frame, excluded by the
/// filters, and size nothing).
pub fn sensor_range(
    recording: &Recording,
    full_scale_dps: Option<f64>,
) -> (Option<f64>, Option<f64>) {
    let (max_abs, clipping) = recording.rate_extremes_dps();
    (full_scale_dps.or(clipping), max_abs)
}

/// A full scale that is not a positive finite rate.
fn check_full_scale(full_scale_dps: Option<f64>) -> Result<(), FuseError> {
    match full_scale_dps {
        Some(f) if !(f.is_finite() && f > 0.0) => Err(FuseError::FullScale(f)),
        _ => Ok(()),
    }
}

/// Which frames [`fuse_observed`] runs the filter over.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum FuseFrames {
    /// Every frame, the calibration segment included (heading 0 at the first frame).
    #[default]
    All,
    /// Only the frames after the calibration segment (heading 0 where it ends): what an
    /// experiment's run does with its calibration and integration period.
    AfterCalibration,
}

/// Build `config` for `recording`'s array and range ([`sensor_range`]) at the calibration's
/// sample period, not yet reset: the one place a filter is made for data, used by `raig
/// filter`, the Python package and every experiment run.
pub fn build_calibrated(
    config: &dyn FilterConfig,
    recording: &Recording,
    calibration: &Calibration,
    full_scale_dps: Option<f64>,
) -> Result<(Box<dyn RateFilter>, Option<f64>), FuseError> {
    check_full_scale(full_scale_dps)?;
    let (full_scale, range) = sensor_range(recording, full_scale_dps);
    let filter = build_in_range(
        config,
        (recording.n_gyros(), recording.input_names()),
        calibration,
        full_scale,
        range,
    )?;
    Ok((filter, full_scale))
}

/// Build `config` for `n_gyros` gyros and a recording of the inputs `input_names` at the
/// calibration's sample period, for a sensor range
/// already read off ([`sensor_range`]: `full_scale_dps`, and the rate range `range_dps` to
/// cover), not yet reset. [`build_calibrated`] reads the range off the recording; an
/// experiment case reads it once for all the filters it compares.
pub fn build_in_range(
    config: &dyn FilterConfig,
    (n_gyros, input_names): (usize, &[String]),
    calibration: &Calibration,
    full_scale_dps: Option<f64>,
    range_dps: Option<f64>,
) -> Result<Box<dyn RateFilter>, FuseError> {
    let context = BuildContext::new(n_gyros, calibration.initial.sample_period_s)
        .with_range(full_scale_dps, range_dps)
        .with_inputs(input_names.to_vec());
    Ok(config.build(&context)?)
}

/// Calibrate on the first `calibration` of `recording` (which may hold only the calibration
/// frames) and build `config` for it ([`build_calibrated`]), not yet reset. The nominal
/// sample period is the recording's median spacing unless `sample_period_s` gives it.
fn calibrate_and_build(
    config: &dyn FilterConfig,
    recording: &Recording,
    calibration: Seconds,
    sample_period_s: Option<f64>,
    full_scale_dps: Option<f64>,
) -> Result<Prepared, FuseError> {
    check_full_scale(full_scale_dps)?;
    let mut calibration = Calibration::from_recording(
        recording,
        &CalibrationConfig {
            period: calibration,
            ..CalibrationConfig::default()
        },
    )?;
    if let Some(dt) = sample_period_s {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(FuseError::SamplePeriod(dt));
        }
        calibration.initial.sample_period_s = dt;
    }
    let (filter, full_scale) = build_calibrated(config, recording, &calibration, full_scale_dps)?;
    Ok(Prepared {
        calibration,
        filter,
        full_scale_dps: full_scale,
    })
}

/// [`calibrate_and_build`], then reset the filter from the calibration: ready to step frame by
/// frame (the streaming path; [`fuse`] leaves the reset to `run_filter`).
pub fn prepare(
    config: &dyn FilterConfig,
    recording: &Recording,
    calibration: Seconds,
    sample_period_s: Option<f64>,
    full_scale_dps: Option<f64>,
) -> Result<Prepared, FuseError> {
    if let Some(smoothing) = config.smoothing() {
        return Err(FuseError::Smoothing(SmoothingError::Streaming {
            smoothing,
        }));
    }
    let mut prepared = calibrate_and_build(
        config,
        recording,
        calibration,
        sample_period_s,
        full_scale_dps,
    )?;
    prepared
        .filter
        .reset(&prepared.calibration.initial)
        .map_err(|source| FuseError::Reset {
            filter: prepared.filter.name().to_string(),
            source,
        })?;
    Ok(prepared)
}

/// A fused recording: the filter's output and what it started from.
pub struct Fused {
    /// The calibration.
    pub calibration: Calibration,
    /// The filter's name.
    pub filter_name: String,
    /// Rate, heading, std and diagnostics per frame.
    pub output: FilterOutput,
    /// The full scale the filter was built with, deg/s (given, or detected from clipping).
    pub full_scale_dps: Option<f64>,
}

/// The truth's heading change over the frames `output` covers (the recording's last
/// `output.heading_deg.len()`: all of them, or those after the calibration) and the
/// estimate's final heading minus it, deg (the estimate starts at 0 on the output's first
/// frame); `None` when the recording has no truth heading or the output is empty.
pub fn final_heading_error(recording: &Recording, output: &FilterOutput) -> Option<(f64, f64)> {
    let truth = recording.truth_heading_deg()?;
    let estimate = *output.heading_deg.last()?;
    let first = truth.len().checked_sub(output.heading_deg.len())?;
    let change = heading_change_deg(truth, first, truth.len().checked_sub(1)?);
    Some((change, signed_heading_error_deg(estimate, change)))
}

/// Calibrate, build and run `config` over the `frames` of `recording` (sensors of
/// `full_scale_dps`, or the detected clipping level when `None`), calling
/// `observe(frame_index, frame, estimate, filter)` after every step of the forward pass; with
/// `smoothing`, the output is then the offline pass's.
#[allow(clippy::too_many_arguments)]
pub fn fuse_observed<O>(
    config: &dyn FilterConfig,
    recording: &Recording,
    calibration: Seconds,
    sampling: RateSampling,
    full_scale_dps: Option<f64>,
    frames: FuseFrames,
    smoothing: Option<Smoothing>,
    observe: O,
) -> Result<Fused, FuseError>
where
    O: FnMut(usize, &Frame<'_>, &RateEstimate, &Box<dyn RateFilter>),
{
    let Prepared {
        calibration,
        mut filter,
        full_scale_dps,
    } = calibrate_and_build(config, recording, calibration, None, full_scale_dps)?;
    let filter_name = filter.name().to_string();
    let smoothing = smoothing.or_else(|| config.smoothing());
    if smoothing.is_some() {
        filter.enable_smoothing().map_err(FuseError::Smoothing)?;
    }
    let start = match frames {
        FuseFrames::All => 0,
        FuseFrames::AfterCalibration => calibration.frames,
    };
    let output = run_filter_range(
        &mut filter,
        recording,
        start..recording.len(),
        &calibration.initial,
        sampling,
        observe,
    )
    .map_err(|source| FuseError::Reset {
        filter: filter_name.clone(),
        source,
    })?;
    let mut output = output;
    if let Some(smoothing) = smoothing {
        smooth_output(&filter, &mut output, sampling, smoothing).map_err(FuseError::Smoothing)?;
    }
    Ok(Fused {
        calibration,
        filter_name,
        output,
        full_scale_dps,
    })
}

/// [`fuse_observed`] over every frame, without an observer.
pub fn fuse(
    config: &dyn FilterConfig,
    recording: &Recording,
    calibration: Seconds,
    sampling: RateSampling,
    full_scale_dps: Option<f64>,
) -> Result<Fused, FuseError> {
    fuse_observed(
        config,
        recording,
        calibration,
        sampling,
        full_scale_dps,
        FuseFrames::All,
        None,
        |_, _, _, _| {},
    )
}
