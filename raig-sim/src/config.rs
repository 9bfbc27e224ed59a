//! The simulator's configuration: every parameter of the sensor, temperature, board, outlier and
//! motion models, with units in the names, TOML via serde, validated on load (errors name the
//! key), and the two paper presets.

use raig_core::config::{require_non_negative, require_positive};
use raig_core::{ConfigError, Seconds, Validate};
use serde::{Deserialize, Serialize};

/// A whole simulation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimConfig {
    /// Seed of every random stream (each gyro, the temperature, each board, the motion).
    pub seed: u64,
    /// Length of the recording.
    pub duration: Seconds,
    /// Gyros simulated (three boards of 24 in the paper).
    pub n_gyros: usize,
    /// Gyros per board (the Fig. 4 block structure repeats per board).
    pub gyros_per_board: usize,
    /// Rate at which the gyros are read, Hz (the MPU-6000's 1 kHz).
    pub raw_rate_hz: f64,
    /// Rate at which the integrated readings are logged, Hz.
    pub log_rate_hz: f64,
    /// Per-gyro sensor model.
    pub sensor: SensorConfig,
    /// Board temperature and each gyro's sensitivity to it.
    pub temperature: TemperatureConfig,
    /// The block correlation within a board.
    pub board: BoardConfig,
    /// Gyros with occasional bias jumps.
    pub outliers: OutlierConfig,
    /// How the platform moves.
    pub motion: MotionConfig,
    /// Seed of the motion alone (default: drawn from `seed`): simulations of other sensors
    /// that share one motion (the 3-axis simulator's channels) give it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub motion_seed: Option<u64>,
}

/// Per-gyro noise, bias and digitisation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorConfig {
    /// Counts per deg/s (65.5 for the MPU-6000's +-500 deg/s range).
    pub sensitivity_lsb_per_dps: f64,
    /// ADC resolution, bits (16); readings saturate at the signed range.
    pub adc_bits: u32,
    /// Population mean of the angle random walk, deg/sqrt(h).
    pub arw_deg_per_sqrt_h: f64,
    /// Relative spread of the per-gyro ARW (log-normal sigma).
    pub arw_spread: f64,
    /// Standard deviation of the turn-on bias, deg/s.
    pub turn_on_bias_sd_dps: f64,
    /// Bias instability B (flat Allan floor 0.664 B), deg/h, population mean.
    pub bias_instability_deg_per_h: f64,
    /// Relative spread of the per-gyro B (log-normal sigma).
    pub bias_instability_spread: f64,
    /// Correlation times of the Gauss-Markov processes whose sum makes the flat floor, s.
    pub bias_correlation_times_s: Vec<f64>,
    /// Rate random walk K, deg/h/sqrt(h), population mean.
    pub rrw_deg_per_h_per_sqrt_h: f64,
    /// Relative spread of the per-gyro K (log-normal sigma).
    pub rrw_spread: f64,
    /// Standard deviation of the scale-factor error (a fraction: 0.003 = 0.3%).
    pub scale_factor_error_sd: f64,
}

/// One slowly varying board temperature shared by all gyros (warm-up plus wander) and a
/// per-gyro sensitivity: the common mode that stops averaging from paying off.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TemperatureConfig {
    /// Temperature at switch-on, deg C.
    pub initial_c: f64,
    /// Rise during warm-up, deg C.
    pub warmup_c: f64,
    /// Warm-up time constant, s.
    pub warmup_time_s: f64,
    /// Standard deviation of the slow wander, deg C.
    pub wander_sd_c: f64,
    /// Correlation time of the wander, s.
    pub wander_time_s: f64,
    /// The board's thermal lag: the wander (the room's) reaches the gyros through a first-order
    /// lag of this time constant, s; 0: none. A lagged temperature changes smoothly, so its
    /// share of the Allan deviation grows like tau at short averaging times (where Fig. 6's
    /// bias stability of the mean is read off) rather than like sqrt(tau).
    #[serde(default)]
    pub thermal_time_s: f64,
    /// Mean bias sensitivity to temperature, deg/s per deg C.
    pub sensitivity_mean_dps_per_c: f64,
    /// Spread of the sensitivity between gyros, deg/s per deg C.
    pub sensitivity_sd_dps_per_c: f64,
}

