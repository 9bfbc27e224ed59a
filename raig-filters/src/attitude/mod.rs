//! `6d`: the attitude of the fused (RAIG) body rates corrected by gravity, the filter behind
//! `raig filter --attitude 6d`. Parameters ([`SixDConfig`]), the coefficients derived from them
//! for a sample period ([`SixDCoefficients`]) and the state ([`SixDState`]) are kept apart, and
//! each sensor has its own update, as in VQF (Laidig and Seel, 2023).
//!
//! The design, in the terms of that paper:
//! - **Strapdown in an almost inertial frame.** The rates, less the filter's residual bias, are
//!   integrated into `q_gyr` (body to an inertial frame `I` that drifts only as the gyros do).
//! - **Tilt from gravity, low-pass filtered in `I`.** The specific force is rotated into `I`
//!   and low-pass filtered there (second-order Butterworth, time constant `tau_acc_s`): in `I`
//!   gravity is constant while the platform's own accelerations average out, so the filter
//!   needs no model of them. The correction `q_acc` (`I` to earth, about horizontal axes only)
//!   turns the filtered direction onto the vertical at every frame; the estimate is
//!   `q = q_acc q_gyr`. The heading is the rates' alone.
//! - **Bias from gravity in motion.** The correction's rate, seen in the body frame, is the
//!   horizontal part of the rates' residual bias with its sign turned: an integral term with
//!   time constant `motion_bias_tau_s` learns it (a Mahony-style PI loop, far slower than the
//!   tilt correction so that the two do not interact).
//! - **Rests.** The body is at rest when the low-passed rates are below `rest_gyro_dps` and the
//!   specific force stays within `rest_accel_mps2` of its low-passed value for `rest_min_s`;
//!   at rest every axis's residual bias is pulled to the low-passed rate (time constant
//!   `rest_bias_tau_s`). With a RAIG rate filter underneath, which learns each axis's gyro
//!   biases at its own rests, that residual is small: the attitude filter mostly corrects the
//!   tilt and leaves the heading to the RAIG filter.
//! - **Rates at full scale.** A frame whose rates were clipped at the gyros' full scale (the
//!   caller knows the scale) leaves the rates' integral wrong by an angle no later frame can
//!   tell: the tilt is lost, and gravity, even through the platform's accelerations, is the
//!   better tilt. The filter then re-acquires it: the specific force in `I` is low-pass
//!   filtered with the short time constant `recovery_tau_acc_s` (first order) instead, and no
//!   bias is learnt from the correction (it repairs the clipping, not a bias), until the next
//!   rest or `recovery_max_s` after the last clipped frame, when the slow filter takes over
//!   from where the fast one is. This is the "angular rate recovery" of Fusion (Madgwick et
//!   al., x-io Technologies), which restarts its high initial gain when a gyro reaches its
//!   range, with the end at a rest, where gravity is the tilt.

mod config;

use raig_core::attitude::{Quaternion, conjugate, exp_rotation, multiply, normalise, rotate};
use raig_core::{AttitudeEstimate, AttitudeFilter};

pub use config::SixDConfig;

/// A second-order Butterworth low-pass filter's coefficients, for one time constant and sample
/// period (bilinear transform with a pre-warped cut-off `sqrt(2) / (2 pi tau)`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LowPass {
    b: [f64; 3],
    a: [f64; 2],
}

impl LowPass {
    /// The filter of time constant `tau_s` at sample period `period_s` (both positive).
    pub fn new(tau_s: f64, period_s: f64) -> Self {
        let cutoff_hz = std::f64::consts::SQRT_2 / (2.0 * std::f64::consts::PI * tau_s);
        let c = (std::f64::consts::PI * cutoff_hz * period_s).tan();
        let c2 = c * c;
        let d = c2 + std::f64::consts::SQRT_2 * c + 1.0;
        let b0 = c2 / d;
        Self {
            b: [b0, 2.0 * b0, b0],
            a: [
                2.0 * (c2 - 1.0) / d,
                (1.0 - std::f64::consts::SQRT_2 * c + c2) / d,
            ],
        }
    }

    /// The state of a filter that has seen `x` for ever (its output is `x`).
    pub fn steady(&self, x: [f64; 3]) -> LowPassState {
        LowPassState {
            s1: x.map(|v| (1.0 - self.b[0]) * v),
            s2: x.map(|v| (self.b[2] - self.a[1]) * v),
        }
    }

