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
    /// The calibration segment's residuals (reading minus bias, and minus truth for a
    /// truth-referenced calibration), frame-major: `frames x n` values, deg/s. Filters that
    /// estimate covariances between gyros (the Kalman filter's empirical correlation, the
    /// optimal linear combination) read them; empty when the conditions were not made from a
    /// calibration.
    pub residuals_dps: Vec<f64>,
}

impl InitialConditions {
    /// Zero biases and the given per-sample noise for `n` gyros.
    pub fn zero_bias(n: usize, noise_std_dps: f64, sample_period_s: f64) -> Self {
        Self {
            biases_dps: vec![0.0; n],
            noise_std_dps: vec![noise_std_dps; n],
            sample_period_s,
            residuals_dps: Vec::new(),
        }
    }

    /// Number of gyros.
    pub fn n_gyros(&self) -> usize {
        self.biases_dps.len()
    }

    /// Frames in [`Self::residuals_dps`].
    pub fn residual_frames(&self) -> usize {
        self.residuals_dps.len() / self.n_gyros().max(1)
    }
}

/// Why a filter cannot start from the given initial conditions.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum ResetError {
    /// Initial conditions for another number of gyros than the filter was built for.
    #[error("initial conditions for {found} gyros, the filter was built for {expected}")]
    GyroCount {
        /// Gyros the filter was built for.
        expected: usize,
        /// Gyros in the initial conditions.
        found: usize,
    },
    /// Initial conditions at another sample period than the filter was built for.
    #[error(
        "initial conditions at a sample period of {found_s} s, the filter was built for {expected_s} s"
    )]
    SamplePeriod {
        /// Period the filter was built for, s.
        expected_s: f64,
        /// Period of the initial conditions, s.
        found_s: f64,
    },
    /// A quantity estimated from the calibration segment needs more frames than it has.
    #[error(
        "{what} needs at least {needed} calibration frames, the calibration segment has {found}; use a longer calibration period"
    )]
    TooFewFrames {
        /// What is being estimated.
        what: String,
        /// Frames needed.
        needed: usize,
        /// Frames available.
        found: usize,
    },
    /// A matrix that must be positive definite is not.
    #[error("{what} is not positive definite: {detail}")]
    NotPositiveDefinite {
        /// Which matrix.
        what: String,
        /// Why, with the offending values where they help.
        detail: String,
    },
    /// An initial value that cannot be used (a zero noise level for a filter that divides by it).
    #[error("{what}: {detail}")]
    Invalid {
        /// Which value.
        what: String,
        /// Why.
        detail: String,
    },
}

/// The array a filter runs on: its gyro count and sample period, learnt once (from the
/// `BuildContext` a config builds with, or at the first `reset` of a filter made directly);
/// every later `reset` refuses initial conditions of another shape with the typed error.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ArrayShape {
    n_gyros: Option<usize>,
    sample_period_s: Option<f64>,
}

impl ArrayShape {
    /// Relative difference of sample periods still taken as the same period.
    pub const PERIOD_TOLERANCE: f64 = 1e-6;

    /// The shape of a built filter.
    pub fn new(n_gyros: usize, sample_period_s: f64) -> Self {
        Self {
            n_gyros: Some(n_gyros),
            sample_period_s: Some(sample_period_s),
        }
    }

