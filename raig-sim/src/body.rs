//! The simulated 3-axis array: IMUs of three gyros each, mounted in the body frame in any
//! orientation (identity, the paper's block turned 90 degrees about z, or mixed: upright, the
//! MIMU4444's underside, turned about z, and general rotations), on a body that turns about
//! three axes: the paper's servo (yaw only) or a ground robot (drives, turns and stops, with
//! roll and pitch vibration while it moves, and optionally a heading wander while it drives,
//! [`DriveWanderSim`]). Each gyro channel is the single-axis simulator's
//! gyro (noise, bias, temperature, scale factor, digitisation) driven by the body rate
//! projected on its sensor axis; the truth is the body rates and the attitude. Each IMU also
//! has three accelerometers on its gyros' axes ([`AccelSim`]): gravity and the ground robot's
//! fore-aft acceleration in its frame, with biases and white noise.
//!
//! The channels are independent gyros: the within-board shared term of the single-axis
//! simulator (Fig. 4) is drawn per channel here, not shared across an IMU's three axes.

use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};
use rayon::prelude::*;

use raig_core::attitude::{Axis, Quaternion, Rotation, conjugate, multiply, rotate};
use raig_core::{ConfigError, Seconds, Validate};

use crate::config::{MotionConfig, Segment, SimConfig};
use crate::{SimError, normal, simulate, stream_seed};
use raig_io::array::{ArrayFile, AxisColumns, ImuFile};

/// How the body moves.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BodyProfile {
    /// The paper's servo, about body z alone (the base config's servo motion).
    Servo,
    /// A ground robot: after a still start, drives (3-10 s), turns (20-90 deg/s, ramps of
    /// 0.5 s) and stops (2-8 s, every rate exactly zero); roll and pitch vibrate while it
    /// moves (triangle cycles of 0.2-0.6 s, up to 2 and 4 deg/s, each returning the angle).
    GroundRobot,
}

/// How the IMUs are mounted.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MountingSet {
    /// Every IMU upright.
    Identity,
    /// The paper's board: gyros 9 to 16 of every 24 turned 90 degrees about z.
    PaperBlock,
    /// In turn: upright, the MIMU4444's underside (`-y,-x,-z`), turned 90 degrees about z,
    /// and a random rotation (uniform over all rotations, from the seed).
    Mixed,
}

/// A 3-axis array simulation.
#[derive(Clone, Debug, PartialEq)]
pub struct BodySimConfig {
    /// The sensor, temperature, board and outlier models, the rates, duration and seed; its
    /// motion is used by the servo profile.
    pub base: SimConfig,
    /// IMUs (three gyro channels each).
    pub imus: usize,
    /// The body's motion.
    pub profile: BodyProfile,
    /// The mountings.
    pub mountings: MountingSet,
    /// Still time at the start of the ground robot's run (for a calibration), s.
    pub still_start_s: f64,
    /// Every IMU's accelerometers, and how the ground robot drives.
    pub accel: AccelSim,
    /// The ground robot's own signals (motors, commands, wheel odometry).
    pub signals: RobotSignalsSim,
    /// The ground robot's heading wander while it drives (off by default: straight drives).
    pub wander: DriveWanderSim,
}

/// The yaw rate of a ground robot that holds its heading while driving on a real floor: wheel
/// slip, caster drag and the heading controller's corrections give a small yaw rate that wanders
/// about zero, never exactly zero. It is a Gauss-Markov (Ornstein-Uhlenbeck) process of
/// standard deviation `sd_dps` and correlation time `time_s`, drawn every tenth of the
/// correlation time and linear between, starting and ending each drive at zero (the drive's
/// 0.5-s speed ramps carry it in and out). It has its own random stream: with `sd_dps = 0`
/// (the default) the robot drives straight and every other stream is unchanged.
#[derive(Clone, Debug, PartialEq)]
pub struct DriveWanderSim {
    /// Standard deviation of the yaw rate while driving, deg/s.
    pub sd_dps: f64,
    /// Its correlation time, s.
    pub time_s: f64,
}

impl Default for DriveWanderSim {
    fn default() -> Self {
        Self {
            sd_dps: 0.0,
            time_s: 1.0,
        }
    }
}

impl DriveWanderSim {
    fn validate(&self) -> Result<(), ConfigError> {
        if !(self.sd_dps.is_finite() && self.sd_dps >= 0.0) {
            return Err(ConfigError::invalid(
                "wander.sd_dps",
                "a finite value >= 0 (deg/s)",
                self.sd_dps,
            ));
        }
        raig_core::config::require_positive("wander.time_s", self.time_s, "s")
    }
}

/// The signals a ground robot logs besides its IMUs, which a motion or observation model can
/// use (`BodySim::input_names`): `motors_on` (1 or 0), the commanded forward speed
/// `cmd_speed_mps` and yaw rate `cmd_yaw_dps`, and the wheel-odometry yaw rate
/// `odom_yaw_dps`.
///
/// The commands are what the controller asked for: a step at each phase's start, which the
/// body follows through its 0.5-s ramps (a turn's command drops when its ramp down begins).
/// The motors are on while the robot drives or turns, from `motors_on_lead_s` before its first
/// drive, and in a stop they are switched off with probability `motors_off_probability`,
/// `motors_off_delay_s` after it begins, until `motors_on_lead_s` before it ends; in the other
/// stops they stay on, holding (the robot is still with its motors on).
///
/// The odometry is a differential drive's: each wheel's travel (the body's forward travel
/// plus or minus half the track times its heading) read by an encoder of
/// `encoder_counts_per_rev` counts per wheel turn, at a random phase of its first count; the
/// yaw rate of a frame is the two counts' difference over the frame, over the track. Its
/// error is therefore the encoders' quantisation of the wheels' *positions*: about 0.5 deg/s
/// per frame with the defaults while the wheels turn, but the heading it integrates to stays
/// within a count of the truth and never drifts, and a robot at rest reads exactly 0. Besides
/// that it has a scale error (the track width, `N(0, odometry_scale_sd^2)` per run), slips (a
/// turn slips with probability `slip_probability`, over 0.2-1 s of it, where the wheels turn
/// 1.2-2 times as far as the body) and optionally white noise `odometry_noise_dps` per frame
/// on top (0 by default: the slips are the floor's).
#[derive(Clone, Debug, PartialEq)]
pub struct RobotSignalsSim {
    /// Probability that a stop switches the motors off.
    pub motors_off_probability: f64,
    /// How long after a stop begins the motors go off, s.
    pub motors_off_delay_s: f64,
    /// How long before a drive the motors come on, s.
    pub motors_on_lead_s: f64,
    /// Each wheel encoder's counts per wheel turn (lines times 4 for a quadrature encoder).
    pub encoder_counts_per_rev: u32,
    /// The wheels' radius, m.
    pub wheel_radius_m: f64,
    /// The track: the distance between the wheels, m.
    pub track_m: f64,
    /// White noise on the odometry's yaw rate beyond the encoders' quantisation, deg/s per
    /// frame.
    pub odometry_noise_dps: f64,
    /// Standard deviation of the odometry's scale error (a fraction).
    pub odometry_scale_sd: f64,
    /// Probability that a turn slips.
    pub slip_probability: f64,
}

