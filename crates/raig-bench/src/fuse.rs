//! Fusing a recording: choose a filter config (by name, motion model, TOML text, overrides),
//! calibrate on the stationary start, build and run the filter. The one pipeline behind
//! `raig filter` and the Python package's `raig.filter` / `raig.Filter`; and the table of a
//! multi-axis run (body rates, per-axis angles, attitude).

use raig_core::attitude::{Attitude, Axis, Quaternion, integrate_attitude, rpy_deg};
use raig_core::config::{BuildContext, FilterConfig, apply_overrides, from_toml_str};
use raig_core::{
    ConfigError, Frame, RateEstimate, RateFilter, RateSampling, Recording, ResetError, Seconds,
    Smoothing, SmoothingError,
};
use raig_filters::{
    Calibration, CalibrationConfig, CalibrationError, FilterOutput, FrameLoop, run_filter_range,
    smooth_output,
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
    let filter = build_in_range(config, recording.n_gyros(), calibration, full_scale, range)?;
    Ok((filter, full_scale))
}

/// Build `config` for `n_gyros` gyros at the calibration's sample period, for a sensor range
/// already read off ([`sensor_range`]: `full_scale_dps`, and the rate range `range_dps` to
/// cover), not yet reset. [`build_calibrated`] reads the range off the recording; an
/// experiment case reads it once for all the filters it compares.
pub fn build_in_range(
    config: &dyn FilterConfig,
    n_gyros: usize,
    calibration: &Calibration,
    full_scale_dps: Option<f64>,
    range_dps: Option<f64>,
) -> Result<Box<dyn RateFilter>, FuseError> {
    let context = BuildContext::new(n_gyros, calibration.initial.sample_period_s)
        .with_range(full_scale_dps, range_dps);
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
    let change = truth.last()? - truth[first];
    Some((change, estimate - change))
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

/// The output columns `raig filter` writes, in order: `t_s`, `rate_dps`, `heading_deg` and,
/// when the filter reports one at every step, `rate_std_dps`.
pub fn output_columns(output: &FilterOutput) -> (Vec<&'static str>, Vec<&[f64]>) {
    let names = output_column_names(output.rate_std_dps.is_some());
    let mut columns: Vec<&[f64]> = vec![&output.time_s, &output.rate_dps, &output.heading_deg];
    if let Some(std) = &output.rate_std_dps {
        columns.push(std);
    }
    (names, columns)
}

/// The names of [`output_columns`] (and of a streamed one-axis run's rows), in order.
pub fn output_column_names(with_std: bool) -> Vec<&'static str> {
    let mut names = vec!["t_s", "rate_dps", "heading_deg"];
    if with_std {
        names.push("rate_std_dps");
    }
    names
}

/// The columns of a multi-axis `raig filter`, in order (the one home of the layout): `t_s`,
/// then per axis `rate_{a}_dps`, `rate_std_{a}_dps` (where its filter has one) and
/// `angle_{a}_deg` (its rate integrated alone), and with all three axes the attitude `q_w,
/// q_x, q_y, q_z` and `roll_deg, pitch_deg, yaw_deg`.
pub fn axes_column_names(axes: &[Axis], with_std: &[bool]) -> Vec<String> {
    let mut names = vec!["t_s".to_string()];
    for (axis, &std) in axes.iter().zip(with_std) {
        names.push(format!("rate_{axis}_dps"));
        if std {
            names.push(format!("rate_std_{axis}_dps"));
        }
        names.push(format!("angle_{axis}_deg"));
    }
    if has_all_axes(axes) {
        names.extend(
            [
                "q_w",
                "q_x",
                "q_y",
                "q_z",
                "roll_deg",
                "pitch_deg",
                "yaw_deg",
            ]
            .map(String::from),
        );
    }
    names
}

fn has_all_axes(axes: &[Axis]) -> bool {
    Axis::ALL.iter().all(|a| axes.contains(a))
}

