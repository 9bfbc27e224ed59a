//! The simulated 72-gyro testbed of the RAIG paper: MPU-6000-like z gyros read at 1 kHz
//! (white noise, turn-on bias, a Gauss-Markov-sum bias instability, rate random walk, a shared
//! board temperature with per-gyro sensitivity, the Fig. 4 block correlation, outlier jumps,
//! scale-factor error, 16-bit quantization and saturation), integrated by the microcontroller
//! and logged at 100 Hz, on a static or servo-driven platform; `body` makes 3-axis arrays of
//! such gyros on a body turning about three axes.
//!
//! Generation streams in chunks; every gyro has its own random stream, so gyro i is the same
//! whether 10 or 72 gyros are simulated, and results are identical for a seed whatever the
//! thread count.

pub mod body;
pub mod config;
pub mod motion;

use raig_core::{Metadata, Recording, RecordingError, Validate};
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;

pub use config::{
    BoardConfig, MotionConfig, OutlierConfig, PRESETS, PresetSource, Segment, SensorConfig,
    ServoConfig, SimConfig, TemperatureConfig, preset_sources,
};
use motion::Motion;

/// Allan variance of a Gauss-Markov process of standard deviation `sd` and correlation time
/// `time_s` at averaging time `tau_s`.
pub fn gauss_markov_avar(sd: f64, time_s: f64, tau_s: f64) -> f64 {
    let x = tau_s / time_s;
    2.0 * sd * sd * time_s / tau_s * (1.0 - (3.0 - 4.0 * (-x).exp() + (-2.0 * x).exp()) / (2.0 * x))
}

/// The standard deviation each Gauss-Markov process needs (per unit floor) so that their sum
/// has an Allan-deviation floor of 1 between the first and last correlation time.
pub fn floor_scale(times_s: &[f64]) -> f64 {
    if times_s.is_empty() {
        return 0.0;
    }
    let lo = times_s.iter().cloned().fold(f64::INFINITY, f64::min) * 1.9;
    let hi = times_s.iter().cloned().fold(0.0, f64::max) * 1.9;
    let steps = 50;
    let mean: f64 = (0..=steps)
        .map(|k| {
            let tau = lo * (hi / lo).powf(k as f64 / steps as f64);
            times_s
                .iter()
                .map(|&t| gauss_markov_avar(1.0, t, tau))
                .sum::<f64>()
        })
        .sum::<f64>()
        / (steps + 1) as f64;
    1.0 / mean.sqrt()
}