impl Default for RobotSignalsSim {
    /// A differential-drive robot's controller and encoders: most stops switch the motors off
    /// (70%) half a second in and back on 0.3 s before driving; odometry from 1024-line
    /// quadrature encoders (4096 counts a turn) on 6-cm wheels over a 0.3-m track, which at
    /// 100 Hz reads the yaw rate to about 0.5 deg/s per frame (one count, 0.046 mm of a wheel's
    /// travel, is 0.009 deg of heading), with a track-width error of 1% and a slip in 30% of
    /// the turns on the spot.
    fn default() -> Self {
        Self {
            motors_off_probability: 0.7,
            motors_off_delay_s: 0.5,
            motors_on_lead_s: 0.3,
            encoder_counts_per_rev: 4096,
            wheel_radius_m: 0.03,
            track_m: 0.3,
            odometry_noise_dps: 0.0,
            odometry_scale_sd: 0.01,
            slip_probability: 0.3,
        }
    }
}

impl RobotSignalsSim {
    fn validate(&self) -> Result<(), ConfigError> {
        for (key, p) in [
            (
                "signals.motors_off_probability",
                self.motors_off_probability,
            ),
            ("signals.slip_probability", self.slip_probability),
        ] {
            if !(0.0..=1.0).contains(&p) {
                return Err(ConfigError::invalid(key, "a probability in [0, 1]", p));
            }
        }
        if self.encoder_counts_per_rev == 0 {
            return Err(ConfigError::invalid(
                "signals.encoder_counts_per_rev",
                "at least one count per wheel turn",
                0,
            ));
        }
        raig_core::config::require_positive("signals.wheel_radius_m", self.wheel_radius_m, "m")?;
        raig_core::config::require_positive("signals.track_m", self.track_m, "m")?;
        for (key, value, unit) in [
            ("signals.motors_off_delay_s", self.motors_off_delay_s, "s"),
            ("signals.motors_on_lead_s", self.motors_on_lead_s, "s"),
            (
                "signals.odometry_noise_dps",
                self.odometry_noise_dps,
                "deg/s",
            ),
            (
                "signals.odometry_scale_sd",
                self.odometry_scale_sd,
                "a fraction",
            ),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(ConfigError::invalid(
                    key,
                    format!("a finite value >= 0 ({unit})"),
                    value,
                ));
            }
        }
        Ok(())
    }
}

/// The names of the ground robot's signals, in the order of [`BodySim::inputs`].
pub const ROBOT_SIGNALS: [&str; 4] = ["motors_on", "cmd_speed_mps", "cmd_yaw_dps", "odom_yaw_dps"];

