//! Rotations and attitude: how an IMU is mounted in the body frame (`Rotation`, from a signed
//! axis map, roll/pitch/yaw, a quaternion or a matrix, checked to be a proper rotation) and the
//! body's attitude from its rates (`Attitude`, the exact quaternion exponential of each step).
//!
//! Conventions, used everywhere in raig:
//! - A mounting is `R_body_from_sensor`: row `i` of the matrix says how body axis `i` is made
//!   of the sensor's x, y, z (`v_body = R v_sensor`). The axis map `"-y,-x,-z"` is that matrix
//!   written row by row: body x = -sensor y, body y = -sensor x, body z = -sensor z.
//! - Roll, pitch, yaw are the aerospace Z-Y-X (yaw, then pitch, then roll) Tait-Bryan angles,
//!   in degrees: `R = Rz(yaw) Ry(pitch) Rx(roll)`. For a mounting they give the sensor frame's
//!   orientation in the body frame; for the attitude, the body frame's in the world frame.
//! - Quaternions are Hamilton, scalar first `[w, x, y, z]`, and rotate vectors of the inner
//!   frame into the outer one (`v_body = q v_sensor q*`; attitude: `v_world = q v_body q*`).

use std::fmt;

use crate::error::ConfigError;

/// How far a mounting matrix may be from a proper rotation (each entry of `R^T R - I`, and
/// `det R - 1`), and a mounting quaternion's norm from 1.
pub const ROTATION_TOLERANCE: f64 = 1e-6;

/// The largest mounting angle accepted, deg (two turns): a larger one is a unit mistake.
pub const MAX_MOUNTING_ANGLE_DEG: f64 = 720.0;

/// Matrix entries this close to 0 or to +-1 are taken as exactly that, so mountings at
/// multiples of 90 degrees written as angles, or as quaternions and matrices to 7 digits,
/// read single signed columns exactly as an axis map does (1e-6 rad is 0.2 arcseconds, far
/// below any mounting's accuracy).
pub const SNAP_TOLERANCE: f64 = 1e-6;

/// The three axes of a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Axis {
    /// x (roll axis of the body).
    X,
    /// y (pitch axis).
    Y,
    /// z (yaw axis).
    Z,
}

impl Axis {
    /// x, y, z in order.
    pub const ALL: [Axis; 3] = [Axis::X, Axis::Y, Axis::Z];

    /// 0, 1, 2.
    pub fn index(self) -> usize {
        self as usize
    }

    /// `x`, `y` or `z`.
    pub fn name(self) -> &'static str {
        ["x", "y", "z"][self.index()]
    }

    /// The axis named `x`, `y` or `z` (either case).
    pub fn parse(text: &str) -> Option<Axis> {
        match text.trim() {
            "x" | "X" => Some(Axis::X),
            "y" | "Y" => Some(Axis::Y),
            "z" | "Z" => Some(Axis::Z),
            _ => None,
        }
    }

    /// The axes named in `text` (`z`, `xyz`, `x,z`), each once, in the order given.
    pub fn parse_list(text: &str) -> Result<Vec<Axis>, String> {
        let mut axes = Vec::new();
        for c in text.chars().filter(|c| *c != ',' && !c.is_whitespace()) {
            let axis = Axis::parse(&c.to_string())
                .ok_or_else(|| format!("`{text}`: `{c}` is not an axis (x, y or z)"))?;
            if axes.contains(&axis) {
                return Err(format!("`{text}`: axis {c} is named twice"));
            }
            axes.push(axis);
        }
        if axes.is_empty() {
            return Err("expected one or more of x, y, z (e.g. `z` or `xyz`)".into());
        }
        Ok(axes)
    }
}

impl fmt::Display for Axis {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A proper rotation (orthonormal, determinant +1), as its matrix `R_outer_from_inner`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rotation {
    matrix: [[f64; 3]; 3],
}

impl Default for Rotation {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Rotation {
    /// No rotation.
    pub const IDENTITY: Rotation = Rotation {
        matrix: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
    };