    /// Check `init` against the shape, learning whatever is not known yet.
    pub fn check(&mut self, init: &InitialConditions) -> Result<(), ResetError> {
        let found = init.n_gyros();
        match self.n_gyros {
            Some(expected) if expected != found => {
                return Err(ResetError::GyroCount { expected, found });
            }
            _ => self.n_gyros = Some(found),
        }
        let found_s = init.sample_period_s;
        match self.sample_period_s {
            Some(expected_s) if expected_s.is_finite() => {
                let same =
                    (found_s - expected_s).abs() <= Self::PERIOD_TOLERANCE * expected_s.abs();
                if same {
                    Ok(())
                } else {
                    Err(ResetError::SamplePeriod {
                        expected_s,
                        found_s,
                    })
                }
            }
            _ => {
                self.sample_period_s = Some(found_s);
                Ok(())
            }
        }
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

/// A filter's current belief over a window of rate states, for inspection (rerun logging).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PosteriorView<'a> {
    /// Rate of the first state of the window, deg/s.
    pub first_rate_dps: f64,
    /// Spacing of the states, deg/s.
    pub resolution_dps: f64,
    /// Normalised probabilities of the window's states.
    pub probabilities: &'a [f64],
    /// The prefilter rate that placed the window, deg/s.
    pub prefilter_dps: f64,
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

    /// Forget everything and start from `init`. Fails, naming the quantity, when the
    /// conditions do not fit the filter (another gyro count, too short a calibration for a
    /// covariance the filter estimates from it, a zero noise level it must divide by).
    fn reset(&mut self, init: &InitialConditions) -> Result<(), ResetError>;

    /// Consume one frame; `dt_s` is the time since the previous frame (the nominal period for
    /// the first frame).
    fn step(&mut self, frame: &Frame<'_>, dt_s: f64) -> RateEstimate;

    /// Counters and fractions gathered since `reset` (re-initialisations, dropped mass...).
    fn diagnostics(&self) -> FilterDiagnostics {
        FilterDiagnostics::new()
    }

    /// The belief after the last step, for filters over a state grid (`None` for the others).
    fn posterior_view(&self) -> Option<PosteriorView<'_>> {
        None
    }

    /// Keep, from the next `reset` on, what [`smoothed`](Self::smoothed) needs (an offline
    /// pass over the whole run). Filters without a backward pass refuse (the default).
    fn enable_smoothing(&mut self) -> Result<(), SmoothingError> {
        Err(SmoothingError::Unsupported {
            filter: self.name().to_string(),
        })
    }

    /// The estimates of every frame stepped since `reset`, using the whole run: one per frame,
    /// in order. Needs [`enable_smoothing`](Self::enable_smoothing) before the run.
    fn smoothed(&self, smoothing: Smoothing) -> Result<Vec<RateEstimate>, SmoothingError> {
        let _ = smoothing;
        Err(SmoothingError::Unsupported {
            filter: self.name().to_string(),
        })
    }
}

/// An offline pass that uses the future of the log too (`raig filter --smooth`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Smoothing {
    /// Forward-backward: each frame's posterior given the whole log
    /// (`fixed-interval`).
    FixedInterval,
    /// Each frame's posterior given the log up to `lag_s` seconds later (`lag:2s`): what an
    /// online filter that may wait `lag_s` reports.
    FixedLag {
        /// How far ahead each estimate looks, s.
        lag_s: f64,
    },
    /// The most probable rate path given the whole log (`viterbi`).
    Viterbi,
}

impl std::str::FromStr for Smoothing {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let expected = "`fixed-interval`, `lag:DURATION` (e.g. `lag:2s`) or `viterbi`";
        match text.trim() {
            "fixed-interval" => Ok(Self::FixedInterval),
            "viterbi" => Ok(Self::Viterbi),
            other => match other.strip_prefix("lag:") {
                Some(lag) => {
                    let lag_s = lag
                        .parse::<crate::Seconds>()
                        .map_err(|e| format!("in `{other}`: {e}"))?
                        .as_secs();
                    Ok(Self::FixedLag { lag_s })
                }
                None => Err(format!("expected {expected}, found `{other}`")),
            },
        }
    }
}

impl serde::Serialize for Smoothing {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_str(self)
    }
}

impl<'de> serde::Deserialize<'de> for Smoothing {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let text = String::deserialize(deserializer)?;
        text.parse().map_err(serde::de::Error::custom)
    }
}

impl std::fmt::Display for Smoothing {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::FixedInterval => write!(f, "fixed-interval"),
            Self::FixedLag { lag_s } => write!(f, "lag:{lag_s}s"),
            Self::Viterbi => write!(f, "viterbi"),
        }
    }
}

/// Why a smoothing pass cannot run.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum SmoothingError {
    /// The filter has no backward pass.
    #[error("the `{filter}` filter has no backward pass: smoothing needs the RAIG filter (`hmm`)")]
    Unsupported {
        /// The filter's name.
        filter: String,
    },
    /// `smoothed` without `enable_smoothing` before the run.
    #[error("smoothing was not enabled before the run")]
    NotRecorded,
    /// The filter could not start.
    #[error(transparent)]
    Reset(#[from] ResetError),
    /// A streaming filter (frames one at a time, no end) was asked to smooth.
    #[error(
        "a filter stepped frame by frame cannot smooth (its config says `smooth = \"{smoothing}\"`): run it over the whole log instead"
    )]
    Streaming {
        /// The pass the config asked for.
        smoothing: Smoothing,
    },
}

impl<T: RateFilter + ?Sized> RateFilter for Box<T> {
    fn name(&self) -> &str {
        (**self).name()
    }
    fn reset(&mut self, init: &InitialConditions) -> Result<(), ResetError> {
        (**self).reset(init)
    }
    fn step(&mut self, frame: &Frame<'_>, dt_s: f64) -> RateEstimate {
        (**self).step(frame, dt_s)
    }
    fn diagnostics(&self) -> FilterDiagnostics {
        (**self).diagnostics()
    }
    fn posterior_view(&self) -> Option<PosteriorView<'_>> {
        (**self).posterior_view()
    }
    fn enable_smoothing(&mut self) -> Result<(), SmoothingError> {
        (**self).enable_smoothing()
    }
    fn smoothed(&self, smoothing: Smoothing) -> Result<Vec<RateEstimate>, SmoothingError> {
        (**self).smoothed(smoothing)
    }
}
