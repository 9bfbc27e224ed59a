//! Platform motion as a stream of constant-acceleration segments: still, the paper's servo
//! (back and forth, constant acceleration to a random target speed, fastest deceleration at the
//! goal, random dwells) or a user's scripted profile. Rate and heading are exact at any time.

use std::collections::VecDeque;

use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};

use super::config::{MotionConfig, Segment, ServoConfig};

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

enum Source {
    Still,
    Servo {
        config: ServoConfig,
        rng: Xoshiro256PlusPlus,
        direction: f64,
    },
    Scripted {
        segments: Vec<Segment>,
        next: usize,
    },
}

/// Streaming motion: answers rate and heading at non-decreasing times.
pub struct Motion {
    source: Source,
    pieces: VecDeque<Piece>,
}

impl Motion {
    /// The motion of `config`, its randomness drawn from `seed`.
    pub fn new(config: &MotionConfig, seed: u64) -> Self {
        let source = match config {
            MotionConfig::Static => Source::Still,
            MotionConfig::Servo(s) => Source::Servo {
                config: s.clone(),
                rng: Xoshiro256PlusPlus::seed_from_u64(seed),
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
        };
        let first_dwell = match config {
            MotionConfig::Servo(s) => s.initial_dwell_s,
            _ => 0.0,
        };
        if first_dwell > 0.0 {
            motion.pieces.push_back(Piece {
                start_s: 0.0,
                duration_s: first_dwell,
                rate_dps: 0.0,
                accel_dps2: 0.0,
                heading_deg: 0.0,
            });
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
                if let Some(last) = self.pieces.back_mut() {
                    let goal = if s > 0.0 { c.amplitude_deg } else { 0.0 };
                    let miss = goal - last.end_heading();
                    last.heading_deg += miss;
                    h = goal;
                }
                let dwell = c.dwell_min_s + (c.dwell_max_s - c.dwell_min_s) * rng.random::<f64>();
                push(&mut self.pieces, &mut t, &mut h, dwell.max(1e-3), 0.0, 0.0);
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
        self.piece(t).rate_at(t)
    }

    /// Heading at time `t`, deg (0 at and before the start).
    pub fn heading_deg(&mut self, t: f64) -> f64 {
        if t <= 0.0 {
            return 0.0;
        }
        self.piece(t).heading_at(t)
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
        match super::super::SimConfig::preset("paper-servo")
            .unwrap()
            .motion
        {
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