/// The ground robot's signals at `time_s` (columns in the order of [`ROBOT_SIGNALS`]), from its
/// phases, the body's yaw rate per frame and the signals' own random stream.
fn robot_signals(
    config: &BodySimConfig,
    motion: &BodyMotion,
    time_s: &[f64],
    yaw_rate_dps: &[f64],
) -> Vec<Vec<f64>> {
    let sig = &config.signals;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(stream_seed(config.base.seed, STREAM_SIGNALS));
    let scale = 1.0 + sig.odometry_scale_sd * normal(&mut rng);
    // Per phase: the motors-off interval of a stop, a turn's slip (interval and gain).
    let mut off: Vec<(f64, f64)> = Vec::new();
    let mut slips: Vec<(f64, f64, f64)> = Vec::new();
    for phase in &motion.phases {
        match *phase {
            Phase::Stop { start_s, end_s } => {
                let switch = rng.random::<f64>() < sig.motors_off_probability;
                let (a, b) = (
                    start_s + sig.motors_off_delay_s,
                    end_s - sig.motors_on_lead_s,
                );
                if switch && b > a {
                    off.push((a, b));
                }
            }
            Phase::Turn { start_s, end_s, .. } => {
                if rng.random::<f64>() < sig.slip_probability {
                    let length = rng.random_range(0.2..1.0f64).min(end_s - start_s);
                    let from = start_s + rng.random::<f64>() * (end_s - start_s - length);
                    slips.push((from, from + length, rng.random_range(1.2..2.0)));
                }
            }
            Phase::Drive { .. } => {}
        }
    }
    let first_drive = motion.phases.iter().find_map(|p| match p {
        Phase::Drive { start_s, .. } => Some(*start_s),
        _ => None,
    });
    let on_from = first_drive.map_or(f64::INFINITY, |t| t - sig.motors_on_lead_s);
    // The wheels: travel per count, each encoder's phase at the start, and each wheel's
    // travel so far (m): the body's forward travel plus or minus half the (true) track times
    // the heading the wheels have turned through (with the slips), rad.
    let dt_s = 1.0 / config.base.log_rate_hz;
    let count_m =
        std::f64::consts::TAU * sig.wheel_radius_m / f64::from(sig.encoder_counts_per_rev);
    let phase: [f64; 2] = [rng.random::<f64>(), rng.random::<f64>()];
    let counts = |travel_m: f64, wheel: usize| (travel_m / count_m + phase[wheel]).floor();
    let (mut forward_m, mut wheel_heading_rad, mut last_speed_mps) = (0.0f64, 0.0f64, 0.0f64);
    let mut last_counts = [counts(0.0, 0), counts(0.0, 1)];
    let mut drive_cursor = 0usize;
    let (mut p, mut o, mut s) = (0usize, 0usize, 0usize);
    let mut columns = vec![Vec::with_capacity(time_s.len()); ROBOT_SIGNALS.len()];
    for (k, (&t, &yaw)) in time_s.iter().zip(yaw_rate_dps).enumerate() {
        while p < motion.phases.len() && phase_end(&motion.phases[p]) <= t {
            p += 1;
        }
        while o < off.len() && off[o].1 <= t {
            o += 1;
        }
        while s < slips.len() && slips[s].1 <= t {
            s += 1;
        }
        let (speed, yaw_cmd) = match motion.phases.get(p) {
            Some(Phase::Drive { start_s, .. }) if t >= *start_s => {
                (config.accel.cruise_speed_mps, 0.0)
            }
            Some(Phase::Turn {
                start_s,
                release_s,
                peak_dps,
                ..
            }) if t >= *start_s && t < *release_s => (0.0, *peak_dps),
            _ => (0.0, 0.0),
        };
        let motors_off = t < on_from || off.get(o).is_some_and(|&(a, _)| t >= a);
        let gain = slips
            .get(s)
            .filter(|&&(a, _, _)| t >= a)
            .map_or(1.0, |&(_, _, g)| g);
        let speed_mps = motion.forward_speed_mps(
            t,
            config.accel.cruise_speed_mps,
            config.accel.acceleration_mps2,
            &mut drive_cursor,
        );
        let mut odometry = 0.0;
        if k > 0 {
            forward_m += 0.5 * (last_speed_mps + speed_mps) * dt_s;
            wheel_heading_rad += (yaw * gain).to_radians() * dt_s;
            let half_m = 0.5 * sig.track_m * scale * wheel_heading_rad;
            let now = [counts(forward_m + half_m, 0), counts(forward_m - half_m, 1)];
            let turned_m = ((now[0] - last_counts[0]) - (now[1] - last_counts[1])) * count_m;
            odometry = (turned_m / (sig.track_m * dt_s)).to_degrees();
            last_counts = now;
        }
        last_speed_mps = speed_mps;
        if sig.odometry_noise_dps > 0.0 {
            odometry += sig.odometry_noise_dps * normal(&mut rng);
        }
        for (column, value) in
            columns
                .iter_mut()
                .zip([if motors_off { 0.0 } else { 1.0 }, speed, yaw_cmd, odometry])
        {
            column.push(value);
        }
    }
    columns
}

fn phase_end(phase: &Phase) -> f64 {
    match *phase {
        Phase::Drive { end_s, .. } | Phase::Turn { end_s, .. } | Phase::Stop { end_s, .. } => end_s,
    }
}

/// The simulated accelerometers (three per IMU, on the gyros' axes) and the ground robot's
/// driving, which is what they feel besides gravity.
///
/// The IMUs sit at the body's origin (no lever arm). The ground robot drives forward (body x)
/// with a trapezoidal speed profile in every drive segment (from rest to
/// `cruise_speed_mps` at `acceleration_mps2`, cruising, and braking to rest at its end), and
/// turns and stops at rest, so its specific force is gravity plus that fore-aft acceleration.
/// The servo profile turns on the spot.
#[derive(Clone, Debug, PartialEq)]
pub struct AccelSim {
    /// White noise density, m/s^2/sqrt(Hz): each sample's standard deviation is this times
    /// the square root of the log rate.
    pub noise_mps2_per_sqrt_hz: f64,
    /// Standard deviation of each axis's constant bias (drawn once per run), m/s^2.
    pub bias_sd_mps2: f64,
    /// The ground robot's cruising speed, m/s.
    pub cruise_speed_mps: f64,
    /// Its acceleration and braking, m/s^2.
    pub acceleration_mps2: f64,
}

impl Default for AccelSim {
    /// Consumer MEMS accelerometers as the MIMU4444 board's are at rest (its eight IMUs, the
    /// first 15 s of exp1: white noise of 425-618 ug/sqrt(Hz) per axis, and means that differ
    /// from IMU to IMU by a standard deviation of 17-23 mg on x and y, 49 mg on z): 400
    /// ug/sqrt(Hz) and biases of 20 mg, on a robot that drives at 1 m/s and accelerates and
    /// brakes at 0.5 m/s^2.
    fn default() -> Self {
        Self {
            noise_mps2_per_sqrt_hz: 400e-6 * STANDARD_GRAVITY_MPS2,
            bias_sd_mps2: 0.02 * STANDARD_GRAVITY_MPS2,
            cruise_speed_mps: 1.0,
            acceleration_mps2: 0.5,
        }
    }
}

impl AccelSim {
    fn validate(&self) -> Result<(), ConfigError> {
        for (key, value, unit) in [
            (
                "accel.noise_mps2_per_sqrt_hz",
                self.noise_mps2_per_sqrt_hz,
                "m/s^2/sqrt(Hz)",
            ),
            ("accel.bias_sd_mps2", self.bias_sd_mps2, "m/s^2"),
            ("accel.cruise_speed_mps", self.cruise_speed_mps, "m/s"),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(ConfigError::invalid(
                    key,
                    format!("a finite value >= 0 ({unit})"),
                    value,
                ));
            }
        }
        raig_core::config::require_positive(
            "accel.acceleration_mps2",
            self.acceleration_mps2,
            "m/s^2",
        )
    }
}

/// Standard gravity, m/s^2.
pub const STANDARD_GRAVITY_MPS2: f64 = 9.80665;