/// The Fig. 4 block correlation: per board, a shared Gauss-Markov process that enters gyros
/// 1-8 and 17-24 with + sign and the rotated gyros 9-16 with - sign.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoardConfig {
    /// Standard deviation of the shared process, deg/s.
    pub shared_sd_dps: f64,
    /// Its correlation time, s.
    pub shared_time_s: f64,
    /// The 1-based range of rotated gyros within a board, inclusive.
    pub rotated_first: usize,
    /// Last rotated gyro (1-based, inclusive).
    pub rotated_last: usize,
}

/// Gyros with bias jumps not described by a random walk (Fig. 2's outliers).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutlierConfig {
    /// Probability that a gyro is an outlier.
    pub fraction: f64,
    /// Mean number of jumps per hour of an outlier gyro.
    pub jumps_per_hour: f64,
    /// Standard deviation of a jump, deg/s.
    pub jump_sd_dps: f64,
}

/// The platform's motion.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "kebab-case", deny_unknown_fields)]
pub enum MotionConfig {
    /// Still: zero rate throughout.
    Static,
    /// The paper's servo: back and forth over `amplitude_deg`.
    Servo(ServoConfig),
    /// A list of segments, each a linear rate ramp, repeated until the end.
    Scripted {
        /// The segments, in order.
        segments: Vec<Segment>,
    },
}

/// The servo profile of the paper's Section IV-D.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ServoConfig {
    /// Sweep between the two end positions, deg.
    pub amplitude_deg: f64,
    /// Slowest target speed, deg/s.
    pub min_speed_dps: f64,
    /// Fastest target speed, deg/s.
    pub max_speed_dps: f64,
    /// Constant acceleration up to the target speed, deg/s^2.
    pub accel_dps2: f64,
    /// The fastest deceleration at the goal, deg/s^2.
    pub decel_dps2: f64,
    /// Shortest dwell between moves, s.
    pub dwell_min_s: f64,
    /// Longest dwell between moves, s.
    pub dwell_max_s: f64,
    /// Still time at the start (room for a stationary calibration), s.
    pub initial_dwell_s: f64,
    /// Resolution of the logged truth heading, deg (0: exact; 0.088 for a 12-bit Dynamixel).
    pub heading_resolution_deg: f64,
    /// How often the servo's position feedback (the logged truth heading) is read, Hz: each
    /// logged frame carries the latest reading, held. 0: at every logged frame. The paper
    /// gives no feedback rate.
    #[serde(default)]
    pub feedback_rate_hz: f64,
    /// Settling after the hard stop: the amplitude of a damped ring about the goal, deg, for an
    /// arrival at `max_speed_dps` (proportional to the arrival speed; it starts in the
    /// direction of travel). 0: the servo stops dead. The paper gives none.
    #[serde(default)]
    pub settle_amplitude_deg: f64,
    /// The ring's natural frequency, Hz.
    #[serde(default = "default_settle_freq_hz")]
    pub settle_freq_hz: f64,
    /// The ring's damping ratio (0 < zeta < 1).
    #[serde(default = "default_settle_damping")]
    pub settle_damping_ratio: f64,
    /// Holding jitter: the RMS of the position dither while the servo holds its goal, deg (a
    /// position-controlled servo hunts about its set point; it is not rate-exactly-zero). 0:
    /// perfectly still. The paper gives none.
    #[serde(default)]
    pub hold_jitter_deg: f64,
    /// The dither's knot rate, Hz: the position moves linearly between independent offsets
    /// this often (its rate is piecewise constant, RMS about `sqrt(2) hold_jitter_deg
    /// hold_jitter_hz`).
    #[serde(default = "default_hold_jitter_hz")]
    pub hold_jitter_hz: f64,
}

