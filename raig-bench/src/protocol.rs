//! The paper's evaluation protocol: many runs, each a random segment of a long recording with a
//! random subset of n gyros, calibrated just before it against the truth, filtered, and scored
//! by the magnitude of the yaw error accumulated over the integration period.

use raig_core::config::FilterConfig;
use raig_core::heading::{heading_change_deg, signed_heading_error_deg};
use raig_core::{FilterDiagnostics, RateSampling, Recording};
use raig_filters::{
    Calibration, CalibrationError, CalibrationReference, run_filter_range, smooth_output,
};

use raig_fuse::{build_in_range, sensor_range};
use rand::RngExt;
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// How runs are drawn and scored.
#[derive(Clone, Debug, PartialEq)]
pub struct Protocol {
    /// Integration period of each run, s.
    pub period_s: f64,
    /// Calibration segment just before each run, s.
    pub calibration_s: f64,
    /// Runs per gyro count.
    pub runs: usize,
    /// Seed of the run draws.
    pub seed: u64,
    /// How logged rates relate to motion (the simulator logs interval means).
    pub sampling: RateSampling,
    /// Where runs start.
    pub segments: SegmentChoice,
    /// Which gyros a run uses.
    pub gyro_subsets: SubsetChoice,
}

/// Where each run's calibration and integration period lie in the recording.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SegmentChoice {
    /// Anywhere, uniformly at random (runs may overlap; the paper's protocol).
    #[default]
    Random,
    /// One after the other from the start, without overlap (needs `runs` times
    /// calibration + period of data).
    Sequential,
}

/// Which gyros each run uses.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SubsetChoice {
    /// n distinct gyros drawn at random per run.
    #[default]
    Random,
    /// Always the first n gyros.
    First,
}

/// One run's outcome.
#[derive(Clone, Debug, PartialEq)]
pub struct RunResult {
    /// Gyros used.
    pub n: usize,
    /// Run index.
    pub run: usize,
    /// First frame of the integration period.
    pub start_frame: usize,
    /// The chosen gyros.
    pub gyros: Vec<usize>,
    /// The filter's heading change over the period (its heading at the last frame, 0 at the
    /// first), deg.
    pub heading_change_deg: f64,
    /// |estimated - true| heading change over the period, deg.
    pub heading_error_deg: f64,
    /// Signed estimated minus true heading change, deg.
    pub signed_error_deg: f64,
    /// The filter's end-of-run diagnostics.
    pub diagnostics: FilterDiagnostics,
}