/// SplitMix64 finaliser: independent seeds for the independent streams.
fn stream_seed(seed: u64, stream: u64) -> u64 {
    let mut z = seed.wrapping_add(stream.wrapping_mul(0x9E37_79B9_7F4A_7C15));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

const STREAM_MOTION: u64 = 1;

/// The seed of `config`'s motion stream.
fn motion_seed(config: &SimConfig) -> u64 {
    config
        .motion_seed
        .unwrap_or_else(|| stream_seed(config.seed, STREAM_MOTION))
}
const STREAM_TEMPERATURE: u64 = 2;
const STREAM_BOARD: u64 = 1 << 16;
const STREAM_GYRO: u64 = 1 << 32;

pub(crate) fn normal(rng: &mut Xoshiro256PlusPlus) -> f64 {
    StandardNormal.sample(rng)
}

/// A first-order Gauss-Markov process sampled every `dt`.
#[derive(Clone, Debug)]
struct Markov {
    phi: f64,
    drive: f64,
    state: f64,
}

impl Markov {
    fn new(sd: f64, time_s: f64, dt: f64, rng: &mut Xoshiro256PlusPlus) -> Self {
        let phi = (-dt / time_s).exp();
        Self {
            phi,
            drive: sd * (1.0 - phi * phi).sqrt(),
            state: sd * normal(rng),
        }
    }
    #[inline]
    fn step(&mut self, rng: &mut Xoshiro256PlusPlus) -> f64 {
        self.state = self.phi * self.state + self.drive * normal(rng);
        self.state
    }
}

/// The drawn parameters of one gyro (for reports and tests).
#[derive(Clone, Debug, PartialEq)]
pub struct GyroParameters {
    /// Angle random walk, deg/sqrt(h).
    pub arw_deg_per_sqrt_h: f64,
    /// Bias instability B, deg/h.
    pub bias_instability_deg_per_h: f64,
    /// Rate random walk, deg/h/sqrt(h).
    pub rrw_deg_per_h_per_sqrt_h: f64,
    /// Turn-on bias, deg/s.
    pub turn_on_bias_dps: f64,
    /// Scale-factor error (fraction).
    pub scale_factor_error: f64,
    /// Temperature sensitivity, deg/s per deg C.
    pub temperature_sensitivity_dps_per_c: f64,
    /// +1, or -1 for the rotated block of its board.
    pub board_sign: f64,
    /// Whether it has bias jumps.
    pub outlier: bool,
}

struct GyroState {
    params: GyroParameters,
    rng: Xoshiro256PlusPlus,
    white_sd_raw_dps: f64,
    markov: Vec<Markov>,
    rrw_step_dps: f64,
    rrw_dps: f64,
    jump_probability: f64,
    jump_sd_dps: f64,
    jumps_dps: f64,
    board: usize,
}

impl GyroState {
    fn new(config: &SimConfig, index: usize) -> Self {
        let mut rng =
            Xoshiro256PlusPlus::seed_from_u64(stream_seed(config.seed, STREAM_GYRO + index as u64));
        let s = &config.sensor;
        let lognormal = |rng: &mut Xoshiro256PlusPlus, mean: f64, spread: f64| {
            mean * (spread * normal(rng) - 0.5 * spread * spread).exp()
        };
        let arw = lognormal(&mut rng, s.arw_deg_per_sqrt_h, s.arw_spread);
        let b = lognormal(
            &mut rng,
            s.bias_instability_deg_per_h,
            s.bias_instability_spread,
        );
        let k = lognormal(&mut rng, s.rrw_deg_per_h_per_sqrt_h, s.rrw_spread);
        let turn_on = s.turn_on_bias_sd_dps * normal(&mut rng);
        let sf = s.scale_factor_error_sd * normal(&mut rng);
        let t = &config.temperature;
        let sens = t.sensitivity_mean_dps_per_c + t.sensitivity_sd_dps_per_c * normal(&mut rng);
        let outlier = rng.random::<f64>() < config.outliers.fraction;
        let within_board = index % config.gyros_per_board + 1;
        let sign =
            if (config.board.rotated_first..=config.board.rotated_last).contains(&within_board) {
                -1.0
            } else {
                1.0
            };
        let dt_log = 1.0 / config.log_rate_hz;
        let floor_dps = raig_core::units::flicker_floor_dps(b);
        let scale = floor_scale(&s.bias_correlation_times_s);
        let markov = s
            .bias_correlation_times_s
            .iter()
            .map(|&time| Markov::new(floor_dps * scale, time, dt_log, &mut rng))
            .collect();
        let k_dps_per_sqrt_s = raig_core::units::rrw_dps_per_sqrt_s(k);
        let jump_probability = if outlier {
            config.outliers.jumps_per_hour * dt_log / 3600.0
        } else {
            0.0
        };
        Self {
            params: GyroParameters {
                arw_deg_per_sqrt_h: arw,
                bias_instability_deg_per_h: b,
                rrw_deg_per_h_per_sqrt_h: k,
                turn_on_bias_dps: turn_on,
                scale_factor_error: sf,
                temperature_sensitivity_dps_per_c: sens,
                board_sign: sign,
                outlier,
            },
            rng,
            white_sd_raw_dps: raig_core::units::arw_density_dps_per_sqrt_hz(arw)
                * config.raw_rate_hz.sqrt(),
            markov,
            rrw_step_dps: k_dps_per_sqrt_s * dt_log.sqrt(),
            rrw_dps: 0.0,
            jump_probability,
            jump_sd_dps: config.outliers.jump_sd_dps,
            jumps_dps: 0.0,
            board: index / config.gyros_per_board,
        }
    }
}

/// Shared per-frame inputs of a chunk.
struct Shared<'a> {
    raw_truth_dps: &'a [f64],
    temperature_delta_c: &'a [f64],
    board_dps: &'a [Vec<f64>],
    raw_per_log: usize,
    sensitivity: f64,
    count_min: f64,
    count_max: f64,
}

/// Round to the nearest integer (ties to even) with two additions: exact for |x| < 2^51, and
/// far faster than `f64::round` on baseline x86-64, which has no rounding instruction. Counts
/// beyond that range saturate anyway.
#[inline(always)]
fn round_to_count(x: f64) -> f64 {
    const MAGIC: f64 = 6_755_399_441_055_744.0; // 1.5 * 2^52
    if x.abs() < 4.0e15 {
        (x + MAGIC) - MAGIC
    } else {
        x
    }
}

