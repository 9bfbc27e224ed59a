//! raig-models: implementations of the raig-core model traits (noise, bias, motion, window)
//! and their serializable configs. Filters in `raig-filters` are generic over the traits; this
//! crate supplies the models the paper uses and that experiments name in TOML. The Allan
//! analysis (`allan`) sits behind the default feature `allan`, which raig-filters leaves off.

#[cfg(feature = "allan")]
pub mod allan;
pub mod bias;
pub mod gated;
pub mod learned;
pub mod motion;
pub mod noise;
pub mod observation;
pub mod window;

pub use bias::{
    CalibratedBias, CalibratedBiasConfig, RandomWalkBias, RandomWalkBiasConfig,
    RateRandomWalkBiasConfig,
};
pub use gated::{InputGated, InputGatedConfig};
pub use learned::{LearnedMotion, LearnedMotionConfig, LearnedMotionError};
pub use motion::{
    StillOrMoving, StillOrMovingConfig, Uninformative, UninformativeConfig, ZeroVelocity,
    ZeroVelocityConfig,
};
pub use noise::{GaussianNoise, GaussianNoiseConfig, StudentTNoise, StudentTNoiseConfig};
pub use observation::{InputRate, InputRateConfig};
pub use window::{FullGrid, FullGridConfig, PrefilterWindow, PrefilterWindowConfig};

/// Does nothing but guarantees this crate is linked, so that its typetag model registrations
/// are seen by binaries that deserialise model configs by name only.
pub fn link_registered_configs() {}