impl BodySimConfig {
    /// The run sized as a flat simulation of every value it holds per frame ([`BodySim`]:
    /// three gyros and three accelerometers per IMU, the true attitude's four components and
    /// the ground robot's signals, beside the time and true rates that
    /// [`SimConfig::memory_estimate_bytes`] counts anyway): for the size description and the
    /// memory and disk estimates checked before a run.
    pub fn sized(&self) -> SimConfig {
        let signals = match self.profile {
            BodyProfile::GroundRobot => ROBOT_SIGNALS.len(),
            _ => 0,
        };
        SimConfig {
            n_gyros: 6 * self.imus + 4 + signals,
            ..self.base.clone()
        }
    }

    /// What the run is, for size messages: `24 IMUs (152 values a frame) x 6000 frames (60 s
    /// at 100 Hz)`.
    pub fn size_description(&self) -> String {
        let sized = self.sized();
        format!(
            "{} IMUs ({} values a frame) x {} frames ({} s at {} Hz)",
            self.imus,
            sized.n_gyros,
            sized.frames(),
            sized.duration.as_secs(),
            sized.log_rate_hz
        )
    }

    /// `imus` IMUs of the paper's sensors (the `paper-servo` preset) for `duration`.
    pub fn new(
        imus: usize,
        profile: BodyProfile,
        mountings: MountingSet,
        duration: Seconds,
        seed: u64,
    ) -> Result<Self, ConfigError> {
        let mut base = SimConfig::preset("paper-servo")?;
        base.duration = duration;
        base.seed = seed;
        Ok(Self {
            base,
            imus,
            profile,
            mountings,
            still_start_s: 30.0,
            accel: AccelSim::default(),
            signals: RobotSignalsSim::default(),
            wander: DriveWanderSim::default(),
        })
    }

    fn validate(&self) -> Result<(), ConfigError> {
        if self.imus == 0 {
            return Err(ConfigError::invalid("imus", "at least one IMU", 0));
        }
        raig_core::config::require_positive("still_start_s", self.still_start_s, "s")?;
        self.accel.validate()?;
        self.signals.validate()?;
        self.wander.validate()?;
        if self.still_start_s >= self.base.duration.as_secs() {
            return Err(ConfigError::invalid(
                "still_start_s",
                format!(
                    "a still start shorter than the duration ({} s)",
                    self.base.duration.as_secs()
                ),
                self.still_start_s,
            ));
        }
        Ok(())
    }
}

/// A piecewise-linear rate, deg/s: breakpoints `(t_s, rate_dps)` in time order.
#[derive(Clone, Debug, Default, PartialEq)]
struct Pwl {
    t: Vec<f64>,
    r: Vec<f64>,
}

impl Pwl {
    fn push(&mut self, t: f64, r: f64) {
        self.t.push(t);
        self.r.push(r);
    }

    /// The rate at `t` (linear between breakpoints), moving `cursor` forward.
    fn at(&self, t: f64, cursor: &mut usize) -> f64 {
        while *cursor + 2 < self.t.len() && self.t[*cursor + 1] <= t {
            *cursor += 1;
        }
        let (t0, t1) = (self.t[*cursor], self.t[*cursor + 1]);
        let (r0, r1) = (self.r[*cursor], self.r[*cursor + 1]);
        if t1 > t0 {
            r0 + (r1 - r0) * ((t - t0) / (t1 - t0)).clamp(0.0, 1.0)
        } else {
            r1
        }
    }
}

/// The body's three rates on common breakpoints, and the ground robot's drive segments
/// (start and end, s), in which it moves forward.
struct BodyMotion {
    t: Vec<f64>,
    rates: [Vec<f64>; 3],
    drives: Vec<(f64, f64)>,
    /// The ground robot's phases in order after its still start: what it was commanded.
    phases: Vec<Phase>,
}

/// One commanded phase of the ground robot, from `start_s` to `end_s`.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Phase {
    /// Drive forward at the cruising speed.
    Drive { start_s: f64, end_s: f64 },
    /// Turn on the spot: the command is `peak_dps` from `start_s` until the ramp down begins
    /// at `release_s` (the body's rate lags it by a 0.5-s ramp each way).
    Turn {
        start_s: f64,
        release_s: f64,
        end_s: f64,
        peak_dps: f64,
    },
    /// Stand still.
    Stop { start_s: f64, end_s: f64 },
}

impl BodyMotion {
    /// Merge per-axis breakpoints into one list on which every axis is linear.
    fn merge(axes: [Pwl; 3]) -> BodyMotion {
        let mut t: Vec<f64> = axes.iter().flat_map(|a| a.t.iter().copied()).collect();
        t.sort_by(f64::total_cmp);
        t.dedup();
        let rates = axes.map(|a| {
            let mut cursor = 0;
            t.iter().map(|&x| a.at(x, &mut cursor)).collect()
        });
        BodyMotion {
            t,
            rates,
            drives: Vec::new(),
            phases: Vec::new(),
        }
    }

    /// The drive segment holding `t`, as (its start, its end, its ramps' length), s, for the trapezoidal speed profile (from rest to `cruise_mps` at `accel_mps2`, braking
    /// to rest at its end; a short segment peaks lower); None outside drives. `cursor` moves
    /// forward.
    fn drive_at(
        &self,
        t: f64,
        cruise_mps: f64,
        accel_mps2: f64,
        cursor: &mut usize,
    ) -> Option<(f64, f64, f64)> {
        while *cursor < self.drives.len() && self.drives[*cursor].1 <= t {
            *cursor += 1;
        }
        let &(start, end) = self.drives.get(*cursor)?;
        (t >= start).then(|| {
            (
                start,
                end,
                (cruise_mps / accel_mps2).min(0.5 * (end - start)),
            )
        })
    }

    /// The forward (body x) acceleration at `t` of the drive's trapezoidal speed profile
    /// ([`Self::drive_at`]), m/s^2; `cursor` moves forward.
    fn forward_accel_mps2(
        &self,
        t: f64,
        cruise_mps: f64,
        accel_mps2: f64,
        cursor: &mut usize,
    ) -> f64 {
        match self.drive_at(t, cruise_mps, accel_mps2, cursor) {
            Some((start, _, ramp_s)) if t < start + ramp_s => accel_mps2,
            Some((_, end, ramp_s)) if t >= end - ramp_s => -accel_mps2,
            _ => 0.0,
        }
    }

