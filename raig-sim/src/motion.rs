//! Platform motion as a stream of constant-acceleration segments: still, the paper's servo
//! (back and forth, constant acceleration to a random target speed, fastest deceleration at the
//! goal, then a stop with an optional damped settling ring and holding jitter) or a user's
//! scripted profile. Rate and heading are exact at any time.

use std::collections::VecDeque;

use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};

use crate::config::{MotionConfig, Segment, ServoConfig};

/// A piece of motion: from `start_s` for `duration_s`, rate `rate_dps + accel_dps2 * dt`.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Piece {
    start_s: f64,
    duration_s: f64,
    rate_dps: f64,
    accel_dps2: f64,
    heading_deg: f64,
}

impl Piece {
    fn end_s(&self) -> f64 {
        self.start_s + self.duration_s
    }
    fn rate_at(&self, t: f64) -> f64 {
        self.rate_dps + self.accel_dps2 * (t - self.start_s)
    }
    fn heading_at(&self, t: f64) -> f64 {
        let dt = t - self.start_s;
        self.heading_deg + self.rate_dps * dt + 0.5 * self.accel_dps2 * dt * dt
    }
    fn end_heading(&self) -> f64 {
        self.heading_at(self.end_s())
    }
}

/// A damped ring about the goal after a hard stop: the heading offset
/// `amplitude_deg exp(-sigma tau) sin(omega tau)` for `tau = t - start_s >= 0` (zero at its
/// start, so the heading stays continuous).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Ring {
    start_s: f64,
    amplitude_deg: f64,
    sigma_per_s: f64,
    omega_rad_s: f64,
}

impl Ring {
    /// After this long the envelope is below 1e-12 of the amplitude: the ring is dropped.
    fn end_s(&self) -> f64 {
        self.start_s + 27.7 / self.sigma_per_s
    }
    fn heading_at(&self, t: f64) -> f64 {
        let tau = t - self.start_s;
        if tau <= 0.0 {
            return 0.0;
        }
        self.amplitude_deg * (-self.sigma_per_s * tau).exp() * (self.omega_rad_s * tau).sin()
    }
    fn rate_at(&self, t: f64) -> f64 {
        let tau = t - self.start_s;
        if tau <= 0.0 {
            return 0.0;
        }
        let (sin, cos) = (self.omega_rad_s * tau).sin_cos();
        self.amplitude_deg
            * (-self.sigma_per_s * tau).exp()
            * (self.omega_rad_s * cos - self.sigma_per_s * sin)
    }
}

enum Source {
    Still,
    Servo {
        config: ServoConfig,
        rng: Xoshiro256PlusPlus,
        /// The holding jitter's own stream: the moves are the same with jitter on or off.
        jitter_rng: Xoshiro256PlusPlus,
        direction: f64,
    },
    Scripted {
        segments: Vec<Segment>,
        next: usize,
    },
}

/// A hold of `duration_s` at heading `heading`: one still piece, or with `jitter_deg > 0` the
/// dither of a servo hunting about its set point, a position moving linearly between
/// independent offsets `N(0, jitter_deg^2)` every `1 / jitter_hz` (the first and last offsets 0,
/// so the hold starts and ends on the goal; the last interval takes the remainder). A hold
/// shorter than two intervals stays still.
fn push_hold(
    pieces: &mut VecDeque<Piece>,
    start: &mut f64,
    heading: &mut f64,
    duration_s: f64,
    jitter_deg: f64,
    jitter_hz: f64,
    rng: &mut Xoshiro256PlusPlus,
) {
    if duration_s <= 0.0 {
        return;
    }
    let knot_s = 1.0 / jitter_hz;
    let intervals = (duration_s / knot_s).floor() as usize;
    let goal = *heading;
    if jitter_deg <= 0.0 || intervals < 2 {
        pieces.push_back(Piece {
            start_s: *start,
            duration_s,
            rate_dps: 0.0,
            accel_dps2: 0.0,
            heading_deg: goal,
        });
        *start += duration_s;
        return;
    }
    // The hold ends exactly where a still one would: the moves keep their times.
    let end_s = *start + duration_s;
    let mut offset = 0.0;
    for i in 0..intervals {
        let last = i + 1 == intervals;
        let length = if last { end_s - *start } else { knot_s };
        let next = if last {
            0.0
        } else {
            jitter_deg * rand_distr::Distribution::<f64>::sample(&rand_distr::StandardNormal, rng)
        };
        pieces.push_back(Piece {
            start_s: *start,
            duration_s: length,
            rate_dps: (next - offset) / length,
            accel_dps2: 0.0,
            heading_deg: goal + offset,
        });
        *start = if last { end_s } else { *start + length };
        offset = next;
    }
    *heading = goal;
}