    /// Filter one sample of three channels (transposed direct form II); returns the output.
    pub fn step(&self, state: &mut LowPassState, x: [f64; 3]) -> [f64; 3] {
        let mut y = [0.0; 3];
        for i in 0..3 {
            y[i] = self.b[0] * x[i] + state.s1[i];
            state.s1[i] = self.b[1] * x[i] - self.a[0] * y[i] + state.s2[i];
            state.s2[i] = self.b[2] * x[i] - self.a[1] * y[i];
        }
        y
    }
}

/// The two delay lines of a three-channel [`LowPass`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LowPassState {
    s1: [f64; 3],
    s2: [f64; 3],
}

/// What [`SixDConfig`] becomes for one sample period: the filters' coefficients and gains.
#[derive(Clone, Debug, PartialEq)]
pub struct SixDCoefficients {
    /// The nominal sample period the coefficients are for, s.
    pub period_s: f64,
    /// The specific force's low-pass in the inertial frame.
    pub accel: LowPass,
    /// The rest detector's low-pass (rates and specific force).
    pub rest: LowPass,
    /// The parameters.
    pub params: SixDConfig,
}

impl SixDCoefficients {
    /// The coefficients of `params` at `period_s` (validated by the caller).
    pub fn new(params: &SixDConfig, period_s: f64) -> Self {
        Self {
            period_s,
            accel: LowPass::new(params.tau_acc_s, period_s),
            rest: LowPass::new(params.rest_filter_tau_s, period_s),
            params: params.clone(),
        }
    }
}

/// The `6d` filter's state: everything that changes frame by frame.
#[derive(Clone, Debug, PartialEq)]
pub struct SixDState {
    /// Body to the almost inertial frame: the rates' strapdown integral.
    pub q_gyr: Quaternion,
    /// The inertial frame to earth: the tilt correction (about horizontal axes).
    pub q_acc: Quaternion,
    /// The specific force's low-pass in the inertial frame.
    pub accel_lp: LowPassState,
    /// The low-passed specific force in the inertial frame that the tilt is aligned with (the
    /// output of the low-pass in use), m/s^2.
    pub accel_lp_out: [f64; 3],
    /// Re-acquiring the tilt after clipped rates: the fast low-pass's output, m/s^2 (in `I`).
    pub recovery_lp: [f64; 3],
    /// How long the re-acquisition may still last without a rest, s (0: not re-acquiring).
    pub recovery_left_s: f64,
    /// The residual bias of the rates, body frame, rad/s.
    pub bias_rad_s: [f64; 3],
    /// The rest detector's low-pass of the rates, rad/s.
    pub rest_rate_lp: LowPassState,
    /// The rest detector's low-pass of the specific force, m/s^2.
    pub rest_accel_lp: LowPassState,
    /// How long the rest detector has seen stillness without a break, s.
    pub still_for_s: f64,
}

impl SixDState {
    /// At rest with specific force `f` (m/s^2, body): tilt from gravity, heading 0, no bias.
    /// A force that gives no direction (zero, not finite) starts level.
    pub fn at_rest(coefficients: &SixDCoefficients, f: [f64; 3]) -> Self {
        let q_acc = match unit(f) {
            Some(up) => level_from(up),
            None => IDENTITY,
        };
        let f_lp = if unit(f).is_some() {
            f
        } else {
            [0.0, 0.0, 1.0]
        };
        Self {
            q_gyr: IDENTITY,
            q_acc,
            accel_lp: coefficients.accel.steady(f_lp),
            accel_lp_out: f_lp,
            recovery_lp: f_lp,
            recovery_left_s: 0.0,
            bias_rad_s: [0.0; 3],
            rest_rate_lp: coefficients.rest.steady([0.0; 3]),
            rest_accel_lp: coefficients
                .rest
                .steady(if finite(f) { f } else { [0.0; 3] }),
            still_for_s: 0.0,
        }
    }

    /// The estimate, body to earth.
    pub fn quaternion(&self) -> Quaternion {
        normalise(multiply(self.q_acc, self.q_gyr))
    }
}

/// The `6d` attitude filter: parameters and coefficients, and its state.
#[derive(Clone, Debug)]
pub struct SixD {
    coefficients: SixDCoefficients,
    state: SixDState,
    rest: bool,
}