    /// The forward speed at `t` of the same profile, m/s; `cursor` moves forward.
    fn forward_speed_mps(
        &self,
        t: f64,
        cruise_mps: f64,
        accel_mps2: f64,
        cursor: &mut usize,
    ) -> f64 {
        self.drive_at(t, cruise_mps, accel_mps2, cursor)
            .map_or(0.0, |(start, end, ramp_s)| {
                accel_mps2 * (t - start).min(ramp_s).min(end - t).max(0.0)
            })
    }

    /// The segments of the rate `p . omega` (a sensor axis's truth).
    fn projected(&self, p: [f64; 3]) -> Vec<Segment> {
        let rate = |k: usize| (0..3).map(|a| p[a] * self.rates[a][k]).sum::<f64>();
        (0..self.t.len() - 1)
            .map(|k| Segment {
                duration: Seconds(self.t[k + 1] - self.t[k]),
                start_rate_dps: rate(k),
                end_rate_dps: Some(rate(k + 1)),
            })
            .collect()
    }

    /// Each axis's angle at the times `times` (ascending), deg: exact integrals.
    fn angles(&self, times: &[f64]) -> [Vec<f64>; 3] {
        std::array::from_fn(|a| {
            let r = &self.rates[a];
            let mut out = Vec::with_capacity(times.len());
            let (mut k, mut done) = (0usize, 0.0);
            for &t in times {
                while k + 1 < self.t.len() && self.t[k + 1] <= t {
                    done += 0.5 * (r[k] + r[k + 1]) * (self.t[k + 1] - self.t[k]);
                    k += 1;
                }
                let part = if k + 1 < self.t.len() {
                    let (t0, t1) = (self.t[k], self.t[k + 1]);
                    let f = ((t - t0) / (t1 - t0)).clamp(0.0, 1.0);
                    let rt = r[k] + (r[k + 1] - r[k]) * f;
                    0.5 * (r[k] + rt) * (t - t0)
                } else {
                    0.0
                };
                out.push(done + part);
            }
            out
        })
    }
}

/// The ground robot's motion from `seed` over `duration_s`.
fn ground_robot(
    seed: u64,
    duration_s: f64,
    still_s: f64,
    wander: &DriveWanderSim,
    wander_seed: u64,
) -> BodyMotion {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut wander_rng = Xoshiro256PlusPlus::seed_from_u64(wander_seed);
    let mut yaw = Pwl::default();
    let mut roll = Pwl::default();
    let mut pitch = Pwl::default();
    for axis in [&mut yaw, &mut roll, &mut pitch] {
        axis.push(0.0, 0.0);
        axis.push(still_s, 0.0);
    }
    let mut t = still_s;
    let mut previous_moved = false;
    let mut drives = Vec::new();
    let mut phases = Vec::new();
    while t < duration_s {
        // After a drive: a turn or a stop; after either: a drive.
        let phase = if !previous_moved {
            0
        } else if rng.random::<f64>() < 0.6 {
            1
        } else {
            2
        };
        let start = t;
        match phase {
            0 => {
                t += rng.random_range(3.0..10.0);
                if wander.sd_dps > 0.0 {
                    // Interior breakpoints of the Gauss-Markov wander, 0.5 s clear of each end.
                    let step = 0.1 * wander.time_s;
                    let keep = (-step / wander.time_s).exp();
                    let innovation = wander.sd_dps * (1.0 - keep * keep).sqrt();
                    let (mut s, mut rate) = (start + 0.5, 0.0);
                    while s < t - 0.5 {
                        yaw.push(s, rate);
                        rate = keep * rate + innovation * normal(&mut wander_rng);
                        s += step;
                    }
                }
                yaw.push(t, 0.0);
                drives.push((start, t));
                phases.push(Phase::Drive {
                    start_s: start,
                    end_s: t,
                });
                previous_moved = true;
            }
            1 => {
                let peak =
                    rng.random_range(20.0..90.0) * if rng.random::<bool>() { 1.0 } else { -1.0 };
                let hold = rng.random_range(0.5..3.0);
                yaw.push(t + 0.5, peak);
                yaw.push(t + 0.5 + hold, peak);
                t += 1.0 + hold;
                yaw.push(t, 0.0);
                phases.push(Phase::Turn {
                    start_s: start,
                    release_s: start + 0.5 + hold,
                    end_s: t,
                    peak_dps: peak,
                });
                previous_moved = true;
            }
            _ => {
                t += rng.random_range(2.0..8.0);
                yaw.push(t, 0.0);
                phases.push(Phase::Stop {
                    start_s: start,
                    end_s: t,
                });
                previous_moved = false;
            }
        }
        if phase != 2 {
            // Vibration cycles filling the moving phase, each 0 -> A -> 0 -> -A -> 0.
            for (axis, max) in [(&mut roll, 2.0), (&mut pitch, 4.0)] {
                let mut s = start;
                while s < t - 1e-9 {
                    let mut d = rng.random_range(0.2..0.6);
                    if t - (s + d) < 0.2 {
                        d = t - s;
                    }
                    let a = rng.random_range(0.2..max);
                    for (q, rate) in [(0.25, a), (0.5, 0.0), (0.75, -a), (1.0, 0.0)] {
                        axis.push(s + q * d, rate);
                    }
                    s += d;
                }
            }
        } else {
            roll.push(t, 0.0);
            pitch.push(t, 0.0);
        }
    }
    let mut motion = BodyMotion::merge([roll, pitch, yaw]);
    motion.drives = drives;
    motion.phases = phases;
    motion
}