    /// The rotation with this matrix (rows = outer axes), checked to be a proper rotation
    /// within [`ROTATION_TOLERANCE`]; `key` names it in the error. Entries within
    /// [`SNAP_TOLERANCE`] of 0 or +-1 are made exact.
    pub fn from_matrix(matrix: [[f64; 3]; 3], key: &str) -> Result<Rotation, ConfigError> {
        if let Some(v) = matrix.iter().flatten().find(|v| !v.is_finite()) {
            return Err(ConfigError::invalid(key, "a matrix of finite numbers", v));
        }
        let mut worst: f64 = 0.0;
        for i in 0..3 {
            for j in 0..3 {
                let dot: f64 = (0..3).map(|k| matrix[k][i] * matrix[k][j]).sum();
                let target = if i == j { 1.0 } else { 0.0 };
                worst = worst.max((dot - target).abs());
            }
        }
        if worst > ROTATION_TOLERANCE {
            return Err(ConfigError::invalid(
                key,
                format!(
                    "a rotation matrix (orthonormal rows and columns, to {ROTATION_TOLERANCE:e})"
                ),
                format!("{matrix:?}, whose R^T R is off the identity by {worst:.3e}"),
            ));
        }
        let det = determinant(&matrix);
        if (det - 1.0).abs() > ROTATION_TOLERANCE {
            return Err(ConfigError::invalid(
                key,
                "a proper rotation (determinant +1)",
                format!(
                    "{matrix:?}, determinant {det:.6}: a reflection, which no mounting is (check one axis's sign)"
                ),
            ));
        }
        let mut matrix = matrix;
        for v in matrix.iter_mut().flatten() {
            if v.abs() < SNAP_TOLERANCE {
                *v = 0.0;
            } else if (v.abs() - 1.0).abs() < SNAP_TOLERANCE {
                *v = v.signum();
            }
        }
        Ok(Rotation { matrix })
    }

    /// A signed axis map, `"-y,-x,-z"`: for each outer axis x, y, z in turn, the inner axis it
    /// is, with its sign. Each inner axis once; a proper rotation.
    pub fn from_axis_map(text: &str, key: &str) -> Result<Rotation, ConfigError> {
        let expected = "three signed axes separated by commas, each axis once, e.g. \"-y,-x,-z\"";
        let parts: Vec<&str> = text.split(',').map(str::trim).collect();
        if parts.len() != 3 {
            return Err(ConfigError::invalid(key, expected, format!("\"{text}\"")));
        }
        let mut matrix = [[0.0; 3]; 3];
        let mut seen = [false; 3];
        for (row, part) in parts.iter().enumerate() {
            let (sign, name) = match part.strip_prefix('-') {
                Some(rest) => (-1.0, rest),
                None => (1.0, part.strip_prefix('+').unwrap_or(part)),
            };
            let Some(axis) = Axis::parse(name) else {
                return Err(ConfigError::invalid(
                    key,
                    expected,
                    format!("\"{text}\", whose `{part}` is not a signed axis"),
                ));
            };
            if seen[axis.index()] {
                return Err(ConfigError::invalid(
                    key,
                    expected,
                    format!("\"{text}\", which names axis {axis} twice"),
                ));
            }
            seen[axis.index()] = true;
            matrix[row][axis.index()] = sign;
        }
        Rotation::from_matrix(matrix, key)
    }

    /// Z-Y-X roll, pitch, yaw in degrees: `Rz(yaw) Ry(pitch) Rx(roll)`, each within
    /// +-[`MAX_MOUNTING_ANGLE_DEG`].
    pub fn from_rpy_deg(rpy_deg: [f64; 3], key: &str) -> Result<Rotation, ConfigError> {
        if let Some(v) = rpy_deg.iter().find(|v| !v.is_finite()) {
            return Err(ConfigError::invalid(key, "finite angles in degrees", v));
        }
        if let Some(v) = rpy_deg.iter().find(|v| v.abs() > MAX_MOUNTING_ANGLE_DEG) {
            return Err(ConfigError::invalid(
                key,
                format!(
                    "angles within +-{MAX_MOUNTING_ANGLE_DEG} deg (beyond two turns is a unit mistake)"
                ),
                v,
            ));
        }
        let [r, p, y] = rpy_deg.map(f64::to_radians);
        let (sr, cr) = r.sin_cos();
        let (sp, cp) = p.sin_cos();
        let (sy, cy) = y.sin_cos();
        let matrix = [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ];
        Rotation::from_matrix(matrix, key)
    }

