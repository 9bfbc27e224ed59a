//! raig-models: implementations of the raig-core model traits (noise, bias, motion, window)
//! and their serializable configs. Filters in `raig-filters` are generic over the traits; this
//! crate supplies the models the paper uses and that experiments name in TOML.

pub mod allan;
pub mod bias;

pub use bias::{CalibratedBias, CalibratedBiasConfig};