/// Streaming motion: answers rate and heading at non-decreasing times.
pub struct Motion {
    source: Source,
    pieces: VecDeque<Piece>,
    /// Settling rings added on top of the pieces, in start order.
    rings: VecDeque<Ring>,
}

impl Motion {
    /// The motion of `config`, its randomness drawn from `seed`.
    pub fn new(config: &MotionConfig, seed: u64) -> Self {
        let source = match config {
            MotionConfig::Static => Source::Still,
            MotionConfig::Servo(s) => Source::Servo {
                config: s.clone(),
                rng: Xoshiro256PlusPlus::seed_from_u64(seed),
                jitter_rng: Xoshiro256PlusPlus::seed_from_u64(crate::stream_seed(seed, 1)),
                direction: 1.0,
            },
            MotionConfig::Scripted { segments } => Source::Scripted {
                segments: segments.clone(),
                next: 0,
            },
        };
        let mut motion = Self {
            source,
            pieces: VecDeque::new(),
            rings: VecDeque::new(),
        };
        // The servo holds its start position first: a hold like every other (its jitter
        // included), room for a stationary calibration.
        if let (MotionConfig::Servo(s), Source::Servo { jitter_rng, .. }) =
            (config, &mut motion.source)
        {
            let (mut start, mut heading) = (0.0, 0.0);
            push_hold(
                &mut motion.pieces,
                &mut start,
                &mut heading,
                s.initial_dwell_s,
                s.hold_jitter_deg,
                s.hold_jitter_hz,
                jitter_rng,
            );
        }
        motion
    }

    fn extend(&mut self) {
        let (start_s, heading_deg) = self
            .pieces
            .back()
            .map_or((0.0, 0.0), |p| (p.end_s(), p.end_heading()));
        let push = |pieces: &mut VecDeque<Piece>,
                    start: &mut f64,
                    heading: &mut f64,
                    d: f64,
                    r: f64,
                    a: f64| {
            if d > 0.0 {
                let p = Piece {
                    start_s: *start,
                    duration_s: d,
                    rate_dps: r,
                    accel_dps2: a,
                    heading_deg: *heading,
                };
                *start = p.end_s();
                *heading = p.end_heading();
                pieces.push_back(p);
            }
        };
        let (mut t, mut h) = (start_s, heading_deg);
        match &mut self.source {
            Source::Still => push(&mut self.pieces, &mut t, &mut h, 3600.0, 0.0, 0.0),
            Source::Servo {
                config,
                rng,
                jitter_rng,
                direction,
            } => {
                let c = config.clone();
                let speed =
                    c.min_speed_dps + (c.max_speed_dps - c.min_speed_dps) * rng.random::<f64>();
                let (a, d) = (c.accel_dps2, c.decel_dps2);
                let (accel_dist, decel_dist) =
                    (speed * speed / (2.0 * a), speed * speed / (2.0 * d));
                let s = *direction;
                if accel_dist + decel_dist <= c.amplitude_deg {
                    let cruise = (c.amplitude_deg - accel_dist - decel_dist) / speed;
                    push(&mut self.pieces, &mut t, &mut h, speed / a, 0.0, s * a);
                    push(&mut self.pieces, &mut t, &mut h, cruise, s * speed, 0.0);
                    push(
                        &mut self.pieces,
                        &mut t,
                        &mut h,
                        speed / d,
                        s * speed,
                        -s * d,
                    );
                } else {
                    // Too short to reach the target speed: a triangle with the same sweep.
                    let peak = (2.0 * c.amplitude_deg * a * d / (a + d)).sqrt();
                    push(&mut self.pieces, &mut t, &mut h, peak / a, 0.0, s * a);
                    push(&mut self.pieces, &mut t, &mut h, peak / d, s * peak, -s * d);
                }
                // Land exactly on the goal: remove rounding drift of the heading.
                let arrival_dps = if let Some(last) = self.pieces.back_mut() {
                    let goal = if s > 0.0 { c.amplitude_deg } else { 0.0 };
                    let miss = goal - last.end_heading();
                    last.heading_deg += miss;
                    h = goal;
                    last.rate_dps.abs()
                } else {
                    0.0
                };
                if c.settle_amplitude_deg > 0.0 {
                    let omega_n = 2.0 * std::f64::consts::PI * c.settle_freq_hz;
                    let zeta = c.settle_damping_ratio;
                    self.rings.push_back(Ring {
                        start_s: t,
                        amplitude_deg: s * c.settle_amplitude_deg * arrival_dps / c.max_speed_dps,
                        sigma_per_s: zeta * omega_n,
                        omega_rad_s: omega_n * (1.0 - zeta * zeta).sqrt(),
                    });
                }
                let dwell = c.dwell_min_s + (c.dwell_max_s - c.dwell_min_s) * rng.random::<f64>();
                push_hold(
                    &mut self.pieces,
                    &mut t,
                    &mut h,
                    dwell,
                    c.hold_jitter_deg,
                    c.hold_jitter_hz,
                    jitter_rng,
                );
                *direction = -s;
            }
            Source::Scripted { segments, next } => {
                let seg = &segments[*next % segments.len()];
                *next += 1;
                let d = seg.duration.as_secs();
                let end = seg.end_rate_dps.unwrap_or(seg.start_rate_dps);
                push(
                    &mut self.pieces,
                    &mut t,
                    &mut h,
                    d,
                    seg.start_rate_dps,
                    (end - seg.start_rate_dps) / d,
                );
            }
        }
    }

