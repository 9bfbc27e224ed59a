//! Fusing a stream frame by frame in bounded memory: the frame sources (a CSV of columns, an
//! array's body axes), calibration on the held start, gap handling, and the three-axis stream
//! (with an attitude filter on the streamed accelerometers).

use raig_core::attitude::Attitude;
use raig_core::config::{AttitudeConfig, FilterConfig};
use raig_core::{Frame, RateEstimate, RateFilter, RateSampling, Recording, Seconds};
use raig_filters::{Calibration, FrameLoop};
use raig_io::checks::{GapTally, TimeGap};
use thiserror::Error;

use crate::attitude::{AttitudeRun, mean_force};
use crate::columns::{RowAttitude, axes_column_names, axes_row, has_all_axes};
use crate::prepare::{FuseError, FuseFrames, Prepared, prepare};

/// Frames one at a time, for [`fuse_stream`]: a CSV stream of columns or of an array's body
/// axis.
pub trait FrameSource {
    /// The gyros' names.
    fn gyro_names(&self) -> Vec<String>;
    /// The declared inputs' names, in the order of every frame's `inputs` (none by default).
    fn input_names(&self) -> Vec<String> {
        Vec::new()
    }
    /// The next frame, `None` at the end of the input.
    fn next_frame(&mut self) -> Result<Option<raig_io::StreamFrame<'_>>, raig_io::CsvError>;
}

impl<R: std::io::Read> FrameSource for raig_io::CsvFrames<R> {
    fn gyro_names(&self) -> Vec<String> {
        raig_io::CsvFrames::gyro_names(self)
    }
    fn input_names(&self) -> Vec<String> {
        raig_io::CsvFrames::input_names(self)
    }
    fn next_frame(&mut self) -> Result<Option<raig_io::StreamFrame<'_>>, raig_io::CsvError> {
        raig_io::CsvFrames::next_frame(self)
    }
}

impl<R: std::io::Read> FrameSource for raig_io::array::BodyAxisFrames<R> {
    fn gyro_names(&self) -> Vec<String> {
        raig_io::array::BodyAxisFrames::gyro_names(self).to_vec()
    }
    fn input_names(&self) -> Vec<String> {
        raig_io::array::BodyAxisFrames::input_names(self).to_vec()
    }
    fn next_frame(&mut self) -> Result<Option<raig_io::StreamFrame<'_>>, raig_io::CsvError> {
        raig_io::array::BodyAxisFrames::next_frame(self)
    }
}

