//! The fused estimate as ROS 2 `sensor_msgs/msg/Imu` messages, one per fused frame: what
//! `raig filter -o fused.mcap` writes for robot_localization, Nav2 or a flight stack.
//! Angular velocity is the three body axes' fused rates in rad/s, its covariance diagonal the
//! filters' posterior variances (all zero, "unknown", when a filter gives none); the
//! orientation is the attitude filter's (body to earth, z up; covariance unknown), else absent
//! (`orientation_covariance[0] = -1`, as the message defines); the linear acceleration is the
//! array's mean specific force when it was read, else absent the same way.

use raig_core::AttitudeEstimate;
use raig_core::attitude::Axis;
use raig_filters::FilterOutput;
use raig_io::bag::cdr::ImuMessage;

/// The topic `raig filter` writes its estimate on.
pub const FUSED_TOPIC: &str = "/raig/imu";

/// The frame id of the fused messages: the array's body frame.
pub const FUSED_FRAME_ID: &str = "raig_body";

/// Why the fused estimate cannot be written as Imu messages.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum FusedBagError {
    /// An axis is missing: the message carries all three.
    #[error(
        "a sensor_msgs/msg/Imu carries the three body axes; body {0} was not fused (--axes xyz)"
    )]
    MissingAxis(Axis),
    /// A frame's time has no stamp in ns.
    #[error("frame {frame}: time {time_s} s has no ns stamp after {start_ns} ns")]
    Stamp {
        /// The frame.
        frame: usize,
        /// Its time, s.
        time_s: f64,
        /// The first stamp.
        start_ns: i64,
    },
    /// The attitude or specific force has another frame count than the rates.
    #[error("{what} has {found} frames; the fused rates have {expected}")]
    Frames {
        /// Which.
        what: &'static str,
        /// Its frames.
        found: usize,
        /// The rates'.
        expected: usize,
    },
}

/// Every fused frame of `outputs` (body x, y and z) as a message, to `f` in order, stamped
/// `start_stamp_ns` plus its `t_s` in ns; `attitude` and `force_mps2` (the array's mean
/// specific force, body frame), when given, have one entry per fused frame.
pub fn for_each_fused_message<E: From<FusedBagError>>(
    outputs: &[(Axis, FilterOutput)],
    attitude: Option<&[AttitudeEstimate]>,
    force_mps2: Option<&[[f64; 3]]>,
    start_stamp_ns: i64,
    mut f: impl FnMut(&ImuMessage) -> Result<(), E>,
) -> Result<(), E> {
    let axis = |a: Axis| {
        outputs
            .iter()
            .find(|(b, _)| *b == a)
            .map(|(_, o)| o)
            .ok_or(FusedBagError::MissingAxis(a))
    };
    let [x, y, z] = [axis(Axis::X)?, axis(Axis::Y)?, axis(Axis::Z)?];
    let frames = x.time_s.len();
    for (what, found) in [
        ("the attitude", attitude.map(<[_]>::len)),
        ("the specific force", force_mps2.map(<[_]>::len)),
    ] {
        if let Some(found) = found
            && found != frames
        {
            return Err(FusedBagError::Frames {
                what,
                found,
                expected: frames,
            }
            .into());
        }
    }
    let stds: Option<[&Vec<f64>; 3]> = match (&x.rate_std_dps, &y.rate_std_dps, &z.rate_std_dps) {
        (Some(a), Some(b), Some(c)) => Some([a, b, c]),
        _ => None,
    };
    let mut m = ImuMessage::empty(FUSED_FRAME_ID);
    if attitude.is_some() {
        // An orientation, its covariance unknown.
        m.orientation_covariance[0] = 0.0;
    }
    if force_mps2.is_some() {
        m.linear_acceleration_covariance[0] = 0.0;
    }
    for k in 0..frames {
        let time_s = x.time_s[k];
        let offset = time_s * 1e9;
        let stamp = (offset.is_finite() && offset.abs() < 9.2e18)
            .then(|| start_stamp_ns.checked_add(offset.round() as i64))
            .flatten()
            .ok_or(FusedBagError::Stamp {
                frame: k,
                time_s,
                start_ns: start_stamp_ns,
            })?;
        m.stamp_ns = stamp;
        m.angular_velocity_rps = [x.rate_dps[k], y.rate_dps[k], z.rate_dps[k]].map(f64::to_radians);
        if let Some(stds) = stds {
            for (a, s) in stds.iter().enumerate() {
                m.angular_velocity_covariance[4 * a] = s[k].to_radians().powi(2);
            }
        }
        if let Some(attitude) = attitude {
            let [w, qx, qy, qz] = attitude[k].q;
            m.orientation = [qx, qy, qz, w];
        }
        if let Some(force) = force_mps2 {
            m.linear_acceleration_mps2 = force[k];
        }
        f(&m)?;
    }
    Ok(())
}