/// One multi-axis row in [`axes_column_names`]' order into `row` (cleared first): the time,
/// per axis (rate, std where it has one, angle), and the attitude where given.
fn axes_row(
    row: &mut Vec<f64>,
    time_s: f64,
    per_axis: &[(f64, Option<f64>, f64)],
    attitude: Option<Quaternion>,
) {
    row.clear();
    row.push(time_s);
    for &(rate, std, angle) in per_axis {
        row.push(rate);
        row.extend(std);
        row.push(angle);
    }
    if let Some(q) = attitude {
        row.extend(q);
        row.extend(rpy_deg(q));
    }
}

/// The columns of a multi-axis `raig filter` ([`axes_column_names`]) from each axis's output:
/// the attitude is the exact quaternion exponential per step, identity at the first frame.
pub fn axes_columns(
    outputs: &[(Axis, FilterOutput)],
    sampling: RateSampling,
) -> Result<Vec<(String, Vec<f64>)>, FuseError> {
    let Some((_, first)) = outputs.first() else {
        return Ok(Vec::new());
    };
    if let Some((axis, _)) = outputs.iter().find(|(_, o)| o.time_s != first.time_s) {
        return Err(FuseError::AxisFrames {
            axis: *axis,
            frames: outputs.iter().map(|(_, o)| o.time_s.len()).collect(),
        });
    }
    let axes: Vec<Axis> = outputs.iter().map(|(a, _)| *a).collect();
    let with_std: Vec<bool> = outputs
        .iter()
        .map(|(_, o)| o.rate_std_dps.is_some())
        .collect();
    let names = axes_column_names(&axes, &with_std);
    let rate = |axis: Axis| {
        outputs
            .iter()
            .find(|(a, _)| *a == axis)
            .map(|(_, o)| o.rate_dps.as_slice())
    };
    let attitude = match (rate(Axis::X), rate(Axis::Y), rate(Axis::Z)) {
        (Some(x), Some(y), Some(z)) => Some(integrate_attitude(&first.time_s, [x, y, z], sampling)),
        _ => None,
    };
    let mut columns = vec![Vec::with_capacity(first.time_s.len()); names.len()];
    let mut row = Vec::with_capacity(names.len());
    let mut per_axis = Vec::with_capacity(outputs.len());
    for (k, &t) in first.time_s.iter().enumerate() {
        per_axis.clear();
        per_axis.extend(outputs.iter().map(|(_, o)| {
            (
                o.rate_dps[k],
                o.rate_std_dps.as_ref().map(|s| s[k]),
                o.heading_deg[k],
            )
        }));
        axes_row(&mut row, t, &per_axis, attitude.as_ref().map(|q| q[k]));
        for (column, &v) in columns.iter_mut().zip(&row) {
            column.push(v);
        }
    }
    Ok(names.into_iter().zip(columns).collect())
}

/// Which algorithm a time-varying Kalman filter ran (from its diagnostics `structured` and
/// `dense_from_step`), or `None` for other filters.
pub fn kalman_algorithm_line(diagnostics: &raig_core::FilterDiagnostics) -> Option<String> {
    let structured = *diagnostics.get("structured")? == 1.0;
    Some(match (structured, diagnostics.get("dense_from_step")) {
        (true, None) => "the structured O(n) algorithm ran throughout".to_string(),
        (true, Some(k)) => format!(
            "the structured O(n) algorithm ran until step {k}, then the dense Joseph form (the fault monitor left a gyro out)"
        ),
        (false, _) => "the dense Joseph form ran: the model has no structured form (for identical gyros set noise_level = \"pooled\" or sigma_dps, with one correlation for noise and drift)".to_string(),
    })
}