impl FrameSource for raig_io::Prefetched {
    fn gyro_names(&self) -> Vec<String> {
        raig_io::Prefetched::gyro_names(self).to_vec()
    }
    fn input_names(&self) -> Vec<String> {
        raig_io::Prefetched::input_names(self).to_vec()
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
    /// Jumps in time beyond [`raig_io::checks::GAP_FACTOR`] nominal periods (the calibration segment's median
    /// spacing): the first few, and their count; kept in the data as they are.
    pub gaps: (Vec<TimeGap>, usize),
}

/// What a streamed run's attitude filter ends with (see [`fuse_stream_axes`]).
#[derive(Clone, Debug, PartialEq)]
pub struct StreamedAttitude {
    /// The attitude filter's registered name.
    pub name: String,
    /// The IMUs whose accelerometers' mean specific force it read.
    pub imus: Vec<String>,
    /// What its frames were.
    pub counts: crate::attitude::AttitudeCounts,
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
    /// Building or starting the attitude filter.
    #[error(transparent)]
    Attitude(#[from] crate::attitude::AttitudeRunError),
    /// An attitude filter asked of a stream that does not read the three body axes and the
    /// accelerometers.
    #[error(
        "an attitude filter needs the three body axes and the accelerometers in the stream (ArrayDescription::stream_body_axes_with_force)"
    )]
    AttitudeInputs,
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
    let mut inputs = Vec::new();
    while let Some(frame) = source.next_frame()? {
        frames_read += 1;
        inputs.extend_from_slice(frame.inputs);
        if hold(&mut segment, &frame, period_s)? {
            break;
        }
    }
    let input_names = source.input_names();
    if !input_names.is_empty() {
        segment.set_inputs(input_names, inputs)?;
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
    let mut gaps = gap_tally(calibration.initial.sample_period_s, segment.time_s());
    drop(segment);
    while let Some(frame) = source.next_frame()? {
        frames_read += 1;
        gaps.check(frame.line, frame.time_s);
        let view = Frame {
            time_s: frame.time_s,
            rates_dps: frame.rates_dps,
            truth_rate_dps: frame.truth_rate_dps,
            truth_heading_deg: frame.truth_heading_deg,
            inputs: frame.inputs,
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

/// A stream's gap tally, checked over the calibration segment's `times` first (its rows
/// follow the header, so row k is on line k + 2, blank lines aside).
fn gap_tally(nominal_s: f64, times: &[f64]) -> GapTally {
    let mut gaps = GapTally::new(nominal_s);
    for (k, &t) in times.iter().enumerate() {
        gaps.check(k as u64 + 2, t);
    }
    gaps
}

/// What [`calibrate_axes`] returns: the segments, the prepared filters, the frames read and
/// each read frame's specific force.
type CalibratedAxes = (Vec<Recording>, Vec<Prepared>, usize, Vec<[f64; 3]>);

/// The calibration of a multi-axis stream: frames read until every axis holds
/// `calibration` (and the frame after), and each axis's filter prepared on its segment.
/// Returns the segments, the prepared filters, the frames read and, for a source streamed with
/// its accelerometers, each read frame's specific force (else none).
fn calibrate_axes<R: std::io::Read>(
    configs: &[&dyn FilterConfig],
    source: &mut raig_io::array::BodyAxisFrames<R>,
    calibration: Seconds,
    full_scale_dps: Option<f64>,
) -> Result<CalibratedAxes, StreamError> {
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
    let mut inputs = Vec::new();
    let mut forces = Vec::new();
    while source.advance()? {
        frames_read += 1;
        inputs.extend_from_slice(source.axis_frame(0).inputs);
        forces.extend(source.specific_force_mps2());
        let mut beyond = false;
        for (i, segment) in segments.iter_mut().enumerate() {
            beyond |= hold(segment, &source.axis_frame(i), period_s)?;
        }
        if beyond {
            break;
        }
    }
    let input_names = source.input_names().to_vec();
    if !input_names.is_empty() {
        for segment in &mut segments {
            segment.set_inputs(input_names.clone(), inputs.clone())?;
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
    Ok((segments, prepared, frames_read, forces))
}

/// The streaming form of a multi-axis run: every body axis of `source` read from one stream,
/// each with its own filter (`configs`, one per axis in the source's order) calibrated on its
/// segment as [`fuse_stream`] does, the attitude integrated as frames come (with all three
/// axes), and each row ([`axes_column_names`]) handed to `write(names, row)` as soon as its
/// frame is read; the same rows as [`axes_columns`] of the in-memory runs under
/// [`fuse_stream`]'s conditions. With `attitude` (an attitude filter's config; the source
/// streamed with its accelerometers, every body axis) the attitude is that filter's on the
/// fused rates and the frame's specific force, started on the calibration segment's mean force,
/// and the rows are those of [`axes_columns`] with [`crate::run_attitude`]'s estimates.
/// Returns each axis's summary, and the attitude filter's.
#[allow(clippy::too_many_arguments)]
pub fn fuse_stream_axes<R: std::io::Read>(
    configs: &[&dyn FilterConfig],
    source: &mut raig_io::array::BodyAxisFrames<R>,
    calibration: Seconds,
    sampling: RateSampling,
    full_scale_dps: Option<f64>,
    frames: FuseFrames,
    attitude_config: Option<&dyn AttitudeConfig>,
    mut write: impl FnMut(&[String], &[f64]) -> Result<(), StreamError>,
) -> Result<(Vec<Streamed>, Option<StreamedAttitude>), StreamError> {
    let axes = source.axes();
    let force_imus = source.force_imus().map(<[String]>::to_vec);
    if attitude_config.is_some() && !(has_all_axes(&axes) && force_imus.is_some()) {
        return Err(StreamError::AttitudeInputs);
    }
    let (segments, mut prepared, mut frames_read, forces) =
        calibrate_axes(configs, source, calibration, full_scale_dps)?;
    let mut loops: Vec<FrameLoop> = prepared
        .iter()
        .map(|p| FrameLoop::new(sampling, p.calibration.initial.sample_period_s))
        .collect();
    let mut attitude = has_all_axes(&axes).then(|| Attitude::new(sampling));
    let mut filtered = match attitude_config {
        Some(config) => {
            let calibration = &prepared[0].calibration;
            let initial = mean_force(&forces[..calibration.frames.min(forces.len())])?;
            let mut full_scale_dps = [None; 3];
            for (axis, p) in axes.iter().zip(&prepared) {
                full_scale_dps[axis.index()] = p.full_scale_dps;
            }
            Some(AttitudeRun::new(
                config,
                calibration.initial.sample_period_s,
                sampling,
                initial,
                full_scale_dps,
            )?)
        }
        None => None,
    };
    let mut counts = crate::attitude::AttitudeCounts::default();
    let start = match frames {
        FuseFrames::All => 0,
        FuseFrames::AfterCalibration => prepared[0].calibration.frames,
    };
    let mut names: Option<Vec<String>> = None;
    let mut row = Vec::new();
    let mut per_axis = vec![(0.0, None, 0.0); axes.len()];
    let mut fused = 0usize;
    let with_filter = filtered.is_some();
    let mut step = |views: &[Frame<'_>], prepared: &mut [Prepared], force: Option<[f64; 3]>| {
        let mut body = [0.0; 3];
        for (i, (view, p)) in views.iter().zip(prepared.iter_mut()).enumerate() {
            let (estimate, angle) = loops[i].step(p.filter.as_mut(), view);
            per_axis[i] = (estimate.rate_dps, estimate.rate_std_dps, angle);
            body[axes[i].index()] = estimate.rate_dps;
        }
        let time_s = views[0].time_s;
        let at = match (&mut filtered, force) {
            (Some(run), Some(force)) => {
                let e = run.push(time_s, body, force);
                counts.add(&e);
                Some(RowAttitude::Filtered(e))
            }
            _ => attitude
                .as_mut()
                .map(|a| RowAttitude::Integrated(a.push(time_s, body))),
        };
        let names = match &names {
            Some(n) => n,
            None => {
                let with_std: Vec<bool> = per_axis.iter().map(|a| a.1.is_some()).collect();
                names.insert(axes_column_names(&axes, &with_std, with_filter))
            }
        };
        axes_row(&mut row, time_s, &per_axis, at);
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
        inputs: &[],
    };
    for k in start..segments[0].len() {
        let mut views = [empty; 3];
        for (view, segment) in views.iter_mut().zip(&segments) {
            *view = segment.frame(k);
        }
        step(&views[..axes.len()], &mut prepared, forces.get(k).copied())?;
    }
    let mut gaps = gap_tally(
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
                inputs: frame.inputs,
            };
        }
        gaps.check(source.axis_frame(0).line, views[0].time_s);
        let force = source.specific_force_mps2();
        step(&views[..axes.len()], &mut prepared, force)?;
    }
    let gaps = gaps.found();
    let attitude_summary = filtered.map(|run| StreamedAttitude {
        name: run.name().to_string(),
        imus: force_imus.unwrap_or_default(),
        counts,
    });
    let per_axis_summaries = prepared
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
        .collect();
    Ok((per_axis_summaries, attitude_summary))
}
