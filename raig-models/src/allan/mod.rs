//! Noise characterisation of gyros: Allan-family deviations (`deviation`), their confidence
//! intervals (`edf`), the IEEE Std 952 noise terms read off and fitted from a curve (`terms`),
//! the correlation between gyros (`correlation`) and the virtual-gyro scaling with n (`scaling`).
//!
//! Conventions: inputs are rates in deg/s sampled every `tau0_s` seconds (or angles in deg);
//! deviations come out in deg/s; noise terms carry their unit in their name.

pub mod correlation;
pub mod deviation;
pub mod edf;
mod kernels;
pub mod scaling;
pub mod terms;

pub use correlation::{CorrelationMatrix, correlation_matrix};
pub use deviation::{AllanCurve, AllanError, CurvePoint, Deviation, Phase, TauSet, allan_curves};
pub use edf::{EDF_METHOD, ONE_SIGMA};
pub use scaling::{ScalingRow, virtual_gyro_scaling};
pub use terms::{
    FittedTerms, KalibrImu, NoiseReport, PaperFigures, ReadOffTerm, noise_report, noise_taus,
    paper_curve, paper_figures,
};
