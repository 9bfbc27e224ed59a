//! Attitude filters: the body's orientation from fused body rates and the specific force, one
//! frame at a time (what `raig filter --attitude NAME` runs on the rate filters' output).

use crate::attitude::Quaternion;

/// What an attitude filter reports after a frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AttitudeEstimate {
    /// Body to earth (z up), Hamilton `[w, x, y, z]`; without a magnetometer the heading is
    /// relative to the start.
    pub q: Quaternion,
    /// The filter's estimate of the residual bias of the rates it was given (body x, y, z),
    /// deg/s: what it subtracted before integrating.
    pub bias_dps: [f64; 3],
    /// Whether the filter takes the body to be at rest at this frame.
    pub rest: bool,
    /// Whether this frame's specific force was used (false when it was not finite or not
    /// near gravity's size to be a direction: such frames are integrated by the rates alone).
    pub accel_used: bool,
    /// Whether the filter is re-acquiring its tilt from the specific force at this frame,
    /// after rates clipped at the gyros' full scale (the rates' integral is then wrong by an
    /// unknown angle, and gravity is the better tilt until the body rests).
    pub recovering: bool,
}

/// An attitude filter, stepped frame by frame. Its state lives inside; its parameters and the
/// coefficients derived from them are fixed at `build` (see [`crate::config::AttitudeConfig`]).
/// A step never allocates and never returns a non-finite quaternion.
pub trait AttitudeFilter: Send {
    /// The filter's registered name.
    fn name(&self) -> &str;
    /// Start again from the specific force `specific_force_mps2` (body x, y, z, m/s^2) of a
    /// body at rest: tilt from gravity, heading 0, no residual bias.
    fn reset(&mut self, specific_force_mps2: [f64; 3]);
    /// One frame `dt_s` after the previous one: the fused body rates (deg/s) and the specific
    /// force (m/s^2) measured over it. `rates_clipped`: a rate of this frame is at the gyros'
    /// full scale, so it says less than the rotation was (the caller knows the full scale).
    fn step(
        &mut self,
        dt_s: f64,
        rate_dps: [f64; 3],
        specific_force_mps2: [f64; 3],
        rates_clipped: bool,
    ) -> AttitudeEstimate;
}