/// A 3-axis array simulation's output.
#[derive(Clone, Debug, PartialEq)]
pub struct BodySim {
    /// Frame times, s.
    pub time_s: Vec<f64>,
    /// Each IMU's name and mounting (`R_body_from_sensor`).
    pub imus: Vec<(String, Rotation)>,
    /// Frame-major readings, deg/s: per IMU its x, y, z gyro in its own frame.
    pub readings_dps: Vec<f64>,
    /// Frame-major accelerometer readings, m/s^2: per IMU its x, y, z specific force in its
    /// own frame, at each frame's instant.
    pub accel_mps2: Vec<f64>,
    /// Each IMU's accelerometer biases (x, y, z in its own frame), m/s^2: the truth a test
    /// compares a tilt estimate's floor with.
    pub accel_bias_mps2: Vec<[f64; 3]>,
    /// The true body rates, x, y, z, deg/s: each frame's mean over its interval.
    pub truth_rate_dps: [Vec<f64>; 3],
    /// The true attitude at each frame (body to world, identity at time 0).
    pub truth_attitude: Vec<Quaternion>,
    /// The body's signals besides its IMUs, by name ([`ROBOT_SIGNALS`] for the ground robot,
    /// none for the servo).
    pub input_names: Vec<String>,
    /// Their values, one column (a value per frame) per name.
    pub inputs: Vec<Vec<f64>>,
}

impl BodySim {
    /// Column names: `t_s`, `imu{i}_g{x,y,z}`, `truth_rate_{x,y,z}_dps`, `truth_q_{w,x,y,z}`,
    /// then `imu{i}_a{x,y,z}` (the accelerometers, m/s^2) and the body's signals
    /// ([`BodySim::input_names`]).
    pub fn column_names(&self) -> Vec<String> {
        let mut names = vec!["t_s".to_string()];
        for (name, _) in &self.imus {
            for axis in Axis::ALL {
                names.push(format!("{name}_g{axis}"));
            }
        }
        for axis in Axis::ALL {
            names.push(format!("truth_rate_{axis}_dps"));
        }
        for c in ["w", "x", "y", "z"] {
            names.push(format!("truth_q_{c}"));
        }
        names.extend(self.accel_column_names());
        names.extend(self.input_names.iter().cloned());
        names
    }

    /// The accelerometer columns, `imu{i}_a{x,y,z}`.
    fn accel_column_names(&self) -> Vec<String> {
        self.imus
            .iter()
            .flat_map(|(name, _)| Axis::ALL.map(|axis| format!("{name}_a{axis}")))
            .collect()
    }

    /// Write the simulation as CSV (shortest round-trip floats).
    pub fn write_csv(&self, path: &std::path::Path) -> Result<(), raig_io::CsvError> {
        let names = self.column_names();
        let n = self.imus.len() * 3;
        let frames = self.time_s.len();
        let mut columns: Vec<Vec<f64>> = vec![self.time_s.clone()];
        for c in 0..n {
            columns.push((0..frames).map(|k| self.readings_dps[k * n + c]).collect());
        }
        for axis in &self.truth_rate_dps {
            columns.push(axis.clone());
        }
        for c in 0..4 {
            columns.push(self.truth_attitude.iter().map(|q| q[c]).collect());
        }
        for c in 0..n {
            columns.push((0..frames).map(|k| self.accel_mps2[k * n + c]).collect());
        }
        columns.extend(self.inputs.iter().cloned());
        let refs: Vec<&str> = names.iter().map(String::as_str).collect();
        let slices: Vec<&[f64]> = columns.iter().map(Vec::as_slice).collect();
        raig_io::write_columns_csv(path, &refs, &slices)
    }

    /// The simulation as one recording whose gyros are every reading column, the three
    /// truth-rate columns and the accelerometer columns (by [`BodySim::column_names`]), for
    /// [`raig_io::ArrayDescription::body_axes_of`] and
    /// [`raig_io::ArrayDescription::specific_force_of`] with [`BodySim::array_file`].
    pub fn recording(&self) -> Result<raig_core::Recording, SimError> {
        let names = self.column_names();
        let n = self.imus.len() * 3;
        let mut gyros: Vec<String> = names[1..=n + 3].to_vec();
        gyros.extend(self.accel_column_names());
        let metadata = raig_core::Metadata {
            source: format!("simulated 3-axis array of {} IMUs", self.imus.len()),
            scale_to_dps: 1.0,
            extra: Default::default(),
        };
        let mut recording =
            raig_core::Recording::with_capacity(gyros, metadata, self.time_s.len())?;
        let mut row = vec![0.0; 2 * n + 3];
        for (k, &t) in self.time_s.iter().enumerate() {
            row[..n].copy_from_slice(&self.readings_dps[k * n..(k + 1) * n]);
            for a in 0..3 {
                row[n + a] = self.truth_rate_dps[a][k];
            }
            row[n + 3..].copy_from_slice(&self.accel_mps2[k * n..(k + 1) * n]);
            recording.push_frame(t, &row, None, None)?;
        }
        self.attach_inputs(&mut recording)?;
        Ok(recording)
    }

    /// The body's signals as the recording's inputs (frame-major).
    fn attach_inputs(&self, recording: &mut raig_core::Recording) -> Result<(), SimError> {
        if self.input_names.is_empty() {
            return Ok(());
        }
        let values: Vec<f64> = (0..self.time_s.len())
            .flat_map(|k| self.inputs.iter().map(move |c| c[k]))
            .collect();
        recording.set_inputs(self.input_names.clone(), values)?;
        Ok(())
    }

    /// The yaw axis as a single-axis recording, for arrays whose IMUs all keep body z their
    /// own z (`MountingSet::Identity`, the paper's block): the gyros `imu{i}_gz`, the truth
    /// yaw rate and heading (the exact yaw angle at each frame) and the body's signals as
    /// inputs. What a yaw-rate experiment on the ground robot reads.
    pub fn yaw_recording(&self) -> Result<raig_core::Recording, SimError> {
        if let Some((name, _)) = self
            .imus
            .iter()
            .find(|(_, r)| r.matrix()[2] != [0.0, 0.0, 1.0])
        {
            return Err(SimError::Config(ConfigError::invalid(
                "mountings",
                "IMUs whose z axis is the body's (upright, or turned about z) for a yaw recording",
                format!("{name}'s mounting"),
            )));
        }
        let n = self.imus.len();
        let names = self
            .imus
            .iter()
            .map(|(name, _)| format!("{name}_gz"))
            .collect();
        let metadata = raig_core::Metadata {
            source: format!("simulated ground robot, yaw of {n} IMUs"),
            scale_to_dps: 1.0,
            extra: Default::default(),
        };
        let mut recording =
            raig_core::Recording::with_capacity(names, metadata, self.time_s.len())?;
        let mut row = vec![0.0; n];
        let mut heading = 0.0;
        for (k, &t) in self.time_s.iter().enumerate() {
            for (i, r) in row.iter_mut().enumerate() {
                *r = self.readings_dps[k * 3 * n + 3 * i + 2];
            }
            let rate = self.truth_rate_dps[2][k];
            if k > 0 {
                heading += rate * (t - self.time_s[k - 1]);
            }
            recording.push_frame(t, &row, Some(rate), Some(heading))?;
        }
        self.attach_inputs(&mut recording)?;
        Ok(recording)
    }

