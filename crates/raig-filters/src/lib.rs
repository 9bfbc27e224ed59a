//! raig-filters: the rate filters (generic over the raig-core model traits), the stationary-start
//! bias calibration they all share, and `run_filter`, which drives any `RateFilter` over a
//! recording and integrates its heading.

pub mod calibration;
pub mod hmm;
pub mod mean;
pub mod run;

pub use calibration::{
    Calibration, CalibrationConfig, CalibrationError, CalibrationReference, CalibrationWarning,
};
pub use hmm::{HmmFilterConfig, StepOutput, WindowedForward};
pub use mean::{MeanFilter, MeanFilterConfig};
pub use run::{FilterOutput, run_filter};
