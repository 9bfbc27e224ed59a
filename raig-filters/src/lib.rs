//! raig-filters: the rate filters (generic over the raig-core model traits), the stationary-start
//! bias calibration and the fault monitor they all share, and `run_filter`, which drives any
//! `RateFilter` over a recording and integrates its heading, and the RAIG filter's offline
//! passes (smoothing, Viterbi); and the `6d` attitude filter (`attitude`), which corrects the
//! fused body rates' attitude by gravity.

pub mod attitude;
pub mod calibration;
pub mod covariance;
pub mod dense;
pub mod faults;
pub mod hmm;
pub mod kalman;
mod kernel;
pub mod mean;
pub mod olc;
pub mod riccati;
pub mod run;
pub mod smooth;
pub mod structured;
pub mod zupt;

pub use attitude::{SixD, SixDCoefficients, SixDConfig, SixDState};
pub use calibration::{
    Calibration, CalibrationConfig, CalibrationError, CalibrationReference, CalibrationWarning,
};
pub use covariance::CorrelationSpec;
pub use faults::{FaultConfig, FaultInterval, FaultKind, FaultMonitor};
pub use hmm::{HmmFilterConfig, HmmGridConfig, StepOutput, WindowedForward};
pub use kalman::{
    GainMode, KalmanAlgorithm, KalmanFilter, KalmanFilterConfig, KalmanModel, KalmanParams,
    NoiseLevel,
};
pub use mean::{MeanFilter, MeanFilterConfig};
pub use olc::{OlcFilterConfig, OptimalLinearCombination};
pub use run::{
    FilterOutput, FrameLoop, run_filter, run_filter_observed, run_filter_range,
    run_filter_smoothed, smooth_output,
};
pub use zupt::{ZeroRateGatedMean, ZuptMeanConfig};

/// Does nothing but guarantees this crate (and the model crate it uses) is linked, so that its
/// typetag config registrations (`type = "mean"`, `"hmm"`, the models) are seen by a binary
/// that deserialises filter configs by name without otherwise naming a raig-filters item.
pub fn link_registered_configs() {
    std::hint::black_box(raig_models::link_registered_configs as fn());
}