    /// The array file that reads [`BodySim::write_csv`]'s output: each IMU's gyro and
    /// accelerometer columns (m/s^2, the array files' default unit) and its mounting as a
    /// matrix, the truth body rates.
    pub fn array_file(&self) -> ArrayFile {
        ArrayFile {
            name: Some("simulated 3-axis array".into()),
            time: "t_s".into(),
            scale: None,
            accel_scale: None,
            sampling: None,
            stamps: None,
            truth_rate: AxisColumns {
                x: Some("truth_rate_x_dps".into()),
                y: Some("truth_rate_y_dps".into()),
                z: Some("truth_rate_z_dps".into()),
            },
            truth_heading: None,
            inputs: self.input_names.clone(),
            imu: self
                .imus
                .iter()
                .map(|(name, rotation)| ImuFile {
                    name: name.clone(),
                    gyro: AxisColumns {
                        x: Some(format!("{name}_gx")),
                        y: Some(format!("{name}_gy")),
                        z: Some(format!("{name}_gz")),
                    },
                    scale: None,
                    accel: Some(AxisColumns {
                        x: Some(format!("{name}_ax")),
                        y: Some(format!("{name}_ay")),
                        z: Some(format!("{name}_az")),
                    }),
                    accel_scale: None,
                    axes: None,
                    rpy_deg: None,
                    quaternion: None,
                    matrix: Some(*rotation.matrix()),
                    position_m: None,
                    enabled: true,
                    topic: None,
                })
                .collect(),
        }
    }
}

/// A uniformly distributed rotation (Shoemake's method).
fn random_rotation(rng: &mut Xoshiro256PlusPlus) -> Rotation {
    let (u1, u2, u3): (f64, f64, f64) = (rng.random(), rng.random(), rng.random());
    let tau = std::f64::consts::TAU;
    let q = [
        (1.0 - u1).sqrt() * (tau * u2).sin(),
        (1.0 - u1).sqrt() * (tau * u2).cos(),
        u1.sqrt() * (tau * u3).sin(),
        u1.sqrt() * (tau * u3).cos(),
    ];
    Rotation::from_quaternion(q, "mounting").unwrap_or(Rotation::IDENTITY)
}

fn mountings(set: MountingSet, imus: usize, seed: u64) -> Vec<Rotation> {
    let map = |m: &str| Rotation::from_axis_map(m, "mounting").unwrap_or(Rotation::IDENTITY);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    (0..imus)
        .map(|i| match set {
            MountingSet::Identity => Rotation::IDENTITY,
            MountingSet::PaperBlock => {
                if (8..16).contains(&(i % 24)) {
                    map("y,-x,z")
                } else {
                    Rotation::IDENTITY
                }
            }
            MountingSet::Mixed => match i % 4 {
                0 => Rotation::IDENTITY,
                1 => map("-y,-x,-z"),
                2 => map("y,-x,z"),
                _ => random_rotation(&mut rng),
            },
        })
        .collect()
}

/// Streams of the 3-axis simulator, beside the single-axis simulator's.
const STREAM_BODY_MOTION: u64 = 1 << 40;
const STREAM_MOUNTINGS: u64 = (1 << 40) + 1;
const STREAM_CHANNEL: u64 = (1 << 40) + 1024;
/// Each IMU's accelerometers (its biases and noise): this plus the IMU's index.
const STREAM_ACCEL: u64 = 1 << 41;
/// The ground robot's signals.
const STREAM_SIGNALS: u64 = 1 << 42;
/// The ground robot's heading wander while driving.
const STREAM_WANDER: u64 = 1 << 43;

/// Every IMU's accelerometer readings (frame-major, x, y, z of each IMU in its own frame,
/// m/s^2) and biases: gravity and the forward acceleration of `motion` in the body frame at each frame
/// of `attitude` (body to world, z up), in each IMU's frame, plus its biases and white noise.
fn accelerometers(
    config: &BodySimConfig,
    rotations: &[Rotation],
    time_s: &[f64],
    attitude: &[Quaternion],
    motion: Option<&BodyMotion>,
) -> (Vec<f64>, Vec<[f64; 3]>) {
    let a = &config.accel;
    let sd = a.noise_mps2_per_sqrt_hz * config.base.log_rate_hz.sqrt();
    let mut cursor = 0;
    let body: Vec<[f64; 3]> = time_s
        .iter()
        .zip(attitude)
        .map(|(&t, &q)| {
            // The specific force is the acceleration minus gravity's (0, 0, -g).
            let up = rotate(conjugate(q), [0.0, 0.0, STANDARD_GRAVITY_MPS2]);
            let forward = motion.map_or(0.0, |m| {
                m.forward_accel_mps2(t, a.cruise_speed_mps, a.acceleration_mps2, &mut cursor)
            });
            [up[0] + forward, up[1], up[2]]
        })
        .collect();
    let per_imu: Vec<([f64; 3], Vec<[f64; 3]>)> = rotations
        .par_iter()
        .enumerate()
        .map(|(i, rotation)| {
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(stream_seed(
                config.base.seed,
                STREAM_ACCEL + i as u64,
            ));
            let bias: [f64; 3] = std::array::from_fn(|_| a.bias_sd_mps2 * normal(&mut rng));
            let m = rotation.matrix();
            let readings = body
                .iter()
                .map(|f| {
                    // v_sensor = R^T v_body: column `axis` of the mounting.
                    std::array::from_fn(|axis| {
                        m[0][axis] * f[0]
                            + m[1][axis] * f[1]
                            + m[2][axis] * f[2]
                            + bias[axis]
                            + sd * normal(&mut rng)
                    })
                })
                .collect();
            (bias, readings)
        })
        .collect();
    let mut out = Vec::with_capacity(time_s.len() * 3 * rotations.len());
    for k in 0..time_s.len() {
        for (_, imu) in &per_imu {
            out.extend_from_slice(&imu[k]);
        }
    }
    (out, per_imu.into_iter().map(|(bias, _)| bias).collect())
}