/// Raw samples of a logged frame drawn and counted together in [`generate_gyro`] (the
/// paper's 1 kHz into 100 Hz is ten).
const RAW_GROUP: usize = 16;

fn generate_gyro(gyro: &mut GyroState, shared: &Shared<'_>, out: &mut [f64]) {
    let r = shared.raw_per_log;
    let gain = 1.0 + gyro.params.scale_factor_error;
    let board = &shared.board_dps[gyro.board];
    for (f, value) in out.iter_mut().enumerate() {
        let mut bias = gyro.params.turn_on_bias_dps;
        for m in &mut gyro.markov {
            bias += m.step(&mut gyro.rng);
        }
        gyro.rrw_dps += gyro.rrw_step_dps * normal(&mut gyro.rng);
        if gyro.jump_probability > 0.0 && gyro.rng.random::<f64>() < gyro.jump_probability {
            gyro.jumps_dps += gyro.jump_sd_dps * normal(&mut gyro.rng);
        }
        bias += gyro.rrw_dps + gyro.jumps_dps;
        bias += gyro.params.temperature_sensitivity_dps_per_c * shared.temperature_delta_c[f];
        bias += gyro.params.board_sign * board[f];
        let truth = &shared.raw_truth_dps[f * r..(f + 1) * r];
        let mut counts = 0.0;
        // The raw samples in groups: first the group's noise draws (in order, the same
        // stream), then its counts without a dependency between samples (it vectorises),
        // then their sum in order.
        for group in truth.chunks(RAW_GROUP) {
            let mut noise = [0.0; RAW_GROUP];
            for n in &mut noise[..group.len()] {
                *n = normal(&mut gyro.rng);
            }
            let mut sample_counts = [0.0; RAW_GROUP];
            for ((c, &rate), &n) in sample_counts.iter_mut().zip(group).zip(&noise) {
                let reading = rate * gain + bias + gyro.white_sd_raw_dps * n;
                *c = round_to_count(reading * shared.sensitivity)
                    .max(shared.count_min)
                    .min(shared.count_max);
            }
            for c in &sample_counts[..group.len()] {
                counts += c;
            }
        }
        *value = counts / (r as f64 * shared.sensitivity);
    }
}

/// One chunk of logged frames.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Chunk {
    /// Frame times, s.
    pub time_s: Vec<f64>,
    /// Frame-major rates, deg/s.
    pub rates_dps: Vec<f64>,
    /// Mean true rate over each frame's interval, deg/s.
    pub truth_rate_dps: Vec<f64>,
    /// True heading at each frame time, deg (quantized when configured).
    pub truth_heading_deg: Vec<f64>,
}

/// The streaming simulator.
pub struct Simulator {
    config: SimConfig,
    gyros: Vec<GyroState>,
    motion: Motion,
    temperature_rng: Xoshiro256PlusPlus,
    wander: Markov,
    /// The wander after the board's thermal lag, deg C, and the lag's per-frame factor
    /// `exp(-dt / thermal_time_s)` (0: no lag).
    lagged_wander_c: f64,
    thermal_phi: f64,
    boards: Vec<(Xoshiro256PlusPlus, Markov)>,
    next_frame: usize,
    columns: Vec<f64>,
    raw_truth: Vec<f64>,
    temperature_delta: Vec<f64>,
    board_values: Vec<Vec<f64>>,
    previous_heading_deg: f64,
    /// The servo's position feedback: the index of its next reading (at
    /// `index / feedback_rate_hz`) and the latest reading, deg (exact, before the resolution).
    next_feedback: u64,
    feedback_deg: f64,
}

