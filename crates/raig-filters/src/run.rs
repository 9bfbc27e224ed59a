//! Drive any `RateFilter` over a recording: reset from a calibration, step every frame,
//! integrate the heading; the output columns are what `raig filter` writes.

use raig_core::{
    FilterDiagnostics, Frame, HeadingIntegrator, InitialConditions, RateEstimate, RateFilter,
    RateSampling, Recording, ResetError,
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
    mut observe: O,
) -> Result<FilterOutput, ResetError>
where
    F: RateFilter + ?Sized,
    O: FnMut(usize, &Frame<'_>, &RateEstimate, &F),
{
    filter.reset(init)?;
    let frames = recording.len();
    let mut rate_dps = Vec::with_capacity(frames);
    let mut rate_std: Vec<f64> = Vec::with_capacity(frames);
    let mut all_std = true;
    let mut heading_deg = Vec::with_capacity(frames);
    let mut heading = HeadingIntegrator::new(sampling);
    let mut previous_time = None;
    for (k, frame) in recording.frames().enumerate() {
        let dt_s = previous_time.map_or(init.sample_period_s, |t| frame.time_s - t);
        previous_time = Some(frame.time_s);
        let estimate = filter.step(&frame, dt_s);
        observe(k, &frame, &estimate, filter);
        rate_dps.push(estimate.rate_dps);
        match estimate.rate_std_dps {
            Some(s) => rate_std.push(s),
            None => all_std = false,
        }
        heading_deg.push(heading.push(frame.time_s, estimate.rate_dps));
    }
    Ok(FilterOutput {
        time_s: recording.time_s().to_vec(),
        rate_dps,
        rate_std_dps: (all_std && frames > 0).then_some(rate_std),
        heading_deg,
        diagnostics: filter.diagnostics(),
    })
}