fn default_settle_freq_hz() -> f64 {
    8.0
}
fn default_settle_damping() -> f64 {
    0.3
}
fn default_hold_jitter_hz() -> f64 {
    10.0
}

/// One segment of a scripted profile: the rate ramps linearly from `start_rate_dps` to
/// `end_rate_dps` over `duration`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Segment {
    /// How long.
    pub duration: Seconds,
    /// Rate at the start, deg/s.
    pub start_rate_dps: f64,
    /// Rate at the end, deg/s (the start rate when absent: a constant segment).
    #[serde(default)]
    pub end_rate_dps: Option<f64>,
}

/// One sensor-side parameter of the paper presets: its dotted key, its value (TOML) and where
/// the value comes from.
#[derive(Clone, Debug, PartialEq)]
pub struct PresetSource {
    /// Dotted key, `sensor.arw_deg_per_sqrt_h`.
    pub key: &'static str,
    /// Its value in the `paper-static` preset (the servo preset's sensors are the same).
    pub value: String,
    /// The figure (or datasheet fact) it is identified from, or why it is raig's choice.
    pub source: &'static str,
}

/// Where each sensor-side value of the presets comes from: the one list `raig identify`
/// prints and a test holds to the preset's keys.
const SOURCES: &[(&str, &str)] = &[
    (
        "sensor.sensitivity_lsb_per_dps",
        "MPU-6000 datasheet, +-500 deg/s range (65.5 LSB per deg/s)",
    ),
    (
        "sensor.adc_bits",
        "MPU-6000 datasheet and Section IV-A: 16-bit ADCs",
    ),
    (
        "sensor.arw_deg_per_sqrt_h",
        "Fig. 5: the mean angle random walk, 0.23 deg/sqrt(h)",
    ),
    (
        "sensor.arw_spread",
        "Fig. 5: the spread of the 72 curves at tau = 1 s",
    ),
    (
        "sensor.turn_on_bias_sd_dps",
        "MPU-6000 datasheet zero-rate offset (a calibration removes it; no figure depends on it)",
    ),
    (
        "sensor.bias_instability_deg_per_h",
        "Fig. 5: the bias stability, 5.8 deg/h (the floor 0.664 B sits a little below the minimum, which the other terms raise)",
    ),
    (
        "sensor.bias_instability_spread",
        "Fig. 5: the spread of the 72 curves at their minima",
    ),
    (
        "sensor.bias_correlation_times_s",
        "Fig. 5: a flat floor from about 10 s to 100 s (the minimum between 10 and 100 s)",
    ),
    (
        "sensor.rrw_deg_per_h_per_sqrt_h",
        "Fig. 2: the biases' random-walk spread over 25 h; Fig. 5: the rise beyond 100 s",
    ),
    (
        "sensor.rrw_spread",
        "Fig. 5: the spread of the 72 curves at long tau",
    ),
    (
        "sensor.scale_factor_error_sd",
        "MPU-6000 datasheet sensitivity tolerance (+-3%, about 0.8% sd); static figures do not see it",
    ),
    (
        "temperature.initial_c",
        "room temperature (the bias depends on changes only)",
    ),
    (
        "temperature.warmup_c",
        "Figs. 8 and 9: the flattening at 10 min (Section IV-D names temperature as the common cause); 5 deg C of self-heating after switch-on, a powered board's usual few deg C",
    ),
    (
        "temperature.warmup_time_s",
        "self-heating of a powered board, about half an hour (raig's choice)",
    ),
    (
        "temperature.wander_sd_c",
        "Figs. 8 and 9: the mean filter's flattening beyond n = 10 at 10 min and 1 h (the common drift it needs)",
    ),
    (
        "temperature.wander_time_s",
        "Figs. 8 and 9: a room's temperature wander over hours (the flattening at both 10 min and 1 h)",
    ),
    (
        "temperature.thermal_time_s",
        "Fig. 6: the common drift must live beyond about 100 s, for the mean's bias stability tracks 1/sqrt(n) up to 72; the board's thermal lag (10 min) makes it smooth",
    ),
    (
        "temperature.sensitivity_mean_dps_per_c",
        "Figs. 8 and 9: the common share of the drift (the flattening)",
    ),
    (
        "temperature.sensitivity_sd_dps_per_c",
        "Fig. 2: the spread of the bias changes grows like sqrt(t) over 25 h, so the warm-up's spread must stay below the random walk's",
    ),
    (
        "board.shared_sd_dps",
        "Fig. 4: the block signs with small magnitudes; Fig. 6 bounds it, since a board's shared term does not average out",
    ),
    (
        "board.shared_time_s",
        "Fig. 4: correlation visible in 10 s means",
    ),
    (
        "board.rotated_first",
        "Fig. 4: gyros 9-16 of each board are rotated",
    ),
    (
        "board.rotated_last",
        "Fig. 4: gyros 9-16 of each board are rotated",
    ),
    (
        "outliers.fraction",
        "Fig. 2: a few outlier gyros (purple, blue) of 72",
    ),
    (
        "outliers.jumps_per_hour",
        "Fig. 2: a few large jumps over 25 h",
    ),
    (
        "outliers.jump_sd_dps",
        "Fig. 2: jumps large against the random-walk spread",
    ),
];

