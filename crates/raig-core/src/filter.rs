//! The streaming interface every rate filter implements (`RateFilter`): reset from initial
//! conditions, then step frame by frame, each step returning a rate estimate.

use std::collections::BTreeMap;

use crate::recording::Frame;

/// What a filter starts from: per-gyro biases and white-noise levels, usually from the shared
/// stationary-start calibration.
#[derive(Clone, Debug, PartialEq)]
pub struct InitialConditions {
    /// Initial bias of each gyro, deg/s.
    pub biases_dps: Vec<f64>,
    /// Per-sample white-noise standard deviation of each gyro, deg/s.
    pub noise_std_dps: Vec<f64>,
    /// Nominal time between frames, s.
    pub sample_period_s: f64,
}

impl InitialConditions {
    /// Zero biases and the given per-sample noise for `n` gyros.
    pub fn zero_bias(n: usize, noise_std_dps: f64, sample_period_s: f64) -> Self {
        Self {
            biases_dps: vec![0.0; n],
            noise_std_dps: vec![noise_std_dps; n],
            sample_period_s,
        }
    }

    /// Number of gyros.
    pub fn n_gyros(&self) -> usize {
        self.biases_dps.len()
    }
}

/// One step's output.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RateEstimate {
    /// Estimated angular rate, deg/s. Always finite.
    pub rate_dps: f64,
    /// One-sigma uncertainty of the estimate, deg/s, for filters that have one.
    pub rate_std_dps: Option<f64>,
}

/// Named end-of-run diagnostics (counts, fractions), sorted by name for stable output.
pub type FilterDiagnostics = BTreeMap<String, f64>;

/// A streaming angular-rate filter over an array of gyros.
///
/// Implementers guarantee: after `reset`, `step` accepts frames whose `rates_dps` has
/// `init.n_gyros()` entries and returns a finite estimate for finite input (no NaN ever leaves
/// a filter); a step does not allocate; the same frames after the same `reset` give
/// bit-identical estimates.
pub trait RateFilter: Send {
    /// A short name for reports (`mean`, `hmm`, `kalman`).
    fn name(&self) -> &str;

    /// Forget everything and start from `init`.
    fn reset(&mut self, init: &InitialConditions);

    /// Consume one frame; `dt_s` is the time since the previous frame (the nominal period for
    /// the first frame).
    fn step(&mut self, frame: &Frame<'_>, dt_s: f64) -> RateEstimate;

    /// Counters and fractions gathered since `reset` (re-initialisations, dropped mass...).
    fn diagnostics(&self) -> FilterDiagnostics {
        FilterDiagnostics::new()
    }
}

impl<T: RateFilter + ?Sized> RateFilter for Box<T> {
    fn name(&self) -> &str {
        (**self).name()
    }
    fn reset(&mut self, init: &InitialConditions) {
        (**self).reset(init);
    }
    fn step(&mut self, frame: &Frame<'_>, dt_s: f64) -> RateEstimate {
        (**self).step(frame, dt_s)
    }
    fn diagnostics(&self) -> FilterDiagnostics {
        (**self).diagnostics()
    }
}