/// One line per gyro the fault monitor left out at some point (from a filter's diagnostics,
/// see [`raig_filters::FaultMonitor::add_diagnostics`]), naming it by `gyro_names`: the
/// fraction of frames excluded and saturated and the first and last fault times; then the
/// range of the gyros' estimated gains (when a gyro was out) and the frame counts.
pub fn fault_summary(
    diagnostics: &raig_core::FilterDiagnostics,
    gyro_names: &[String],
) -> Vec<String> {
    let mut lines = Vec::new();
    for (i, name) in gyro_names.iter().enumerate() {
        let get = |what: &str| diagnostics.get(&format!("faults.gyro{i}.{what}")).copied();
        let excluded = get("excluded_fraction");
        let saturated = get("saturated_fraction");
        if excluded.is_none() && saturated.is_none() {
            continue;
        }
        // Each gyro by its name (a column's, or an IMU's in an array's body axis); what was
        // not counted (no exclusion with fault handling off) is not printed.
        let mut parts = Vec::new();
        if let Some(e) = excluded {
            parts.push(format!("excluded {:.2}% of frames", 100.0 * e));
        }
        if let Some(s) = saturated {
            parts.push(format!("saturated {:.2}% of frames", 100.0 * s));
        }
        let mut line = format!("{name}: {}", parts.join(", "));
        if let Some(start) = get("first_start_s") {
            line.push_str(&format!(", first fault at {start:.2} s"));
            match get("last_end_s") {
                Some(end) => line.push_str(&format!(", last readmitted at {end:.2} s")),
                None => line.push_str(", still excluded at the end"),
            }
        }
        lines.push(line);
    }
    if !lines.is_empty()
        && let (Some(lo), Some(hi)) = (
            diagnostics.get("faults.gain_min"),
            diagnostics.get("faults.gain_max"),
        )
    {
        lines.push(format!(
            "gyro gains relative to the others' median, from the moving frames: {lo:.4} to {hi:.4}"
        ));
    }
    if let Some(n) = diagnostics.get("faults.frames_all_rejected")
        && *n > 0.0
    {
        lines.push(format!(
            "{n} frames where the residual test rejected every gyro (motion beyond the scale-factor and time-skew tolerances): all unsaturated gyros were used"
        ));
    }
    if let Some(n) = diagnostics.get("off_grid_steps")
        && *n > 0.0
    {
        lines.push(format!(
            "{n} frames beyond the rate grid: the estimate there follows the prefilter, no bias was learnt"
        ));
    }
    if let Some(n) = diagnostics.get("window_edge_steps")
        && *n > 0.0
    {
        lines.push(format!(
            "{n} frames with the posterior's peak on the window's edge: the estimate there follows the prefilter, no bias was learnt"
        ));
    }
    lines
}

/// Frames one at a time, for [`fuse_stream`]: a CSV stream of columns or of an array's body
/// axis.
pub trait FrameSource {
    /// The gyros' names.
    fn gyro_names(&self) -> Vec<String>;
    /// The next frame, `None` at the end of the input.
    fn next_frame(&mut self) -> Result<Option<raig_io::StreamFrame<'_>>, raig_io::CsvError>;
}

impl<R: std::io::Read> FrameSource for raig_io::CsvFrames<R> {
    fn gyro_names(&self) -> Vec<String> {
        raig_io::CsvFrames::gyro_names(self)
    }
    fn next_frame(&mut self) -> Result<Option<raig_io::StreamFrame<'_>>, raig_io::CsvError> {
        raig_io::CsvFrames::next_frame(self)
    }
}

impl<R: std::io::Read> FrameSource for raig_io::array::BodyAxisFrames<R> {
    fn gyro_names(&self) -> Vec<String> {
        raig_io::array::BodyAxisFrames::gyro_names(self).to_vec()
    }
    fn next_frame(&mut self) -> Result<Option<raig_io::StreamFrame<'_>>, raig_io::CsvError> {
        raig_io::array::BodyAxisFrames::next_frame(self)
    }
}

impl FrameSource for raig_io::Prefetched {
    fn gyro_names(&self) -> Vec<String> {
        raig_io::Prefetched::gyro_names(self).to_vec()
    }
    fn next_frame(&mut self) -> Result<Option<raig_io::StreamFrame<'_>>, raig_io::CsvError> {
        raig_io::Prefetched::next_frame(self)
    }
}