const IDENTITY: Quaternion = [1.0, 0.0, 0.0, 0.0];

impl SixD {
    /// The filter of `coefficients`, level and at rest until [`AttitudeFilter::reset`].
    pub fn new(coefficients: SixDCoefficients) -> Self {
        let state = SixDState::at_rest(&coefficients, [0.0, 0.0, 1.0]);
        Self {
            coefficients,
            state,
            rest: false,
        }
    }

    /// The state (to inspect, or to save and restore with [`SixD::set_state`]).
    pub fn state(&self) -> &SixDState {
        &self.state
    }

    /// Replace the state.
    pub fn set_state(&mut self, state: SixDState) {
        self.state = state;
    }

    /// The coefficients.
    pub fn coefficients(&self) -> &SixDCoefficients {
        &self.coefficients
    }

    /// The rest detector on one frame of rates (deg/s) and specific force (m/s^2): whether
    /// the body has been still for `rest_min_s`.
    pub fn update_rest(&mut self, dt_s: f64, rate_dps: [f64; 3], f: [f64; 3]) -> bool {
        let p = &self.coefficients.params;
        let filter = &self.coefficients.rest;
        let rate = rate_dps.map(f64::to_radians);
        let rate_lp = filter.step(&mut self.state.rest_rate_lp, rate);
        let still_rate = norm(rate_lp).to_degrees() < p.rest_gyro_dps;
        let still_accel = if finite(f) {
            let f_lp = filter.step(&mut self.state.rest_accel_lp, f);
            norm([0, 1, 2].map(|i| f[i] - f_lp[i])) < p.rest_accel_mps2
        } else {
            false
        };
        if still_rate && still_accel {
            self.state.still_for_s += dt_s;
        } else {
            self.state.still_for_s = 0.0;
        }
        self.rest = self.state.still_for_s >= p.rest_min_s;
        if self.rest {
            let k = (dt_s / p.rest_bias_tau_s).min(1.0);
            for (b, r) in self.state.bias_rad_s.iter_mut().zip(rate_lp) {
                *b += k * (r - *b);
            }
        }
        self.rest
    }

    /// Whether the filter is re-acquiring its tilt after clipped rates.
    pub fn recovering(&self) -> bool {
        self.state.recovery_left_s > 0.0
    }

    /// The recovery update, after the rest detector's: a frame with `rates_clipped` starts
    /// (or prolongs) the tilt's re-acquisition from the specific force; a rest, or
    /// `recovery_max_s` without a clipped frame, ends it, the slow low-pass taking over from
    /// the fast one's output.
    pub fn update_recovery(&mut self, dt_s: f64, rates_clipped: bool) {
        let p = &self.coefficients.params;
        if rates_clipped {
            if !self.recovering() {
                self.state.recovery_lp = self.state.accel_lp_out;
            }
            self.state.recovery_left_s = p.recovery_max_s;
        } else if self.recovering() {
            if dt_s.is_finite() && dt_s > 0.0 {
                self.state.recovery_left_s -= dt_s;
            }
            if self.rest || self.state.recovery_left_s <= 0.0 {
                self.state.recovery_left_s = 0.0;
                self.state.accel_lp = self.coefficients.accel.steady(self.state.recovery_lp);
            }
        }
    }

    /// The gyro update: integrate the rates (deg/s) less the residual bias over `dt_s`.
    pub fn update_gyro(&mut self, dt_s: f64, rate_dps: [f64; 3]) {
        if !(finite(rate_dps) && dt_s.is_finite() && dt_s > 0.0) {
            return;
        }
        let b = self.state.bias_rad_s;
        let phi = [0, 1, 2].map(|i| (rate_dps[i].to_radians() - b[i]) * dt_s);
        self.state.q_gyr = normalise(multiply(self.state.q_gyr, exp_rotation(phi)));
    }