/// Every sensor-side value of the paper presets (`sensor`, `temperature`, `board`,
/// `outliers`) with its source, in [`SOURCES`] order.
pub fn preset_sources() -> Vec<PresetSource> {
    let preset = SimConfig::preset("paper-static").expect("a built-in preset");
    let value = toml::Value::try_from(&preset).expect("a preset serialises");
    SOURCES
        .iter()
        .map(|(key, source)| {
            let found = key
                .split('.')
                .try_fold(&value, |v, part| v.get(part))
                .map(|v| v.to_string())
                .unwrap_or_else(|| "(missing)".into());
            PresetSource {
                key,
                value: found,
                source,
            }
        })
        .collect()
}

/// The names of the built-in presets.
pub const PRESETS: &[&str] = &["paper-static", "paper-servo"];

impl SimConfig {
    /// Apply the usual command-line changes to a config (`raig simulate --duration --seed
    /// --gyros`, the Python package's `raig.simulate`): each `Some` replaces the field.
    pub fn with_overrides(
        mut self,
        duration: Option<Seconds>,
        seed: Option<u64>,
        n_gyros: Option<usize>,
    ) -> Self {
        if let Some(d) = duration {
            self.duration = d;
        }
        if let Some(seed) = seed {
            self.seed = seed;
        }
        if let Some(n) = n_gyros {
            self.n_gyros = n;
        }
        self
    }