/// What a streamed run ([`fuse_stream`]) ends with.
pub struct Streamed {
    /// The calibration, from the frames of its segment (the only frames held in memory).
    pub calibration: Calibration,
    /// The filter's name.
    pub filter_name: String,
    /// The gyros' names.
    pub gyro_names: Vec<String>,
    /// The full scale the filter was built with, deg/s (given; a stream is not searched for
    /// clipping ahead of time).
    pub full_scale_dps: Option<f64>,
    /// Frames read.
    pub frames_read: usize,
    /// Frames fused (written).
    pub frames_fused: usize,
    /// The heading at the last frame, deg.
    pub final_heading_deg: f64,
    /// The filter's end-of-run diagnostics.
    pub diagnostics: raig_core::FilterDiagnostics,
    /// Jumps in time beyond 1.5 nominal periods (the calibration segment's median spacing):
    /// (line of the row after the jump, from_s, to_s), the first few, and their count; kept
    /// in the data as they are.
    pub gaps: (Vec<(u64, f64, f64)>, usize),
}

/// Why a streamed run stopped.
#[derive(Debug, Error)]
pub enum StreamError {
    /// Reading the input.
    #[error(transparent)]
    Read(#[from] raig_io::CsvError),
    /// Calibrating or building the filter.
    #[error(transparent)]
    Fuse(#[from] FuseError),
    /// The calibration frames do not form a recording.
    #[error(transparent)]
    Recording(#[from] raig_core::RecordingError),
    /// Writing an estimate.
    #[error("writing the output: {0}")]
    Write(#[source] std::io::Error),
    /// A filter that reported a standard deviation at the first frame and not at a later one.
    #[error(
        "frame at {time_s} s: the filter gave no rate_std_dps, which it gave at the first frame"
    )]
    StdGone {
        /// The frame's time.
        time_s: f64,
    },
}

/// The streaming form of [`fuse`]: read frames from `source` one at a time, hold only the
/// calibration segment (the frames of the first `calibration`, and the one after it), calibrate
/// and build as [`prepare`] does, then step the filter through the one [`FrameLoop`] and hand
/// each estimate to `write(time_s, estimate, heading_deg)` as soon as its frame is read. Memory
/// stays bounded whatever the input's length. The output equals [`fuse`]'s bit for bit when
/// the whole recording's median frame spacing and rate range are the calibration segment's
/// (uniform time stamps, readings within the default grid, or `full_scale_dps` given): the
/// streamed run takes both from the segment, since it has not seen the rest.
pub fn fuse_stream<S: FrameSource + ?Sized>(
    config: &dyn FilterConfig,
    source: &mut S,
    calibration: Seconds,
    sampling: RateSampling,
    full_scale_dps: Option<f64>,
    frames: FuseFrames,
    mut write: impl FnMut(f64, &RateEstimate, f64) -> Result<(), StreamError>,
) -> Result<Streamed, StreamError> {
    let gyro_names = source.gyro_names();
    let mut segment = Recording::new(gyro_names.clone(), raig_core::Metadata::default())?;
    let period_s = calibration.as_secs();
    let mut frames_read = 0;
    while let Some(frame) = source.next_frame()? {
        frames_read += 1;
        if hold(&mut segment, &frame, period_s)? {
            break;
        }
    }
    let Prepared {
        calibration,
        mut filter,
        full_scale_dps,
    } = prepare(config, &segment, calibration, None, full_scale_dps)?;
    let filter_name = filter.name().to_string();
    let mut frame_loop = FrameLoop::new(sampling, calibration.initial.sample_period_s);
    let start = match frames {
        FuseFrames::All => 0,
        FuseFrames::AfterCalibration => calibration.frames,
    };
    let mut fused = 0usize;
    let mut with_std = None;
    let mut heading = 0.0;
    let mut step = |frame: &Frame<'_>, filter: &mut Box<dyn RateFilter>| {
        let (estimate, h) = frame_loop.step(filter, frame);
        let has_std = estimate.rate_std_dps.is_some();
        if *with_std.get_or_insert(has_std) && !has_std {
            return Err(StreamError::StdGone {
                time_s: frame.time_s,
            });
        }
        heading = h;
        fused += 1;
        write(frame.time_s, &estimate, h)
    };
    for k in start..segment.len() {
        step(&segment.frame(k), &mut filter)?;
    }
    let mut gaps = Gaps::new(calibration.initial.sample_period_s, segment.time_s());
    drop(segment);
    while let Some(frame) = source.next_frame()? {
        frames_read += 1;
        gaps.check(frame.line, frame.time_s);
        let view = Frame {
            time_s: frame.time_s,
            rates_dps: frame.rates_dps,
            truth_rate_dps: frame.truth_rate_dps,
            truth_heading_deg: frame.truth_heading_deg,
        };
        step(&view, &mut filter)?;
    }
    Ok(Streamed {
        calibration,
        filter_name,
        gyro_names,
        full_scale_dps,
        frames_read,
        frames_fused: fused,
        final_heading_deg: heading,
        diagnostics: filter.diagnostics(),
        gaps: gaps.found(),
    })
}

/// Hold `frame` in the calibration `segment`; whether it is the first frame at or past
/// `period_s` after the segment's start (the one after the calibration frames, which ends
/// the holding: `Calibration` uses the frames before it).
fn hold(
    segment: &mut Recording,
    frame: &raig_io::StreamFrame<'_>,
    period_s: f64,
) -> Result<bool, raig_core::RecordingError> {
    let beyond = segment
        .time_s()
        .first()
        .is_some_and(|t0| frame.time_s - t0 >= period_s);
    segment.push_frame(
        frame.time_s,
        frame.rates_dps,
        frame.truth_rate_dps,
        frame.truth_heading_deg,
    )?;
    Ok(beyond)
}

/// Jumps in time beyond [`GAP_FACTOR`] nominal periods, as a stream finds them: the first few
/// (line of the row after the jump, from_s, to_s) and the count.
struct Gaps {
    nominal_s: f64,
    previous_s: Option<f64>,
    listed: Vec<(u64, f64, f64)>,
    count: usize,
}

impl Gaps {
    /// Gaps at `nominal_s`, checked over the calibration segment's `times` first (its rows
    /// follow the header, so row k is on line k + 2, blank lines aside).
    fn new(nominal_s: f64, times: &[f64]) -> Self {
        let mut gaps = Gaps {
            nominal_s,
            previous_s: None,
            listed: Vec::new(),
            count: 0,
        };
        for (k, &t) in times.iter().enumerate() {
            gaps.check(k as u64 + 2, t);
        }
        gaps
    }