    /// The accelerometer update: the specific force (m/s^2, body) into the inertial frame,
    /// low-pass filtered there, its direction turned onto the vertical; in motion, the
    /// correction's rate teaches the horizontal bias. Returns whether `f` was used (a force
    /// that is not finite or has no direction is not).
    pub fn update_accel(&mut self, dt_s: f64, f: [f64; 3]) -> bool {
        if !(finite(f) && unit(f).is_some() && dt_s.is_finite() && dt_s > 0.0) {
            return false;
        }
        let f_inertial = rotate(self.state.q_gyr, f);
        let p = &self.coefficients.params;
        let recovering = self.state.recovery_left_s > 0.0;
        let f_lp = if recovering {
            let k = (dt_s / p.recovery_tau_acc_s).min(1.0);
            for (r, x) in self.state.recovery_lp.iter_mut().zip(f_inertial) {
                *r += k * (x - *r);
            }
            self.state.recovery_lp
        } else {
            self.coefficients
                .accel
                .step(&mut self.state.accel_lp, f_inertial)
        };
        self.state.accel_lp_out = f_lp;
        let Some(up) = unit(rotate(self.state.q_acc, f_lp)) else {
            return true;
        };
        let before = self.state.quaternion();
        let correction = tilt_onto_vertical(up);
        self.state.q_acc = normalise(multiply(correction, self.state.q_acc));
        if p.motion_bias && !self.rest && !recovering {
            // The correction as a rotation vector in earth, its rate in the body frame.
            let angle = 2.0
                * correction[1..]
                    .iter()
                    .map(|v| v * v)
                    .sum::<f64>()
                    .sqrt()
                    .atan2(correction[0]);
            let axis = unit([correction[1], correction[2], correction[3]]);
            if let Some(axis) = axis {
                let rate_earth = axis.map(|a| a * angle / dt_s);
                let rate_body = rotate(conjugate(before), rate_earth);
                let k = (dt_s / p.motion_bias_tau_s).min(1.0);
                for (b, c) in self.state.bias_rad_s.iter_mut().zip(rate_body) {
                    *b -= k * c;
                }
            }
        }
        true
    }
}

impl AttitudeFilter for SixD {
    fn name(&self) -> &str {
        "6d"
    }

    fn reset(&mut self, specific_force_mps2: [f64; 3]) {
        self.state = SixDState::at_rest(&self.coefficients, specific_force_mps2);
        self.rest = false;
    }

    fn step(
        &mut self,
        dt_s: f64,
        rate_dps: [f64; 3],
        specific_force_mps2: [f64; 3],
        rates_clipped: bool,
    ) -> AttitudeEstimate {
        let rest = self.update_rest(dt_s, rate_dps, specific_force_mps2);
        self.update_recovery(dt_s, rates_clipped);
        self.update_gyro(dt_s, rate_dps);
        let accel_used = self.update_accel(dt_s, specific_force_mps2);
        AttitudeEstimate {
            q: self.state.quaternion(),
            bias_dps: self.state.bias_rad_s.map(f64::to_degrees),
            rest,
            accel_used,
            recovering: self.recovering(),
        }
    }
}

fn finite(v: [f64; 3]) -> bool {
    v.iter().all(|x| x.is_finite())
}

fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// `v / |v|`, or `None` for a vector too short (or not finite) to give a direction.
fn unit(v: [f64; 3]) -> Option<[f64; 3]> {
    let n = norm(v);
    (n.is_finite() && n > 1e-9).then(|| v.map(|x| x / n))
}

/// The attitude of roll and pitch from the direction `up` of the specific force at rest (the
/// body's up in its own frame) and yaw 0 (Z-Y-X): `roll = atan2(up_y, up_z)`, `pitch =
/// atan2(-up_x, hypot(up_y, up_z))`.
fn level_from(up: [f64; 3]) -> Quaternion {
    let roll = up[1].atan2(up[2]);
    let pitch = (-up[0]).atan2(up[1].hypot(up[2]));
    let (r, p) = (0.5 * roll, 0.5 * pitch);
    multiply([p.cos(), 0.0, p.sin(), 0.0], [r.cos(), r.sin(), 0.0, 0.0])
}

/// The shortest rotation taking the unit vector `up` onto `[0, 0, 1]` (about a horizontal
/// axis): `[cos(a/2), sin(a/2) n]` with `n = up x z / |up x z|`, in the half-angle form that
/// stays exact near 0 and is defined up to (not at) a body upside down, where it turns about
/// x.
fn tilt_onto_vertical(up: [f64; 3]) -> Quaternion {
    // q = (1 + up.z, up.y, -up.x, 0) normalised is the half-way form of the rotation.
    let w = 1.0 + up[2];
    if w < 1e-12 {
        return [0.0, 1.0, 0.0, 0.0];
    }
    normalise([w, up[1], -up[0], 0.0])
}

#[cfg(test)]
mod tests;