    /// A unit quaternion `[w, x, y, z]` (norm within [`ROTATION_TOLERANCE`] of 1).
    pub fn from_quaternion(q: [f64; 4], key: &str) -> Result<Rotation, ConfigError> {
        if let Some(v) = q.iter().find(|v| !v.is_finite()) {
            return Err(ConfigError::invalid(
                key,
                "four finite numbers [w, x, y, z]",
                v,
            ));
        }
        let norm = q.iter().map(|v| v * v).sum::<f64>().sqrt();
        if (norm - 1.0).abs() > ROTATION_TOLERANCE {
            return Err(ConfigError::invalid(
                key,
                format!("a unit quaternion [w, x, y, z] (norm 1 to {ROTATION_TOLERANCE:e})"),
                format!("{q:?}, norm {norm:.9}"),
            ));
        }
        let [w, x, y, z] = q.map(|v| v / norm);
        let matrix = [
            [
                1.0 - 2.0 * (y * y + z * z),
                2.0 * (x * y - w * z),
                2.0 * (x * z + w * y),
            ],
            [
                2.0 * (x * y + w * z),
                1.0 - 2.0 * (x * x + z * z),
                2.0 * (y * z - w * x),
            ],
            [
                2.0 * (x * z - w * y),
                2.0 * (y * z + w * x),
                1.0 - 2.0 * (x * x + y * y),
            ],
        ];
        Rotation::from_matrix(matrix, key)
    }

    /// The matrix, rows = outer axes.
    pub fn matrix(&self) -> &[[f64; 3]; 3] {
        &self.matrix
    }

    /// How outer axis `axis` is made of the inner axes x, y, z.
    pub fn row(&self, axis: Axis) -> [f64; 3] {
        self.matrix[axis.index()]
    }

    /// The rotated vector `R v`.
    pub fn apply(&self, v: [f64; 3]) -> [f64; 3] {
        self.matrix
            .map(|row| row[0] * v[0] + row[1] * v[1] + row[2] * v[2])
    }

    /// Whether the matrix is a signed permutation (every row one +-1).
    pub fn is_axis_aligned(&self) -> bool {
        self.matrix
            .iter()
            .all(|row| row.iter().filter(|v| **v != 0.0).count() == 1)
    }
}

fn determinant(m: &[[f64; 3]; 3]) -> f64 {
    m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
}

/// A unit quaternion `[w, x, y, z]` (Hamilton, scalar first).
pub type Quaternion = [f64; 4];

/// The body's attitude integrated from body rates: `q <- q exp(omega dt / 2)`, the exact
/// rotation of a rate vector held constant over the step, renormalised each step. Starts at
/// the identity (roll, pitch, yaw 0) at the first frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Attitude {
    sampling: crate::RateSampling,
    q: Quaternion,
    previous: Option<(f64, [f64; 3])>,
}

impl Attitude {
    /// A new attitude at the identity. With [`crate::RateSampling::Instantaneous`] each step
    /// rotates by the mean of its two ends' rates (the trapezoid rule of the heading
    /// integrator), with `IntervalMean` by the rate logged at its end.
    pub fn new(sampling: crate::RateSampling) -> Self {
        Self {
            sampling,
            q: [1.0, 0.0, 0.0, 0.0],
            previous: None,
        }
    }

    /// Add the frame at `time_s` with body rates `rates_dps` (x, y, z); returns the
    /// attitude at `time_s`.
    pub fn push(&mut self, time_s: f64, rates_dps: [f64; 3]) -> Quaternion {
        if let Some((t_prev, prev)) = self.previous {
            let dt = time_s - t_prev;
            let rate = match self.sampling {
                crate::RateSampling::Instantaneous => {
                    [0, 1, 2].map(|i| 0.5 * (prev[i] + rates_dps[i]))
                }
                crate::RateSampling::IntervalMean => rates_dps,
            };
            self.q = normalise(multiply(
                self.q,
                exp_rotation(rate.map(|r| r.to_radians() * dt)),
            ));
        }
        self.previous = Some((time_s, rates_dps));
        self.q
    }