/// Simulate a 3-axis array.
pub fn simulate_body(config: &BodySimConfig) -> Result<BodySim, SimError> {
    config.validate()?;
    config.base.validate()?;
    let base = &config.base;
    let duration_s = base.duration.as_secs();
    let rotations = mountings(
        config.mountings,
        config.imus,
        stream_seed(base.seed, STREAM_MOUNTINGS),
    );
    let motion = match config.profile {
        BodyProfile::GroundRobot => Some(ground_robot(
            stream_seed(base.seed, STREAM_BODY_MOTION),
            duration_s,
            config.still_start_s,
            &config.wander,
            stream_seed(base.seed, STREAM_WANDER),
        )),
        BodyProfile::Servo => {
            if let Some(i) = rotations
                .iter()
                .position(|r| r.row(Axis::Z) != [0.0, 0.0, 1.0])
            {
                return Err(SimError::Config(ConfigError::invalid(
                    "mountings",
                    "mountings that keep body z the sensor's z (rotations about z) for the servo profile, which turns about z alone",
                    format!("imu{i}'s mounting {:?}", rotations[i].matrix()),
                )));
            }
            None
        }
    };
    // Channel c = 3 * imu + sensor axis; its truth is the body rate along that sensor axis,
    // column `axis` of the mounting (v_sensor = R^T v_body).
    let channels: Vec<Result<Vec<f64>, SimError>> = (0..config.imus * 3)
        .into_par_iter()
        .map(|c| {
            let (imu, axis) = (c / 3, c % 3);
            let m = rotations[imu].matrix();
            let p = [m[0][axis], m[1][axis], m[2][axis]];
            let mut channel = base.clone();
            channel.n_gyros = 1;
            channel.gyros_per_board = 1;
            channel.seed = stream_seed(base.seed, STREAM_CHANNEL + c as u64);
            channel.motion_seed = Some(crate::motion_seed(base));
            channel.motion = match (&motion, &base.motion) {
                (Some(body), _) => MotionConfig::Scripted {
                    segments: body.projected(p),
                },
                (None, servo) if p[2] == 1.0 => servo.clone(),
                (None, _) => MotionConfig::Static,
            };
            let recording = simulate(channel)?;
            Ok(recording.rates_dps().to_vec())
        })
        .collect();
    let channels: Vec<Vec<f64>> = channels.into_iter().collect::<Result<_, _>>()?;
    let frames = base.frames();
    let dt_log = 1.0 / base.log_rate_hz;
    let time_s: Vec<f64> = (0..frames).map(|k| k as f64 * dt_log).collect();
    let n = channels.len();
    let mut readings_dps = vec![0.0; frames * n];
    for (c, column) in channels.iter().enumerate() {
        for (k, &v) in column.iter().enumerate() {
            readings_dps[k * n + c] = v;
        }
    }
    // The truth: each axis's exact angle at the raw sample times, their differences the
    // rates (per frame) and the attitude increments (per raw step).
    let r = base.raw_per_log();
    let dt_raw = dt_log / r as f64;
    let raw_times: Vec<f64> = (0..=frames.saturating_sub(1) * r)
        .map(|j| j as f64 * dt_raw)
        .collect();
    let angles: [Vec<f64>; 3] = match &motion {
        Some(body) => body.angles(&raw_times),
        None => {
            let mut servo = crate::motion::Motion::new(&base.motion, crate::motion_seed(base));
            [
                vec![0.0; raw_times.len()],
                vec![0.0; raw_times.len()],
                raw_times.iter().map(|&t| servo.heading_deg(t)).collect(),
            ]
        }
    };
    let mut truth_rate_dps: [Vec<f64>; 3] = Default::default();
    for (a, angle) in angles.iter().enumerate() {
        truth_rate_dps[a] = (0..frames)
            .map(|k| {
                if k == 0 {
                    0.0
                } else {
                    (angle[k * r] - angle[(k - 1) * r]) / dt_log
                }
            })
            .collect();
    }
    let mut q: Quaternion = [1.0, 0.0, 0.0, 0.0];
    let mut truth_attitude = Vec::with_capacity(frames);
    truth_attitude.push(q);
    for j in 1..raw_times.len() {
        let phi = [0, 1, 2].map(|a| (angles[a][j] - angles[a][j - 1]).to_radians());
        q = multiply(q, raig_core::attitude::exp_rotation(phi));
        if j % r == 0 {
            let norm = q.iter().map(|v| v * v).sum::<f64>().sqrt();
            q = q.map(|v| v / norm);
            truth_attitude.push(q);
        }
    }
    let (accel_mps2, accel_bias_mps2) = accelerometers(
        config,
        &rotations,
        &time_s,
        &truth_attitude,
        motion.as_ref(),
    );
    let (input_names, inputs) = match &motion {
        Some(body) => (
            ROBOT_SIGNALS.map(String::from).to_vec(),
            robot_signals(config, body, &time_s, &truth_rate_dps[2]),
        ),
        None => (Vec::new(), Vec::new()),
    };
    Ok(BodySim {
        time_s,
        imus: rotations
            .into_iter()
            .enumerate()
            .map(|(i, r)| (format!("imu{i}"), r))
            .collect(),
        readings_dps,
        accel_mps2,
        accel_bias_mps2,
        truth_rate_dps,
        truth_attitude,
        input_names,
        inputs,
    })
}