    fn check(&mut self, line: u64, time_s: f64) {
        if let Some(p) = self.previous_s
            && time_s - p > GAP_FACTOR * self.nominal_s
        {
            self.count += 1;
            if self.listed.len() < 5 {
                self.listed.push((line, p, time_s));
            }
        }
        self.previous_s = Some(time_s);
    }

    fn found(self) -> (Vec<(u64, f64, f64)>, usize) {
        (self.listed, self.count)
    }
}

/// The streaming form of a multi-axis run: every body axis of `source` read from one stream,
/// each with its own filter (`configs`, one per axis in the source's order) calibrated on its
/// segment as [`fuse_stream`] does, the attitude integrated as frames come (with all three
/// axes), and each row ([`axes_column_names`]) handed to `write(names, row)` as soon as its
/// frame is read; the same rows as [`axes_columns`] of the in-memory runs under
/// [`fuse_stream`]'s conditions. Returns each axis's summary.
#[allow(clippy::too_many_arguments)]
pub fn fuse_stream_axes<R: std::io::Read>(
    configs: &[&dyn FilterConfig],
    source: &mut raig_io::array::BodyAxisFrames<R>,
    calibration: Seconds,
    sampling: RateSampling,
    full_scale_dps: Option<f64>,
    frames: FuseFrames,
    mut write: impl FnMut(&[String], &[f64]) -> Result<(), StreamError>,
) -> Result<Vec<Streamed>, StreamError> {
    let axes = source.axes();
    let mut segments = (0..axes.len())
        .map(|i| {
            Recording::new(
                source.axis_gyro_names(i).to_vec(),
                raig_core::Metadata::default(),
            )
        })
        .collect::<Result<Vec<_>, _>>()?;
    let period_s = calibration.as_secs();
    let mut frames_read = 0;
    while source.advance()? {
        frames_read += 1;
        let mut beyond = false;
        for (i, segment) in segments.iter_mut().enumerate() {
            beyond |= hold(segment, &source.axis_frame(i), period_s)?;
        }
        if beyond {
            break;
        }
    }
    let mut prepared = Vec::with_capacity(axes.len());
    for (segment, config) in segments.iter().zip(configs) {
        prepared.push(prepare(
            *config,
            segment,
            calibration,
            None,
            full_scale_dps,
        )?);
    }
    let mut loops: Vec<FrameLoop> = prepared
        .iter()
        .map(|p| FrameLoop::new(sampling, p.calibration.initial.sample_period_s))
        .collect();
    let mut attitude = has_all_axes(&axes).then(|| Attitude::new(sampling));
    let start = match frames {
        FuseFrames::All => 0,
        FuseFrames::AfterCalibration => prepared[0].calibration.frames,
    };
    let mut names: Option<Vec<String>> = None;
    let mut row = Vec::new();
    let mut per_axis = vec![(0.0, None, 0.0); axes.len()];
    let mut fused = 0usize;
    let mut step = |views: &[Frame<'_>], prepared: &mut [Prepared]| {
        let mut body = [0.0; 3];
        for (i, (view, p)) in views.iter().zip(prepared.iter_mut()).enumerate() {
            let (estimate, angle) = loops[i].step(p.filter.as_mut(), view);
            per_axis[i] = (estimate.rate_dps, estimate.rate_std_dps, angle);
            body[axes[i].index()] = estimate.rate_dps;
        }
        let time_s = views[0].time_s;
        let q = attitude.as_mut().map(|a| a.push(time_s, body));
        let names = match &names {
            Some(n) => n,
            None => {
                let with_std: Vec<bool> = per_axis.iter().map(|a| a.1.is_some()).collect();
                names.insert(axes_column_names(&axes, &with_std))
            }
        };
        axes_row(&mut row, time_s, &per_axis, q);
        if row.len() != names.len() {
            return Err(StreamError::StdGone { time_s });
        }
        fused += 1;
        write(names, &row)
    };
    // Up to three axes: the frame's views in a fixed array (no allocation per frame).
    let empty = Frame {
        time_s: 0.0,
        rates_dps: &[],
        truth_rate_dps: None,
        truth_heading_deg: None,
    };
    for k in start..segments[0].len() {
        let mut views = [empty; 3];
        for (view, segment) in views.iter_mut().zip(&segments) {
            *view = segment.frame(k);
        }
        step(&views[..axes.len()], &mut prepared)?;
    }
    let mut gaps = Gaps::new(
        prepared[0].calibration.initial.sample_period_s,
        segments[0].time_s(),
    );
    drop(segments);
    while source.advance()? {
        frames_read += 1;
        let mut views = [empty; 3];
        for (i, view) in views.iter_mut().enumerate().take(axes.len()) {
            let frame = source.axis_frame(i);
            *view = Frame {
                time_s: frame.time_s,
                rates_dps: frame.rates_dps,
                truth_rate_dps: frame.truth_rate_dps,
                truth_heading_deg: frame.truth_heading_deg,
            };
        }
        gaps.check(source.axis_frame(0).line, views[0].time_s);
        step(&views[..axes.len()], &mut prepared)?;
    }
    let gaps = gaps.found();
    Ok(prepared
        .into_iter()
        .zip(&per_axis)
        .enumerate()
        .map(|(i, (p, last))| Streamed {
            filter_name: p.filter.name().to_string(),
            gyro_names: source.axis_gyro_names(i).to_vec(),
            full_scale_dps: p.full_scale_dps,
            frames_read,
            frames_fused: fused,
            final_heading_deg: last.2,
            diagnostics: p.filter.diagnostics(),
            gaps: gaps.clone(),
            calibration: p.calibration,
        })
        .collect())
}

/// A jump in time beyond this many nominal periods is reported as a gap (as the CSV reader
/// reports them).
pub const GAP_FACTOR: f64 = raig_io::csv_io::GAP_FACTOR;