    /// The attitude so far.
    pub fn quaternion(&self) -> Quaternion {
        self.q
    }
}

/// Attitudes (identity at the first frame) of body rates `rates_dps` (x, y, z series, deg/s)
/// at the given times (s): [`Attitude`] over the series.
pub fn integrate_attitude(
    time_s: &[f64],
    rates_dps: [&[f64]; 3],
    sampling: crate::RateSampling,
) -> Vec<Quaternion> {
    assert!(
        rates_dps.iter().all(|r| r.len() == time_s.len()),
        "one rate per axis per time stamp"
    );
    let mut attitude = Attitude::new(sampling);
    time_s
        .iter()
        .enumerate()
        .map(|(k, &t)| attitude.push(t, rates_dps.map(|r| r[k])))
        .collect()
}

/// The quaternion of the rotation vector `phi` (rad): `exp(phi / 2)`.
pub fn exp_rotation(phi: [f64; 3]) -> Quaternion {
    let angle = (phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2]).sqrt();
    let half = 0.5 * angle;
    // sin(half)/angle, with its series below 1e-4 rad where the quotient loses digits.
    let k = if angle < 1e-4 {
        0.5 - angle * angle / 48.0
    } else {
        half.sin() / angle
    };
    [half.cos(), k * phi[0], k * phi[1], k * phi[2]]
}

/// The Hamilton product `a b`.
pub fn multiply(a: Quaternion, b: Quaternion) -> Quaternion {
    [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ]
}

/// `q / |q|`: a quaternion back on the unit sphere after rounding.
pub fn normalise(q: Quaternion) -> Quaternion {
    let norm = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    q.map(|v| v / norm)
}

/// `R(q) v`: the vector `v` rotated by the unit quaternion `q` (`q v q*`).
pub fn rotate(q: Quaternion, v: [f64; 3]) -> [f64; 3] {
    let p = multiply(multiply(q, [0.0, v[0], v[1], v[2]]), conjugate(q));
    [p[1], p[2], p[3]]
}

/// Z-Y-X roll, pitch, yaw of a unit quaternion, degrees: roll and yaw in (-180, 180], pitch
/// in [-90, 90] (the sine is held to [-1, 1] against rounding).
pub fn rpy_deg(q: Quaternion) -> [f64; 3] {
    let [w, x, y, z] = q;
    let roll = (2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y));
    let pitch = (2.0 * (w * y - z * x)).clamp(-1.0, 1.0).asin();
    let yaw = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
    [roll, pitch, yaw].map(f64::to_degrees)
}

/// The angle of the rotation from `a` to `b`, degrees (0 to 180).
pub fn angle_between_deg(a: Quaternion, b: Quaternion) -> f64 {
    let dot: f64 = (0..4).map(|i| a[i] * b[i]).sum();
    (2.0 * dot.abs().min(1.0).acos()).to_degrees()
}

/// The inverse of a unit quaternion (its conjugate).
pub fn conjugate(q: Quaternion) -> Quaternion {
    [q[0], -q[1], -q[2], -q[3]]
}

/// The rotation from attitude `start` to attitude `end`, `start^-1 end` (in `start`'s frame):
/// what a gyro-only estimate that starts at the identity on `start`'s frame is compared with.
pub fn rotation_between(start: Quaternion, end: Quaternion) -> Quaternion {
    multiply(conjugate(start), end)
}

/// How far an estimated rotation is from the true one, the attitude metric of raig's reports
/// and tests: the error rotation `truth^-1 estimate` as magnitudes of its Z-Y-X roll, pitch and
/// yaw, and its total angle, deg.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeError {
    /// |roll| of the error rotation, deg.
    pub roll_deg: f64,
    /// |pitch| of the error rotation, deg.
    pub pitch_deg: f64,
    /// |yaw| of the error rotation, deg.
    pub yaw_deg: f64,
    /// The error rotation's angle, deg (0 to 180).
    pub angle_deg: f64,
}

impl AttitudeError {
    /// The error of `estimated` against `truth` (both rotations over the same frames).
    pub fn of(truth: Quaternion, estimated: Quaternion) -> AttitudeError {
        let [roll, pitch, yaw] = rpy_deg(multiply(conjugate(truth), estimated));
        AttitudeError {
            roll_deg: roll.abs(),
            pitch_deg: pitch.abs(),
            yaw_deg: yaw.abs(),
            angle_deg: angle_between_deg(truth, estimated),
        }
    }