    /// The settling rings' heading offset and rate at `t` (non-decreasing between calls);
    /// finished rings are dropped.
    fn rings_at(&mut self, t: f64) -> (f64, f64) {
        while self.rings.front().is_some_and(|r| r.end_s() <= t) {
            self.rings.pop_front();
        }
        self.rings
            .iter()
            .take_while(|r| r.start_s < t)
            .fold((0.0, 0.0), |(h, r), ring| {
                (h + ring.heading_at(t), r + ring.rate_at(t))
            })
    }

    /// The piece holding time `t` (t >= 0, non-decreasing between calls); earlier pieces are
    /// dropped.
    fn piece(&mut self, t: f64) -> Piece {
        loop {
            while self.pieces.len() > 1 && self.pieces[0].end_s() <= t {
                self.pieces.pop_front();
            }
            match self.pieces.back() {
                Some(last) if last.end_s() > t => break,
                _ => self.extend(),
            }
        }
        while self.pieces[0].end_s() <= t {
            self.pieces.pop_front();
        }
        self.pieces[0]
    }

    /// Rate at time `t`, deg/s (0 before the start).
    pub fn rate_dps(&mut self, t: f64) -> f64 {
        if t < 0.0 {
            return 0.0;
        }
        let piece = self.piece(t).rate_at(t);
        piece + self.rings_at(t).1
    }

    /// Heading at time `t`, deg (0 at and before the start).
    pub fn heading_deg(&mut self, t: f64) -> f64 {
        if t <= 0.0 {
            return 0.0;
        }
        let piece = self.piece(t).heading_at(t);
        piece + self.rings_at(t).0
    }

