//! One frame's specific force of an array's accelerometers in the body frame: the one home of
//! the rotation and the mean, for the whole-file reader (`accel.rs`) and the stream (`read.rs`).

use raig_core::attitude::{Axis, Rotation};

/// One frame's specific force in the body frame, m/s^2: each IMU's scaled reading (`reading(j)`,
/// `j` counting x, y, z of each IMU in turn) rotated by its mounting (`each(k, body)` gets IMU
/// `k`'s), and the IMUs' mean, returned: the one home of the array's force, whole-file and
/// streamed alike.
pub(super) fn mean_body_force<M: std::borrow::Borrow<Rotation>>(
    mountings: &[M],
    reading: impl Fn(usize) -> f64,
    mut each: impl FnMut(usize, [f64; 3]),
) -> [f64; 3] {
    let mut sum = [0.0; 3];
    for (k, mounting) in mountings.iter().enumerate() {
        let sensor = [0, 1, 2].map(|a| reading(3 * k + a));
        let body = Axis::ALL.map(|b| {
            let row = mounting.borrow().row(b);
            row[0] * sensor[0] + row[1] * sensor[1] + row[2] * sensor[2]
        });
        for (s, v) in sum.iter_mut().zip(body) {
            *s += v;
        }
        each(k, body);
    }
    sum.map(|s| s / mountings.len() as f64)
}