/// Why runs could not be made.
#[derive(Debug, Error)]
pub enum ProtocolError {
    /// The recording has no truth heading.
    #[error("the recording has no truth heading column; heading errors need ground truth")]
    NoTruth,
    /// The recording is shorter than one run.
    #[error(
        "a run needs {needed_s} s (calibration {calibration_s} s + period {period_s} s), the recording has {available_s} s"
    )]
    TooShort {
        /// Needed, s.
        needed_s: f64,
        /// Calibration, s.
        calibration_s: f64,
        /// Period, s.
        period_s: f64,
        /// Available, s.
        available_s: f64,
    },
    /// More gyros asked for than the recording has.
    #[error("n = {n} gyros asked for, the recording has {available}")]
    TooManyGyros {
        /// Asked.
        n: usize,
        /// Available.
        available: usize,
    },
    /// The filter config does not build for the run's data.
    #[error(transparent)]
    Build(#[from] raig_fuse::FuseError),
    /// Calibration failed.
    #[error(transparent)]
    Calibration(#[from] CalibrationError),
    /// The filter cannot start from the calibration.
    #[error(transparent)]
    Reset(#[from] raig_core::ResetError),
    /// A subset could not be taken.
    #[error(transparent)]
    Recording(#[from] raig_core::RecordingError),
    /// The config's offline pass could not run.
    #[error(transparent)]
    Smoothing(#[from] raig_core::SmoothingError),
}

fn run_seed(seed: u64, n: usize, run: usize) -> u64 {
    let mut z = seed
        ^ (n as u64).wrapping_mul(0xD6E8_FEB8_6659_FD93)
        ^ (run as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 32)).wrapping_mul(0xD6E8_FEB8_6659_FD93);
    z ^ (z >> 32)
}

/// Where a protocol's cases fall in one recording: its nominal sample period and the frames of
/// a calibration (at least 10, what a calibration needs) and of a period. Worked out once per
/// sweep, not per case: the sample period (the median spacing) of a long recording is an
/// allocation and a selection over all its frames.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CaseFrames {
    /// The recording's nominal sample period, s.
    pub sample_period_s: f64,
    /// Frames of the calibration before each run.
    pub calibration: usize,
    /// Frames of each run.
    pub period: usize,
}

impl CaseFrames {
    /// The frames of `protocol` in `recording`.
    pub fn new(recording: &Recording, protocol: &Protocol) -> Self {
        let dt = recording.sample_period_s().unwrap_or(f64::NAN);
        Self {
            sample_period_s: dt,
            calibration: ((protocol.calibration_s / dt).round() as usize).max(10),
            period: (protocol.period_s / dt).round() as usize,
        }
    }
}

/// Fail unless `runs` runs of the protocol fit in `recording` with `n` gyros; the case frames
/// when they do.
pub fn check_fits(
    recording: &Recording,
    protocol: &Protocol,
    n: usize,
) -> Result<CaseFrames, ProtocolError> {
    let frames = CaseFrames::new(recording, protocol);
    check_frames_fit(recording, protocol, &frames, n)?;
    Ok(frames)
}

fn check_frames_fit(
    recording: &Recording,
    protocol: &Protocol,
    frames: &CaseFrames,
    n: usize,
) -> Result<(), ProtocolError> {
    let (cal, period) = (frames.calibration, frames.period);
    let needed_frames = match protocol.segments {
        SegmentChoice::Random => cal + period + 1,
        SegmentChoice::Sequential => protocol.runs * (cal + period) + 1,
    };
    if needed_frames > recording.len() {
        let per_run = protocol.calibration_s + protocol.period_s;
        return Err(ProtocolError::TooShort {
            needed_s: match protocol.segments {
                SegmentChoice::Random => per_run,
                SegmentChoice::Sequential => per_run * protocol.runs as f64,
            },
            calibration_s: protocol.calibration_s,
            period_s: protocol.period_s,
            available_s: recording.duration_s(),
        });
    }
    if n > recording.n_gyros() || n == 0 {
        return Err(ProtocolError::TooManyGyros {
            n,
            available: recording.n_gyros(),
        });
    }
    Ok(())
}

/// Which frames and gyros run `run` at gyro count `n` uses (deterministic in the seed; the
/// frames are the same for every `n`);
/// `frames` are the protocol's in `recording` ([`CaseFrames::new`]).
pub fn draw_run(
    recording: &Recording,
    protocol: &Protocol,
    frames: &CaseFrames,
    n: usize,
    run: usize,
) -> Result<(usize, Vec<usize>), ProtocolError> {
    check_frames_fit(recording, protocol, frames, n)?;
    let (cal, period) = (frames.calibration, frames.period);
    // The segment depends on the run alone (stream n = 0, never a gyro count), so that run
    // `run` at every n filters the same stretch of the recording and two gyro counts pair on
    // their runs (the flattening claims); the gyros are drawn for (n, run).
    let mut segment_rng = Xoshiro256PlusPlus::seed_from_u64(run_seed(protocol.seed, 0, run));
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(run_seed(protocol.seed, n, run));
    let start = match protocol.segments {
        SegmentChoice::Random => {
            cal + segment_rng.random_range(0..=(recording.len() - period - cal))
        }
        SegmentChoice::Sequential => cal + run * (cal + period),
    };
    let gyros = match protocol.gyro_subsets {
        SubsetChoice::Random => {
            rand::seq::index::sample(&mut rng, recording.n_gyros(), n).into_vec()
        }
        SubsetChoice::First => (0..n).collect(),
    };
    Ok((start, gyros))
}

/// Run one case: calibrate on the segment before `start`, filter `period`, score.
pub fn run_case(
    recording: &Recording,
    config: &dyn FilterConfig,
    protocol: &Protocol,
    n: usize,
    run: usize,
) -> Result<RunResult, ProtocolError> {
    let frames = CaseFrames::new(recording, protocol);
    Ok(
        run_case_group(recording, &[config], protocol, &frames, n, run)?
            .pop()
            .expect("one result per config"),
    )
}

/// Run `(n, run)` with every config in `configs` on the same segment, gyros and calibration
/// (a paired comparison); results in the order of `configs`. `frames` are the protocol's in
/// `recording` ([`CaseFrames::new`]).
pub fn run_case_group(
    recording: &Recording,
    configs: &[&dyn FilterConfig],
    protocol: &Protocol,
    frames: &CaseFrames,
    n: usize,
    run: usize,
) -> Result<Vec<RunResult>, ProtocolError> {
    let truth_heading = recording
        .truth_heading_deg()
        .ok_or(ProtocolError::NoTruth)?;
    let (start, gyros) = draw_run(recording, protocol, frames, n, run)?;
    let (cal, period) = (frames.calibration, frames.period);
    let from = start - cal;
    let part = recording.subset(from..start + period, &gyros)?;
    let offset = start - from;
    let calibration = Calibration::from_segment(&part, 0..offset, CalibrationReference::Truth)?;
    // Heading 0 at the run's first frame, as `raig filter --after-calibration` on `part`.
    let truth_change = heading_change_deg(truth_heading, start, start + period - 1);
    // The sensor range is read off once for all the filters compared (a pass over the part).
    let (full_scale, range) = sensor_range(&part, None);
    let mut results = Vec::with_capacity(configs.len());
    for config in configs {
        let mut filter = build_in_range(
            *config,
            (part.n_gyros(), part.input_names()),
            &calibration,
            full_scale,
            range,
        )?;
        let mut output = run_filter_range(
            &mut filter,
            &part,
            offset..part.len(),
            &calibration.initial,
            protocol.sampling,
            |_, _, _, _| {},
        )?;
        if let Some(smoothing) = config.smoothing() {
            smooth_output(&filter, &mut output, protocol.sampling, smoothing)?;
        }
        let change = output.heading_deg.last().copied().unwrap_or(0.0);
        let signed = signed_heading_error_deg(change, truth_change);
        results.push(RunResult {
            n,
            run,
            start_frame: start,
            gyros: gyros.clone(),
            heading_change_deg: change,
            heading_error_deg: signed.abs(),
            signed_error_deg: signed,
            diagnostics: output.diagnostics,
        });
    }
    Ok(results)
}

/// All runs at gyro count `n`, in parallel; results in run order, identical for a seed
/// whatever the thread count.
pub fn run_cases(
    recording: &Recording,
    config: &dyn FilterConfig,
    protocol: &Protocol,
    n: usize,
) -> Result<Vec<RunResult>, ProtocolError> {
    let frames = check_fits(recording, protocol, n)?;
    (0..protocol.runs)
        .into_par_iter()
        .map(|run| {
            let mut group = run_case_group(recording, &[config], protocol, &frames, n, run)?;
            Ok(group.pop().expect("one result per config"))
        })
        .collect()
}

/// Mean of the absolute heading errors and its standard error, deg
/// ([`crate::experiment::mean_and_standard_error`] of the runs' errors).
pub fn mean_and_standard_error(results: &[RunResult]) -> (f64, f64) {
    let errors: Vec<f64> = results.iter().map(|r| r.heading_error_deg).collect();
    crate::experiment::mean_and_standard_error(&errors)
}