    /// A built-in preset: `paper-static` (72 gyros, 25 h, still) or `paper-servo` (72 gyros,
    /// the servo profile, 2 h unless changed).
    pub fn preset(name: &str) -> Result<Self, ConfigError> {
        // The sensors are identified jointly against every figure that describes them alone
        // (Figs. 2, 4, 5, 6 and the mean filter's curves in Figs. 8 and 9): `cargo xtask
        // identify` checks each target and prints each value with its source (`SOURCES`).
        let sensor = SensorConfig {
            sensitivity_lsb_per_dps: 65.5,
            adc_bits: 16,
            arw_deg_per_sqrt_h: 0.23,
            arw_spread: 0.08,
            turn_on_bias_sd_dps: 0.5,
            bias_instability_deg_per_h: 7.1,
            bias_instability_spread: 0.1,
            bias_correlation_times_s: vec![8.0, 40.0, 200.0],
            rrw_deg_per_h_per_sqrt_h: 24.0,
            rrw_spread: 0.1,
            scale_factor_error_sd: 0.008,
        };
        let temperature = TemperatureConfig {
            initial_c: 25.0,
            warmup_c: 5.0,
            warmup_time_s: 1800.0,
            wander_sd_c: 0.6,
            wander_time_s: 3600.0,
            thermal_time_s: 600.0,
            sensitivity_mean_dps_per_c: 0.009,
            sensitivity_sd_dps_per_c: 0.0005,
        };
        let board = BoardConfig {
            shared_sd_dps: 0.0005,
            shared_time_s: 20.0,
            rotated_first: 9,
            rotated_last: 16,
        };
        let outliers = OutlierConfig {
            fraction: 0.04,
            jumps_per_hour: 0.3,
            jump_sd_dps: 0.03,
        };
        let base = Self {
            seed: 1,
            duration: Seconds(25.0 * 3600.0),
            n_gyros: 72,
            gyros_per_board: 24,
            raw_rate_hz: 1000.0,
            log_rate_hz: 100.0,
            sensor,
            temperature,
            board,
            outliers,
            motion: MotionConfig::Static,
            motion_seed: None,
        };
        match name {
            "paper-static" => Ok(base),
            "paper-servo" => Ok(Self {
                duration: Seconds(2.0 * 3600.0),
                // The paper's Section IV-D: back and forth over 180 deg, a target speed drawn
                // uniformly, constant acceleration, the fastest deceleration at the goal. Its
                // speed range, acceleration, stop and holding behaviour are not given: the
                // 10..90 deg/s range, 30 deg/s^2, 1000 deg/s^2, the stop of 1..6 s and the
                // perfectly still hold (no jitter, no settling) are raig's choices; the stop's
                // and the hold's consequence `experiments/paper/sensitivity.toml` shows. The truth is
                // the servo's feedback, as the paper logged it: a Dynamixel's 12-bit position
                // (360/4096 deg); its read rate is not given (every logged frame here).
                motion: MotionConfig::Servo(ServoConfig {
                    amplitude_deg: 180.0,
                    min_speed_dps: 10.0,
                    max_speed_dps: 90.0,
                    accel_dps2: 30.0,
                    decel_dps2: 1000.0,
                    dwell_min_s: 1.0,
                    dwell_max_s: 6.0,
                    initial_dwell_s: 60.0,
                    heading_resolution_deg: 360.0 / 4096.0,
                    feedback_rate_hz: 0.0,
                    settle_amplitude_deg: 0.0,
                    settle_freq_hz: default_settle_freq_hz(),
                    settle_damping_ratio: default_settle_damping(),
                    hold_jitter_deg: 0.0,
                    hold_jitter_hz: default_hold_jitter_hz(),
                }),
                ..base
            }),
            other => Err(ConfigError::invalid(
                "preset",
                format!("one of {}", PRESETS.join(", ")),
                format!("`{other}`"),
            )),
        }
    }

    /// Raw samples per logged frame (validated to be a whole number).
    pub fn raw_per_log(&self) -> usize {
        (self.raw_rate_hz / self.log_rate_hz).round() as usize
    }

    /// Logged frames in the recording.
    pub fn frames(&self) -> usize {
        (self.duration.as_secs() * self.log_rate_hz).round() as usize
    }

    /// What the run is, for size messages: `72 gyros x 6000 frames (60 s at 100 Hz)`.
    pub fn size_description(&self) -> String {
        format!(
            "{} gyros x {} frames ({} s at {} Hz)",
            self.n_gyros,
            self.frames(),
            self.duration.as_secs(),
            self.log_rate_hz
        )
    }

    /// Bytes of memory a whole run held as one recording takes (rates, time, truth: 8 bytes
    /// each), computed in floating point so that it cannot overflow.
    pub fn memory_estimate_bytes(&self) -> f64 {
        (self.duration.as_secs() * self.log_rate_hz).round() * (self.n_gyros as f64 + 3.0) * 8.0
    }

    /// Bytes of disk the run takes as `.npy` (8 per value) or CSV (about 21 per value: the
    /// shortest round-trip text of a reading and its comma).
    pub fn disk_estimate_bytes(&self, npy: bool) -> f64 {
        let per_value = if npy { 8.0 } else { 21.0 };
        (self.duration.as_secs() * self.log_rate_hz).round()
            * (self.n_gyros as f64 + 3.0)
            * per_value
    }
}

fn within(result: Result<(), ConfigError>, parent: &str) -> Result<(), ConfigError> {
    result.map_err(|e| e.within(parent))
}

