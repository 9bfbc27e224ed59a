//! raig-core: the shared vocabulary of raig (grids, recordings, model and filter traits,
//! serializable configs, heading metrics, mountings and attitude, the attitude-filter trait, size caps, errors). Light by design: no linear algebra, no I/O
//! formats, no plotting.
//!
//! The crates around it implement these traits (`raig-models`), run them (`raig-filters`),
//! read and write data (`raig-io`), simulate the paper's testbed (`raig-sim`), put them
//! together for a robot or Python (`raig-fuse`), drive experiments (`raig-bench`) and make
//! the `raig` command (`raig-cli`).

pub mod attitude;
pub mod budget;
pub mod config;
pub mod duration;
pub mod error;
pub mod filter;
pub mod grid;
pub mod heading;
pub mod lanes;
pub mod models;
pub mod orientation;
pub mod recording;
pub mod units;

pub use attitude::{Attitude, Axis, Rotation};
pub use config::{
    AttitudeConfig, BiasModelConfig, BiasRandomWalkForm, BuildContext, FilterConfig,
    GaussianNoiseForm, MotionModelConfig, NoiseModelConfig, RateRandomWalkForm, Validate,
    WindowConfig,
};
pub use duration::Seconds;
pub use error::{ConfigError, RecordingError, excerpt, excerpt_within};
pub use filter::{
    ArrayShape, FilterDiagnostics, InitialConditions, PosteriorView, RateEstimate, RateFilter,
    ResetError, Smoothing, SmoothingError,
};
pub use grid::{RateGrid, WindowSpan};
pub use heading::{HeadingIntegrator, RateSampling, heading_error_deg, integrate_heading};
pub use models::{
    BiasModel, MotionModel, NoiseModel, Quadratic, RateObservation, StateWindow, StepContext,
};
pub use orientation::{AttitudeEstimate, AttitudeFilter};
pub use recording::{
    Frame, Metadata, PLAUSIBLE_RATE_DPS, Recording, RecordingColumns, StepCounts, check_frame,
    median_step_s,
};