impl Simulator {
    /// A simulator of `config` (validated first).
    pub fn new(config: SimConfig) -> Result<Self, raig_core::ConfigError> {
        config.validate()?;
        let dt_log = 1.0 / config.log_rate_hz;
        let gyros = (0..config.n_gyros)
            .map(|i| GyroState::new(&config, i))
            .collect();
        let mut temperature_rng =
            Xoshiro256PlusPlus::seed_from_u64(stream_seed(config.seed, STREAM_TEMPERATURE));
        let wander = Markov::new(
            config.temperature.wander_sd_c,
            config.temperature.wander_time_s,
            dt_log,
            &mut temperature_rng,
        );
        let n_boards = config.n_gyros.div_ceil(config.gyros_per_board);
        let boards = (0..n_boards)
            .map(|b| {
                let mut rng = Xoshiro256PlusPlus::seed_from_u64(stream_seed(
                    config.seed,
                    STREAM_BOARD + b as u64,
                ));
                let m = Markov::new(
                    config.board.shared_sd_dps,
                    config.board.shared_time_s,
                    dt_log,
                    &mut rng,
                );
                (rng, m)
            })
            .collect();
        let motion = Motion::new(&config.motion, motion_seed(&config));
        Ok(Self {
            gyros,
            motion,
            temperature_rng,
            lagged_wander_c: wander.state,
            thermal_phi: if config.temperature.thermal_time_s > 0.0 {
                (-dt_log / config.temperature.thermal_time_s).exp()
            } else {
                0.0
            },
            wander,
            boards,
            next_frame: 0,
            columns: Vec::new(),
            raw_truth: Vec::new(),
            temperature_delta: Vec::new(),
            board_values: vec![Vec::new(); n_boards],
            previous_heading_deg: 0.0,
            next_feedback: 0,
            feedback_deg: 0.0,
            config,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &SimConfig {
        &self.config
    }

    /// Column names of the gyros: `g00` .. `g71` (wider for 100 or more).
    pub fn gyro_names(&self) -> Vec<String> {
        let width = if self.config.n_gyros > 100 {
            (self.config.n_gyros - 1).to_string().len()
        } else {
            2
        };
        (0..self.config.n_gyros)
            .map(|i| format!("g{i:0width$}"))
            .collect()
    }

    /// Whether the recording carries truth columns (moving profiles).
    pub fn has_truth(&self) -> bool {
        !self.motion.is_still()
    }

    /// The drawn parameters of gyro `index`.
    pub fn gyro_parameters(&self, index: usize) -> &GyroParameters {
        &self.gyros[index].params
    }

    /// Frames still to come.
    pub fn remaining(&self) -> usize {
        self.config.frames().saturating_sub(self.next_frame)
    }

    /// Read the servo's position feedback at `feedback_hz` up to time `t` (nothing at 0 Hz);
    /// the motion streams forward, so calls come in time order.
    fn read_feedback(&mut self, feedback_hz: f64, t: f64) {
        if feedback_hz > 0.0 {
            while self.next_feedback as f64 / feedback_hz <= t {
                self.feedback_deg = self
                    .motion
                    .heading_deg(self.next_feedback as f64 / feedback_hz);
                self.next_feedback += 1;
            }
        }
    }

    /// Generate up to `max_frames` further frames into `chunk` (replacing its contents);
    /// returns the number generated (0 at the end).
    pub fn next_chunk(&mut self, max_frames: usize, chunk: &mut Chunk) -> usize {
        let frames = max_frames.min(self.remaining());
        let n = self.config.n_gyros;
        let r = self.config.raw_per_log();
        let dt_log = 1.0 / self.config.log_rate_hz;
        let dt_raw = dt_log / r as f64;
        chunk.time_s.clear();
        chunk.truth_rate_dps.clear();
        chunk.truth_heading_deg.clear();
        self.raw_truth.clear();
        self.temperature_delta.clear();
        let t = self.config.temperature.clone();
        let (resolution, feedback_hz) = match &self.config.motion {
            MotionConfig::Servo(s) => (s.heading_resolution_deg, s.feedback_rate_hz),
            _ => (0.0, 0.0),
        };

        for k in 0..frames {
            let frame = self.next_frame + k;
            let t_end = frame as f64 * dt_log;
            let t_start = t_end - dt_log;
            // Raw samples at the middle of each raw interval: their mean is the exact interval
            // mean for piecewise-linear rates.
            for j in 0..r {
                let ts = t_start + (j as f64 + 0.5) * dt_raw;
                self.read_feedback(feedback_hz, ts);
                self.raw_truth.push(self.motion.rate_dps(ts));
            }
            self.read_feedback(feedback_hz, t_end);
            let heading = self.motion.heading_deg(t_end);
            chunk.time_s.push(t_end);
            chunk
                .truth_rate_dps
                .push((heading - self.previous_heading_deg) / dt_log);
            self.previous_heading_deg = heading;
            let logged = if feedback_hz > 0.0 {
                self.feedback_deg
            } else {
                heading
            };
            chunk.truth_heading_deg.push(if resolution > 0.0 {
                (logged / resolution).round() * resolution
            } else {
                logged
            });
            let warm = t.warmup_c * (1.0 - (-t_end.max(0.0) / t.warmup_time_s).exp());
            let wander = self.wander.step(&mut self.temperature_rng);
            self.lagged_wander_c =
                self.thermal_phi * self.lagged_wander_c + (1.0 - self.thermal_phi) * wander;
            self.temperature_delta.push(warm + self.lagged_wander_c);
        }
        for ((rng, m), values) in self.boards.iter_mut().zip(&mut self.board_values) {
            values.clear();
            values.extend((0..frames).map(|_| m.step(rng)));
        }
        let max_count = (1u64 << (self.config.sensor.adc_bits - 1)) as f64;
        let shared = Shared {
            raw_truth_dps: &self.raw_truth,
            temperature_delta_c: &self.temperature_delta,
            board_dps: &self.board_values,
            raw_per_log: r,
            sensitivity: self.config.sensor.sensitivity_lsb_per_dps,
            count_min: -max_count,
            count_max: max_count - 1.0,
        };
        self.columns.resize(n * frames, 0.0);
        if frames > 0 {
            self.gyros
                .par_iter_mut()
                .zip(self.columns.par_chunks_mut(frames))
                .for_each(|(gyro, column)| generate_gyro(gyro, &shared, column));
        }
        chunk.rates_dps.resize(n * frames, 0.0);
        for (g, column) in self.columns.chunks_exact(frames.max(1)).enumerate().take(n) {
            for (f, &v) in column.iter().enumerate() {
                chunk.rates_dps[f * n + g] = v;
            }
        }
        self.next_frame += frames;
        frames
    }

    /// Metadata describing this simulation.
    pub fn metadata(&self) -> Metadata {
        let mut extra = std::collections::BTreeMap::new();
        extra.insert("seed".into(), self.config.seed.to_string());
        extra.insert(
            "config".into(),
            toml::to_string(&self.config).unwrap_or_default(),
        );
        Metadata {
            source: format!(
                "raig simulator ({} gyros, seed {})",
                self.config.n_gyros, self.config.seed
            ),
            scale_to_dps: 1.0,
            extra,
        }
    }

    /// Run to the end into one in-memory recording (for tests and short runs; long runs should
    /// stream chunks to disk).
    pub fn into_recording(mut self) -> Result<Recording, RecordingError> {
        let frames = self.remaining();
        let mut recording = Recording::with_capacity(self.gyro_names(), self.metadata(), frames)?;
        let truth = self.has_truth();
        let n = self.config.n_gyros;
        let mut chunk = Chunk::default();
        while self.next_chunk(10_000, &mut chunk) > 0 {
            for (k, &t) in chunk.time_s.iter().enumerate() {
                let (tr, th) = if truth {
                    (
                        Some(chunk.truth_rate_dps[k]),
                        Some(chunk.truth_heading_deg[k]),
                    )
                } else {
                    (None, None)
                };
                recording.push_frame(t, &chunk.rates_dps[k * n..(k + 1) * n], tr, th)?;
            }
        }
        Ok(recording)
    }
}

/// The exact heading of `config`'s motion at every logged frame, deg, when the logged truth
/// is not it (a servo whose position feedback has a resolution or a rate of its own); `None`
/// when the logged truth heading is exact. The motion alone is replayed (same seed, same
/// moves), not the gyros: for diagnosing errors measured against the feedback.
pub fn exact_heading_deg(config: &SimConfig) -> Option<Vec<f64>> {
    let MotionConfig::Servo(servo) = &config.motion else {
        return None;
    };
    if servo.heading_resolution_deg == 0.0 && servo.feedback_rate_hz == 0.0 {
        return None;
    }
    let mut motion = Motion::new(&config.motion, motion_seed(config));
    let dt_log = 1.0 / config.log_rate_hz;
    Some(
        (0..config.frames())
            .map(|frame| motion.heading_deg(frame as f64 * dt_log))
            .collect(),
    )
}

/// Simulate `config` into a recording.
pub fn simulate(config: SimConfig) -> Result<Recording, SimError> {
    Ok(Simulator::new(config)?.into_recording()?)
}

/// Why a simulation failed.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A bad configuration.
    #[error(transparent)]
    Config(#[from] raig_core::ConfigError),
    /// An inconsistent recording (a bug: the simulator only makes valid frames).
    #[error(transparent)]
    Recording(#[from] RecordingError),
}