impl Validate for SimConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        require_positive("duration", self.duration.as_secs(), "s")?;
        if self.n_gyros == 0 {
            return Err(ConfigError::invalid("n_gyros", "at least 1 gyro", 0));
        }
        if self.gyros_per_board == 0 {
            return Err(ConfigError::invalid("gyros_per_board", "at least 1", 0));
        }
        require_positive("raw_rate_hz", self.raw_rate_hz, "Hz")?;
        require_positive("log_rate_hz", self.log_rate_hz, "Hz")?;
        let ratio = self.raw_rate_hz / self.log_rate_hz;
        if ratio < 1.0 || (ratio - ratio.round()).abs() > 1e-9 {
            return Err(ConfigError::invalid(
                "log_rate_hz",
                "a rate that divides raw_rate_hz a whole number of times",
                self.log_rate_hz,
            ));
        }
        within(self.sensor.validate(), "sensor")?;
        within(self.temperature.validate(), "temperature")?;
        within(self.board.validate(), "board")?;
        within(self.outliers.validate(), "outliers")?;
        within(self.motion.validate(), "motion")
    }
}

impl Validate for SensorConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        require_positive(
            "sensitivity_lsb_per_dps",
            self.sensitivity_lsb_per_dps,
            "counts per deg/s",
        )?;
        if !(2..=32).contains(&self.adc_bits) {
            return Err(ConfigError::invalid(
                "adc_bits",
                "2 to 32 bits",
                self.adc_bits,
            ));
        }
        require_non_negative("arw_deg_per_sqrt_h", self.arw_deg_per_sqrt_h, "deg/sqrt(h)")?;
        require_non_negative("arw_spread", self.arw_spread, "(relative)")?;
        require_non_negative("turn_on_bias_sd_dps", self.turn_on_bias_sd_dps, "deg/s")?;
        require_non_negative(
            "bias_instability_deg_per_h",
            self.bias_instability_deg_per_h,
            "deg/h",
        )?;
        require_non_negative(
            "bias_instability_spread",
            self.bias_instability_spread,
            "(relative)",
        )?;
        for (i, t) in self.bias_correlation_times_s.iter().enumerate() {
            require_positive(&format!("bias_correlation_times_s[{i}]"), *t, "s")?;
        }
        if self.bias_instability_deg_per_h > 0.0 && self.bias_correlation_times_s.is_empty() {
            return Err(ConfigError::invalid(
                "bias_correlation_times_s",
                "at least one correlation time when bias_instability_deg_per_h > 0",
                "[]",
            ));
        }
        require_non_negative(
            "rrw_deg_per_h_per_sqrt_h",
            self.rrw_deg_per_h_per_sqrt_h,
            "deg/h/sqrt(h)",
        )?;
        require_non_negative("rrw_spread", self.rrw_spread, "(relative)")?;
        require_non_negative(
            "scale_factor_error_sd",
            self.scale_factor_error_sd,
            "(fraction)",
        )
    }
}

impl Validate for TemperatureConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        if !self.initial_c.is_finite() {
            return Err(ConfigError::invalid(
                "initial_c",
                "a finite temperature in deg C",
                self.initial_c,
            ));
        }
        if !self.warmup_c.is_finite() {
            return Err(ConfigError::invalid(
                "warmup_c",
                "a finite rise in deg C",
                self.warmup_c,
            ));
        }
        require_positive("warmup_time_s", self.warmup_time_s, "s")?;
        require_non_negative("wander_sd_c", self.wander_sd_c, "deg C")?;
        require_positive("wander_time_s", self.wander_time_s, "s")?;
        require_non_negative("thermal_time_s", self.thermal_time_s, "s")?;
        if !self.sensitivity_mean_dps_per_c.is_finite() {
            return Err(ConfigError::invalid(
                "sensitivity_mean_dps_per_c",
                "a finite sensitivity in deg/s per deg C",
                self.sensitivity_mean_dps_per_c,
            ));
        }
        require_non_negative(
            "sensitivity_sd_dps_per_c",
            self.sensitivity_sd_dps_per_c,
            "deg/s per deg C",
        )
    }
}

