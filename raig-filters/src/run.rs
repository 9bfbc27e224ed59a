//! Drive any `RateFilter` over a recording: reset from a calibration, step every frame,
//! integrate the heading; the output columns are what `raig filter` writes.

use raig_core::{
    FilterDiagnostics, Frame, HeadingIntegrator, InitialConditions, RateEstimate, RateFilter,
    RateSampling, Recording, ResetError, Smoothing, SmoothingError,
};

/// A filter's estimates over a recording, one entry per frame.
#[derive(Clone, Debug, PartialEq)]
pub struct FilterOutput {
    /// Frame times, s.
    pub time_s: Vec<f64>,
    /// Estimated rate, deg/s.
    pub rate_dps: Vec<f64>,
    /// One-sigma uncertainty, deg/s, when the filter reports one at every step.
    pub rate_std_dps: Option<Vec<f64>>,
    /// Integrated heading, deg, 0 at the first frame.
    pub heading_deg: Vec<f64>,
    /// The filter's end-of-run diagnostics.
    pub diagnostics: FilterDiagnostics,
}

/// The per-frame part of running a filter, for callers that receive frames one at a time (a
/// robot loop, the Python package's streaming `Filter`): the time step (the nominal period for
/// the first frame, then the difference of the frames' times) and the heading integration.
/// [`run_filter`] is this loop over a whole recording, so both give bit-identical output.
#[derive(Clone, Debug)]
pub struct FrameLoop {
    heading: HeadingIntegrator,
    previous_time_s: Option<f64>,
    nominal_dt_s: f64,
}

impl FrameLoop {
    /// A loop at the start of a run, integrating with `sampling`; `nominal_dt_s` is the step
    /// given to the filter with the first frame (the calibration's sample period).
    pub fn new(sampling: RateSampling, nominal_dt_s: f64) -> Self {
        Self {
            heading: HeadingIntegrator::new(sampling),
            previous_time_s: None,
            nominal_dt_s,
        }
    }

    /// Step `filter` with `frame`; returns its estimate and the heading integrated so far, deg.
    pub fn step<F: RateFilter + ?Sized>(
        &mut self,
        filter: &mut F,
        frame: &Frame<'_>,
    ) -> (RateEstimate, f64) {
        let dt_s = self
            .previous_time_s
            .map_or(self.nominal_dt_s, |t| frame.time_s - t);
        self.previous_time_s = Some(frame.time_s);
        let estimate = filter.step(frame, dt_s);
        let heading = self.heading.push(frame.time_s, estimate.rate_dps);
        (estimate, heading)
    }

    /// The time of the last frame stepped, s (`None` before the first).
    pub fn last_time_s(&self) -> Option<f64> {
        self.previous_time_s
    }
}

/// Reset `filter` from `init`, run it over every frame of `recording` and integrate the
/// heading with `sampling`. Fails only when the filter cannot start from `init`.
pub fn run_filter<F: RateFilter + ?Sized>(
    filter: &mut F,
    recording: &Recording,
    init: &InitialConditions,
    sampling: RateSampling,
) -> Result<FilterOutput, ResetError> {
    run_filter_observed(filter, recording, init, sampling, |_, _, _, _| {})
}

/// [`run_filter`], calling `observe(frame_index, frame, estimate, filter)` after every step
/// (for inspection, e.g. logging the filter's posterior).
pub fn run_filter_observed<F, O>(
    filter: &mut F,
    recording: &Recording,
    init: &InitialConditions,
    sampling: RateSampling,
    observe: O,
) -> Result<FilterOutput, ResetError>
where
    F: RateFilter + ?Sized,
    O: FnMut(usize, &Frame<'_>, &RateEstimate, &F),
{
    run_filter_range(
        filter,
        recording,
        0..recording.len(),
        init,
        sampling,
        observe,
    )
}

/// The one frame loop: reset `filter` from `init`, step it over the frames in `range` of
/// `recording` (the first with the nominal period, see [`FrameLoop`]), integrate the heading
/// (0 at the range's first frame) and call `observe(frame_index, frame, estimate, filter)`
/// after every step, `frame_index` counting from the recording's start. `raig filter`, the
/// experiments' runs and the Python package all run filters through it. A range reaching past
/// the recording is cut at its end.
pub fn run_filter_range<F, O>(
    filter: &mut F,
    recording: &Recording,
    range: std::ops::Range<usize>,
    init: &InitialConditions,
    sampling: RateSampling,
    mut observe: O,
) -> Result<FilterOutput, ResetError>
where
    F: RateFilter + ?Sized,
    O: FnMut(usize, &Frame<'_>, &RateEstimate, &F),
{
    filter.reset(init)?;
    let range = range.start.min(recording.len())..range.end.min(recording.len());
    let frames = range.len();
    let mut rate_dps = Vec::with_capacity(frames);
    let mut rate_std: Vec<f64> = Vec::with_capacity(frames);
    let mut all_std = true;
    let mut heading_deg = Vec::with_capacity(frames);
    let mut frame_loop = FrameLoop::new(sampling, init.sample_period_s);
    for k in range.clone() {
        let frame = recording.frame(k);
        let (estimate, heading) = frame_loop.step(filter, &frame);
        observe(k, &frame, &estimate, filter);
        rate_dps.push(estimate.rate_dps);
        match estimate.rate_std_dps {
            Some(s) => rate_std.push(s),
            None => all_std = false,
        }
        heading_deg.push(heading);
    }
    Ok(FilterOutput {
        time_s: recording.time_s()[range].to_vec(),
        rate_dps,
        rate_std_dps: (all_std && frames > 0).then_some(rate_std),
        heading_deg,
        diagnostics: filter.diagnostics(),
    })
}

/// [`run_filter_range`], then an offline pass over the run (`raig filter --smooth`): the
/// estimates are the smoothed ones and the heading is integrated from them. Fails when the
/// filter has no backward pass or cannot start from `init`.
pub fn run_filter_smoothed<F: RateFilter + ?Sized>(
    filter: &mut F,
    recording: &Recording,
    range: std::ops::Range<usize>,
    init: &InitialConditions,
    sampling: RateSampling,
    smoothing: Smoothing,
) -> Result<FilterOutput, SmoothingError> {
    filter.enable_smoothing()?;
    let mut output = run_filter_range(filter, recording, range, init, sampling, |_, _, _, _| {})?;
    smooth_output(filter, &mut output, sampling, smoothing)?;
    Ok(output)
}

/// Replace a run's estimates by `filter`'s smoothed ones (the filter ran that output with
/// smoothing enabled) and integrate the heading again from them.
pub fn smooth_output<F: RateFilter + ?Sized>(
    filter: &F,
    output: &mut FilterOutput,
    sampling: RateSampling,
    smoothing: Smoothing,
) -> Result<(), SmoothingError> {
    let smoothed = filter.smoothed(smoothing)?;
    let mut heading = HeadingIntegrator::new(sampling);
    let mut all_std = true;
    let mut rate_std = Vec::with_capacity(smoothed.len());
    for (k, estimate) in smoothed.iter().enumerate() {
        output.rate_dps[k] = estimate.rate_dps;
        output.heading_deg[k] = heading.push(output.time_s[k], estimate.rate_dps);
        match estimate.rate_std_dps {
            Some(s) => rate_std.push(s),
            None => all_std = false,
        }
    }
    output.rate_std_dps = (all_std && !smoothed.is_empty()).then_some(rate_std);
    Ok(())
}