    /// `[|roll|, |pitch|, |yaw|, angle]`, deg.
    pub fn to_array(self) -> [f64; 4] {
        [self.roll_deg, self.pitch_deg, self.yaw_deg, self.angle_deg]
    }
}

/// BROAD's error of an orientation estimate (Laidig, Caruso, Cereatti, Seel, Data 6(7):72,
/// 2021, its `broad_utils.py`): the error quaternion `q_e = q_est * q_truth^-1` in the earth
/// frame (z up), its total angle `2 acos|w|`, its heading part `2 atan(|z / w|)` (about the
/// vertical) and its inclination part `2 acos sqrt(w^2 + z^2)`, deg. The two parts are the
/// swing-twist split of `q_e` about the vertical.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EarthError {
    /// The error rotation's angle, deg (0 to 180).
    pub total_deg: f64,
    /// Its rotation about the earth's vertical, deg (0 to 180).
    pub heading_deg: f64,
    /// Its tilt of the vertical, deg (0 to 180).
    pub inclination_deg: f64,
}

impl EarthError {
    /// The error of `estimated` against `truth`, both body-to-earth rotations (unit
    /// quaternions, scalar first).
    pub fn of(truth: Quaternion, estimated: Quaternion) -> EarthError {
        let [w, x, y, z] = multiply(estimated, conjugate(truth));
        let (w, z) = (w.abs(), z.abs());
        let tilt = x.hypot(y);
        // The same angles as BROAD's `2 acos|w|`, `2 atan(|z / w|)`, `2 acos sqrt(w^2 + z^2)`
        // for a unit quaternion, in atan2 forms that stay exact for small errors (acos near 1
        // loses half the digits) and defined at w = 0.
        EarthError {
            total_deg: (2.0 * tilt.hypot(z).atan2(w)).to_degrees(),
            heading_deg: (2.0 * z.atan2(w)).to_degrees(),
            inclination_deg: (2.0 * tilt.atan2(w.hypot(z))).to_degrees(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn the_forms_of_one_mounting_agree() {
        // The MIMU4444's underside: x' = -y, y' = -x, z' = -z, a half turn about (1, -1, 0).
        let map = Rotation::from_axis_map("-y,-x,-z", "m").unwrap();
        let s = std::f64::consts::FRAC_1_SQRT_2;
        let quat = Rotation::from_quaternion([0.0, s, -s, 0.0], "m").unwrap();
        assert_eq!(map, quat);
        let rpy = Rotation::from_rpy_deg([180.0, 0.0, -90.0], "m").unwrap();
        assert_eq!(map, rpy);
        // As the README writes it, to 7 digits (on purpose, not the constant).
        #[allow(clippy::approx_constant)]
        let short = Rotation::from_quaternion([0.0, 0.7071068, -0.7071068, 0.0], "m").unwrap();
        assert_eq!(map, short);
        assert_eq!(map.apply([1.0, 2.0, 3.0]), [-2.0, -1.0, -3.0]);
        assert!(map.is_axis_aligned());
        let yaw30 = Rotation::from_rpy_deg([0.0, 0.0, 30.0], "m").unwrap();
        assert!(!yaw30.is_axis_aligned());
        assert_relative_eq!(yaw30.row(Axis::X)[1], -0.5, epsilon = 1e-15);
    }

    #[test]
    fn non_rotations_are_refused_with_the_key() {
        let bad = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]];
        let e = Rotation::from_matrix(bad, "imu `a`.matrix").unwrap_err();
        assert!(e.to_string().contains("imu `a`.matrix") && e.to_string().contains("determinant"));
        let skew = [[1.0, 0.1, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        assert!(Rotation::from_matrix(skew, "k").is_err());
        assert!(
            Rotation::from_axis_map("x,x,z", "k")
                .unwrap_err()
                .to_string()
                .contains("twice")
        );
        assert!(Rotation::from_axis_map("x,y", "k").is_err());
        assert!(Rotation::from_axis_map("x,y,w", "k").is_err());
        // A mirror written as a map: y and x swapped with no sign change.
        assert!(Rotation::from_axis_map("y,x,z", "k").is_err());
        assert!(Rotation::from_quaternion([1.0, 0.1, 0.0, 0.0], "k").is_err());
    }

    #[test]
    fn attitude_of_a_constant_rate_is_exact() {
        // 90 deg/s about a tilted axis for 2 s in 100 steps: a 180-degree turn, which the
        // exponential of a constant rate reproduces to rounding.
        let axis = [0.6, 0.0, 0.8];
        let mut attitude = Attitude::new(crate::RateSampling::Instantaneous);
        for k in 0..=100 {
            attitude.push(k as f64 * 0.02, axis.map(|a| 90.0 * a));
        }
        let expected = exp_rotation(axis.map(|a| std::f64::consts::PI * a));
        assert!(angle_between_deg(attitude.quaternion(), expected) < 1e-9);
        // Yaw alone integrates to the heading.
        let mut yaw = Attitude::new(crate::RateSampling::IntervalMean);
        for k in 0..=100 {
            yaw.push(k as f64 * 0.01, [0.0, 0.0, 30.0]);
        }
        assert_relative_eq!(rpy_deg(yaw.quaternion())[2], 30.0, epsilon = 1e-9);
    }

    #[test]
    fn rpy_round_trips() {
        for rpy in [
            [10.0, -20.0, 30.0],
            [-170.0, 80.0, 179.0],
            [0.0, 0.0, -45.0],
        ] {
            let m = Rotation::from_rpy_deg(rpy, "k").unwrap();
            // The attitude quaternion of the same angles, through the matrix's columns.
            let [r, p, y] = rpy.map(|a: f64| a.to_radians() / 2.0);
            let q = multiply(
                multiply([y.cos(), 0.0, 0.0, y.sin()], [p.cos(), 0.0, p.sin(), 0.0]),
                [r.cos(), r.sin(), 0.0, 0.0],
            );
            let back = rpy_deg(q);
            for i in 0..3 {
                assert_relative_eq!(back[i], rpy[i], epsilon = 1e-9);
            }
            let from_q = Rotation::from_quaternion(q, "k").unwrap();
            for (a, b) in m
                .matrix()
                .iter()
                .flatten()
                .zip(from_q.matrix().iter().flatten())
            {
                assert_relative_eq!(a, b, epsilon = 1e-12);
            }
        }
    }

    #[test]
    fn earth_error_splits_into_heading_and_inclination() {
        let about = |axis: [f64; 3], deg: f64| {
            let h = deg.to_radians() / 2.0;
            [
                h.cos(),
                axis[0] * h.sin(),
                axis[1] * h.sin(),
                axis[2] * h.sin(),
            ]
        };
        let truth = multiply(about([0.6, 0.0, 0.8], 70.0), about([1.0, 0.0, 0.0], -20.0));
        // An error about the vertical only is heading; about a horizontal axis, inclination.
        let e = EarthError::of(truth, multiply(about([0.0, 0.0, 1.0], 7.0), truth));
        assert_relative_eq!(e.heading_deg, 7.0, epsilon = 1e-9);
        assert_relative_eq!(e.inclination_deg, 0.0, epsilon = 1e-9);
        assert_relative_eq!(e.total_deg, 7.0, epsilon = 1e-9);
        let e = EarthError::of(truth, multiply(about([0.0, 1.0, 0.0], 3.0), truth));
        assert_relative_eq!(e.heading_deg, 0.0, epsilon = 1e-9);
        assert_relative_eq!(e.inclination_deg, 3.0, epsilon = 1e-9);
        // A twist after a swing: the parts are the swing-twist split, the total their product.
        let both = multiply(about([0.0, 0.0, 1.0], 40.0), about([1.0, 0.0, 0.0], 30.0));
        let e = EarthError::of(truth, multiply(both, truth));
        assert_relative_eq!(e.heading_deg, 40.0, epsilon = 1e-9);
        assert_relative_eq!(e.inclination_deg, 30.0, epsilon = 1e-9);
        assert_relative_eq!(
            e.total_deg,
            angle_between_deg(truth, multiply(both, truth)),
            epsilon = 1e-9
        );
        // The sign of the quaternion does not matter; identical rotations have no error.
        let flipped = truth.map(|v| -v);
        assert!(EarthError::of(truth, flipped).total_deg < 1e-12);
        assert!(EarthError::of(truth, truth).heading_deg.abs() < 1e-12);
    }
}