impl Validate for BoardConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        require_non_negative("shared_sd_dps", self.shared_sd_dps, "deg/s")?;
        require_positive("shared_time_s", self.shared_time_s, "s")?;
        if self.rotated_first == 0 || self.rotated_first > self.rotated_last {
            return Err(ConfigError::invalid(
                "rotated_first",
                "a 1-based gyro index no larger than rotated_last",
                self.rotated_first,
            ));
        }
        Ok(())
    }
}

impl Validate for OutlierConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        if !(0.0..=1.0).contains(&self.fraction) {
            return Err(ConfigError::invalid(
                "fraction",
                "a probability between 0 and 1",
                self.fraction,
            ));
        }
        require_non_negative("jumps_per_hour", self.jumps_per_hour, "per hour")?;
        require_non_negative("jump_sd_dps", self.jump_sd_dps, "deg/s")
    }
}

impl Validate for MotionConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        match self {
            Self::Static => Ok(()),
            Self::Servo(s) => {
                require_positive("amplitude_deg", s.amplitude_deg, "deg")?;
                require_positive("min_speed_dps", s.min_speed_dps, "deg/s")?;
                require_positive("max_speed_dps", s.max_speed_dps, "deg/s")?;
                if s.max_speed_dps < s.min_speed_dps {
                    return Err(ConfigError::invalid(
                        "max_speed_dps",
                        format!("at least min_speed_dps ({})", s.min_speed_dps),
                        s.max_speed_dps,
                    ));
                }
                require_positive("accel_dps2", s.accel_dps2, "deg/s^2")?;
                require_positive("decel_dps2", s.decel_dps2, "deg/s^2")?;
                require_non_negative("dwell_min_s", s.dwell_min_s, "s")?;
                require_non_negative("dwell_max_s", s.dwell_max_s, "s")?;
                if s.dwell_max_s < s.dwell_min_s {
                    return Err(ConfigError::invalid(
                        "dwell_max_s",
                        format!("at least dwell_min_s ({})", s.dwell_min_s),
                        s.dwell_max_s,
                    ));
                }
                require_non_negative("initial_dwell_s", s.initial_dwell_s, "s")?;
                require_non_negative("heading_resolution_deg", s.heading_resolution_deg, "deg")?;
                require_non_negative("feedback_rate_hz", s.feedback_rate_hz, "Hz")?;
                require_non_negative("settle_amplitude_deg", s.settle_amplitude_deg, "deg")?;
                require_positive("settle_freq_hz", s.settle_freq_hz, "Hz")?;
                if !(s.settle_damping_ratio > 0.0 && s.settle_damping_ratio < 1.0) {
                    return Err(ConfigError::invalid(
                        "settle_damping_ratio",
                        "a damping ratio strictly between 0 and 1 (an underdamped ring)",
                        s.settle_damping_ratio,
                    ));
                }
                require_non_negative("hold_jitter_deg", s.hold_jitter_deg, "deg")?;
                require_positive("hold_jitter_hz", s.hold_jitter_hz, "Hz")
            }
            Self::Scripted { segments } => {
                if segments.is_empty() {
                    return Err(ConfigError::invalid(
                        "segments",
                        "at least one segment",
                        "[]",
                    ));
                }
                for (i, seg) in segments.iter().enumerate() {
                    let key = format!("segments[{i}]");
                    require_positive(&format!("{key}.duration"), seg.duration.as_secs(), "s")?;
                    for (name, v) in [
                        ("start_rate_dps", Some(seg.start_rate_dps)),
                        ("end_rate_dps", seg.end_rate_dps),
                    ] {
                        if let Some(v) = v
                            && !v.is_finite()
                        {
                            return Err(ConfigError::invalid(
                                format!("{key}.{name}"),
                                "a finite rate in deg/s",
                                v,
                            ));
                        }
                    }
                }
                Ok(())
            }
        }
    }
}

#[cfg(test)]
mod tests;