    /// Whether the platform ever moves.
    pub fn is_still(&self) -> bool {
        matches!(self.source, Source::Still)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use raig_core::Seconds;

    /// The servo of the `paper-servo` preset.
    fn servo() -> ServoConfig {
        match crate::SimConfig::preset("paper-servo").unwrap().motion {
            MotionConfig::Servo(servo) => servo,
            other => panic!("paper-servo moves with a servo, found {other:?}"),
        }
    }

    #[test]
    fn servo_sweeps_between_the_ends_within_the_speed_range() {
        let mut m = Motion::new(&MotionConfig::Servo(servo()), 3);
        let (mut lo, mut hi, mut vmax) = (f64::MAX, f64::MIN, 0.0f64);
        let dt = 0.01;
        for k in 0..(3600.0 / dt) as usize {
            let t = k as f64 * dt;
            let h = m.heading_deg(t);
            let r = m.rate_dps(t);
            lo = lo.min(h);
            hi = hi.max(h);
            vmax = vmax.max(r.abs());
            if t < 60.0 {
                assert_eq!(r, 0.0, "still during the initial dwell");
            }
        }
        assert!(lo > -1e-6 && (hi - 180.0).abs() < 1e-6, "{lo}..{hi}");
        assert!(vmax <= 90.0 + 1e-9 && vmax > 50.0, "{vmax}");
    }

    #[test]
    fn heading_is_the_integral_of_rate() {
        let mut m = Motion::new(&MotionConfig::Servo(servo()), 5);
        let dt = 1e-3;
        let mut integral = 0.0;
        for k in 0..600_000 {
            let t = (k as f64 + 0.5) * dt;
            integral += m.rate_dps(t) * dt;
        }
        let h = m.heading_deg(600.0);
        assert!((integral - h).abs() < 0.05, "{integral} vs {h}");
    }

    #[test]
    fn settling_and_jitter_keep_the_heading_the_integral_of_the_rate() {
        let mut c = servo();
        c.settle_amplitude_deg = 0.5;
        c.hold_jitter_deg = 0.05;
        let mut m = Motion::new(&MotionConfig::Servo(c), 5);
        let dt = 1e-4;
        let mut integral = 0.0;
        for k in 0..3_000_000 {
            let t = (k as f64 + 0.5) * dt;
            integral += m.rate_dps(t) * dt;
        }
        let h = m.heading_deg(300.0);
        // The midpoint rule errs by up to half a step times each rate jump (the hard stops).
        assert!((integral - h).abs() < 0.01, "{integral} vs {h}");
    }

    /// The moves are drawn from their own stream: with jitter on, the platform starts and ends
    /// each move where it would without, and holds about the goal with the stated RMS rate.
    #[test]
    fn holding_jitter_dithers_about_the_goal_and_leaves_the_moves_alone() {
        let mut c = servo();
        c.hold_jitter_deg = 0.05;
        c.hold_jitter_hz = 10.0;
        let mut jittery = Motion::new(&MotionConfig::Servo(c.clone()), 7);
        let mut plain = Motion::new(&MotionConfig::Servo(servo()), 7);
        let dt = 1e-3;
        let (mut sum_sq, mut held, mut worst_move) = (0.0, 0usize, 0.0f64);
        let mut initial_dither = 0usize;
        let mut was_still = true;
        for k in 0..1_200_000 {
            let t = (k as f64 + 0.5) * dt;
            let (rp, rj) = (plain.rate_dps(t), jittery.rate_dps(t));
            let (hp, hj) = (plain.heading_deg(t), jittery.heading_deg(t));
            let still = rp == 0.0;
            // The initial hold dithers too (a learned model must not find exact zeros there).
            initial_dither += usize::from(t < c.initial_dwell_s && rj != 0.0);
            if still && t > c.initial_dwell_s {
                sum_sq += rj * rj;
                held += 1;
                assert!(
                    (hj - hp).abs() < 0.05 * 8.0,
                    "{hj} far from the goal {hp} at {t}"
                );
            } else if !still {
                worst_move = worst_move.max((rj - rp).abs());
            }
            if was_still && !still {
                assert!((hj - hp).abs() < 1e-9, "a move starts off the goal at {t}");
            }
            was_still = still;
        }
        assert_eq!(worst_move, 0.0, "the moves are the same");
        assert!(
            initial_dither > 50_000,
            "{initial_dither} dithering samples in the first hold"
        );
        let rms = (sum_sq / held as f64).sqrt();
        // Interior intervals carry sqrt(2) sigma hz; the first and last of each hold less.
        let nominal = 2f64.sqrt() * c.hold_jitter_deg * c.hold_jitter_hz;
        assert!(
            rms > 0.8 * nominal && rms < 1.02 * nominal,
            "{rms} against {nominal}"
        );
    }

    /// After a hard stop the ring starts in the direction of travel, stays within its amplitude
    /// scaled by the arrival speed, and has died out a second later.
    #[test]
    fn the_settling_ring_overshoots_then_decays() {
        let mut c = servo();
        c.settle_amplitude_deg = 0.5;
        let mut ringing = Motion::new(&MotionConfig::Servo(c.clone()), 9);
        let mut plain = Motion::new(&MotionConfig::Servo(servo()), 9);
        let dt = 1e-3;
        let mut stop: Option<(f64, f64, f64)> = None; // (time, direction, arrival speed)
        let (mut stops, mut previous_rate) = (0, 0.0f64);
        for k in 0..600_000 {
            let t = (k as f64 + 0.5) * dt;
            let rp = plain.rate_dps(t);
            let offset = ringing.heading_deg(t) - plain.heading_deg(t);
            let _ = ringing.rate_dps(t);
            if rp == 0.0 && previous_rate != 0.0 {
                stop = Some((t, previous_rate.signum(), previous_rate.abs()));
            }
            if let Some((t0, direction, _)) = stop {
                let tau = t - t0;
                if (0.0..0.02).contains(&tau) {
                    assert!(
                        offset * direction >= -1e-12,
                        "overshoot against travel at {t}"
                    );
                }
                if tau > 1.0 && rp == 0.0 {
                    assert!(offset.abs() < 1e-5, "still ringing {offset} at {t}");
                    stop = None;
                    stops += 1;
                }
            }
            assert!(
                offset.abs() <= c.settle_amplitude_deg + 1e-9,
                "{offset} at {t}"
            );
            previous_rate = rp;
        }
        assert!(stops > 20, "{stops} stops checked");
    }

    #[test]
    fn scripted_segments_repeat() {
        let config = MotionConfig::Scripted {
            segments: vec![
                Segment {
                    duration: Seconds(2.0),
                    start_rate_dps: 0.0,
                    end_rate_dps: Some(10.0),
                },
                Segment {
                    duration: Seconds(1.0),
                    start_rate_dps: -10.0,
                    end_rate_dps: None,
                },
            ],
        };
        let mut m = Motion::new(&config, 0);
        assert_eq!(m.rate_dps(1.0), 5.0);
        assert_eq!(m.rate_dps(2.5), -10.0);
        assert_eq!(m.rate_dps(4.0), 5.0);
        // Heading after one cycle: 10 (ramp) - 10 (constant) = 0.
        assert!((m.heading_deg(3.0)).abs() < 1e-12);
    }
}
