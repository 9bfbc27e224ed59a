//! The experiment file's schema: the data source, the protocol, `[[learn]]` models, `[[tune]]`
//! filters, the compared filters, the claims, the `--quick` overrides and a `[sweep]` of
//! simulator keys, as serde types with typed enums.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use raig_core::{RateSampling, Recording, Seconds};
use raig_io::ColumnSelection;
use raig_sim::SimConfig;
use raig_sim::body::{BodyProfile, BodySimConfig, MountingSet};
use serde::{Deserialize, Serialize};

use crate::protocol::{SegmentChoice, SubsetChoice};

/// Where an experiment's data comes from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "kebab-case", deny_unknown_fields)]
pub enum DataSource {
    /// The built-in simulator of the paper's testbed.
    Simulator {
        /// A preset (`paper-servo`, `paper-static`); default `paper-servo`.
        #[serde(default = "default_preset")]
        preset: String,
        /// A full simulator config file (TOML, as `raig simulate --print-config` writes)
        /// instead of the preset; relative to the experiment file.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        config: Option<PathBuf>,
        /// Length of the recording.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        duration: Option<Seconds>,
        /// Simulator seed.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        seed: Option<u64>,
        /// Gyros simulated.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        n_gyros: Option<usize>,
        /// Logged sample rate, Hz.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        log_rate_hz: Option<f64>,
        /// Further simulator keys to set, dotted paths into the config's TOML form
        /// (`set = { "motion.hold_jitter_deg" = 0.05 }`), applied after the keys above and
        /// validated as `raig simulate --print-config` would write them.
        #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
        set: BTreeMap<String, toml::Value>,
    },
    /// A recording (CSV, or .npy with its sidecar) with ground truth.
    Recording {
        /// The file, relative to the experiment file.
        path: PathBuf,
        /// Time column.
        #[serde(default = "default_time")]
        time: String,
        /// Gyro columns (names or globs); empty: all but time and truth.
        #[serde(default)]
        gyros: Vec<String>,
        /// Factor into deg/s.
        #[serde(default = "default_scale")]
        scale: f64,
        /// Truth rate column.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        truth_rate: Option<String>,
        /// Truth heading column (needed for heading errors).
        truth_heading: String,
        /// Input columns (names or globs) the models read by name (`input = "motors_on"`).
        #[serde(default, skip_serializing_if = "Vec::is_empty")]
        inputs: Vec<String>,
    },
    /// The simulated ground robot (`raig simulate --body ground-robot`): `imus` upright IMUs of
    /// the paper's sensors (the `paper-servo` preset's gyros, read at its rates) on a robot
    /// that drives, turns and stops, fused about yaw: the gyros are the IMUs' z gyros, the
    /// truth the body's yaw rate and heading, and the robot's signals (`motors_on`,
    /// `cmd_speed_mps`, `cmd_yaw_dps`, `odom_yaw_dps`) its inputs.
    GroundRobot {
        /// Length of the recording.
        duration: Seconds,
        /// Simulator seed.
        #[serde(default = "default_seed")]
        seed: u64,
        /// IMUs simulated (the gyro counts of the protocol draw from their z gyros).
        imus: usize,
        /// Standard deviation of the yaw rate's wander while driving, deg/s (0, the default:
        /// straight drives; see `raig_sim::body::DriveWanderSim`).
        #[serde(default)]
        drive_wander_dps: f64,
        /// Correlation time of that wander, s.
        #[serde(default = "default_drive_wander_time")]
        drive_wander_time_s: f64,
        /// The wheel encoders' counts per wheel turn (absent: `RobotSignalsSim`'s default,
        /// 1024-line quadrature encoders, 4096).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        encoder_counts_per_rev: Option<u32>,
        /// White noise on the wheel odometry's yaw rate beyond the encoders' quantisation,
        /// deg/s per frame (absent: `RobotSignalsSim`'s default, none).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        odometry_noise_dps: Option<f64>,
        /// Further keys of the sensors' simulator config to set, as in the `simulator`
        /// source (`set = { "sensor.scale_factor_error_sd" = 0.001 }`): keys under `sensor.`,
        /// `temperature.`, `board.` and `outliers.`; others are refused.
        #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
        set: BTreeMap<String, toml::Value>,
    },
}

fn default_drive_wander_time() -> f64 {
    raig_sim::body::DriveWanderSim::default().time_s
}

fn default_seed() -> u64 {
    1
}

fn default_preset() -> String {
    "paper-servo".into()
}
fn default_time() -> String {
    "t_s".into()
}
fn default_scale() -> f64 {
    1.0
}

impl DataSource {
    /// The simulator config this source stands for (None for a recording).
    pub fn sim_config(&self, base_dir: &Path) -> Result<Option<SimConfig>, String> {
        match self {
            Self::Simulator {
                preset,
                config,
                duration,
                seed,
                n_gyros,
                log_rate_hz,
                set,
            } => {
                let mut sim = match config {
                    Some(path) => {
                        let path = base_dir.join(path);
                        let text = std::fs::read_to_string(&path).map_err(|e| {
                            format!("data.config: cannot read {}: {e}", path.display())
                        })?;
                        raig_core::config::from_toml_str::<SimConfig>(
                            &text,
                            &path.display().to_string(),
                        )
                        .map_err(|e| format!("data.config: {e}"))?
                    }
                    None => SimConfig::preset(preset).map_err(|e| format!("data.preset: {e}"))?,
                };
                if let Some(d) = duration {
                    sim.duration = *d;
                }
                if let Some(s) = seed {
                    sim.seed = *s;
                }
                if let Some(n) = n_gyros {
                    sim.n_gyros = *n;
                }
                if let Some(r) = log_rate_hz {
                    sim.log_rate_hz = *r;
                }
                raig_core::Validate::validate(&sim).map_err(|e| format!("data: {e}"))?;
                if !set.is_empty() {
                    let overrides: Vec<String> =
                        set.iter().map(|(k, v)| format!("{k}={v}")).collect();
                    sim = raig_core::config::apply_overrides(&sim, &overrides)
                        .map_err(|e| format!("data.set: {e}"))?;
                }
                Ok(Some(sim))
            }
            Self::Recording { path, .. } => {
                let path = base_dir.join(path);
                if !path.is_file() {
                    return Err(format!("data.path: no such file {}", path.display()));
                }
                Ok(None)
            }
            // The base of the body simulation, with one gyro per IMU (what the protocol draws
            // from), for the checks of duration, gyro counts and memory.
            Self::GroundRobot { .. } => {
                let body = self.body_config().expect("a ground robot source")?;
                Ok(Some(SimConfig {
                    n_gyros: body.imus,
                    ..body.base
                }))
            }
        }
    }

    /// The 3-axis simulation a `ground-robot` source runs (None for the others).
    pub fn body_config(&self) -> Option<Result<BodySimConfig, String>> {
        let Self::GroundRobot {
            duration,
            seed,
            imus,
            drive_wander_dps,
            drive_wander_time_s,
            encoder_counts_per_rev,
            odometry_noise_dps,
            set,
        } = self
        else {
            return None;
        };
        if !(drive_wander_dps.is_finite() && *drive_wander_dps >= 0.0) {
            return Some(Err(format!(
                "data.drive_wander_dps: expected a finite value >= 0 (deg/s), found {drive_wander_dps}"
            )));
        }
        if let Some(noise) = odometry_noise_dps
            && !(noise.is_finite() && *noise >= 0.0)
        {
            return Some(Err(format!(
                "data.odometry_noise_dps: expected a finite value >= 0 (deg/s per frame), found {noise}"
            )));
        }
        if *encoder_counts_per_rev == Some(0) {
            return Some(Err(
                "data.encoder_counts_per_rev: expected at least one count per wheel turn, found 0"
                    .to_string(),
            ));
        }
        if !(drive_wander_time_s.is_finite() && *drive_wander_time_s > 0.0) {
            return Some(Err(format!(
                "data.drive_wander_time_s: expected a finite value > 0 (s), found {drive_wander_time_s}"
            )));
        }
        Some(
            BodySimConfig::new(
                *imus,
                BodyProfile::GroundRobot,
                MountingSet::Identity,
                *duration,
                *seed,
            )
            .map_err(|e| format!("data: {e}"))
            .and_then(|body| {
                // The ground robot's own keys (duration, seed, its motion) are the source's.
                const SENSOR_KEYS: [&str; 4] = ["sensor.", "temperature.", "board.", "outliers."];
                if let Some(key) = set
                    .keys()
                    .find(|k| !SENSOR_KEYS.iter().any(|p| k.starts_with(p)))
                {
                    return Err(format!(
                        "data.set: `{key}` is not a sensor key of the ground robot (expected a key under {})",
                        SENSOR_KEYS.map(|p| format!("`{p}`")).join(", ")
                    ));
                }
                let base = if set.is_empty() {
                    body.base
                } else {
                    let overrides: Vec<String> =
                        set.iter().map(|(k, v)| format!("{k}={v}")).collect();
                    raig_core::config::apply_overrides(&body.base, &overrides)
                        .map_err(|e| format!("data.set: {e}"))?
                };
                let mut signals = body.signals.clone();
                if let Some(noise) = odometry_noise_dps {
                    signals.odometry_noise_dps = *noise;
                }
                if let Some(counts) = encoder_counts_per_rev {
                    signals.encoder_counts_per_rev = *counts;
                }
                Ok(BodySimConfig {
                    base,
                    signals,
                    wander: raig_sim::body::DriveWanderSim {
                        sd_dps: *drive_wander_dps,
                        time_s: *drive_wander_time_s,
                    },
                    ..body
                })
            }),
        )
    }

    /// The single-axis simulator whose motion the recording's truth follows, when there is
    /// one (the `simulator` source; the ground robot's is its own).
    pub fn servo_sim_config(&self, base_dir: &Path) -> Result<Option<SimConfig>, String> {
        match self {
            Self::GroundRobot { .. } => Ok(None),
            _ => self.sim_config(base_dir),
        }
    }

    /// Produce the recording (simulate or read).
    pub fn load(&self, base_dir: &Path) -> Result<Recording, String> {
        if let Some(body) = self.body_config() {
            let sim = raig_sim::body::simulate_body(&body?).map_err(|e| format!("data: {e}"))?;
            return sim.yaw_recording().map_err(|e| format!("data: {e}"));
        }
        match (self.sim_config(base_dir)?, self) {
            (Some(sim), _) => raig_sim::simulate(sim).map_err(|e| format!("data: {e}")),
            (
                None,
                Self::Recording {
                    path,
                    time,
                    gyros,
                    scale,
                    truth_rate,
                    truth_heading,
                    inputs,
                },
            ) => {
                let selection = ColumnSelection {
                    time: time.clone(),
                    gyros: gyros.clone(),
                    scale: *scale,
                    truth_rate: truth_rate.clone(),
                    truth_heading: Some(truth_heading.clone()),
                    inputs: inputs.clone(),
                };
                raig_io::read_recording(&base_dir.join(path), &selection)
                    .map(|(r, _)| r)
                    .map_err(|e| format!("data: {e}"))
            }
            _ => unreachable!("a simulator source has a sim config"),
        }
    }
}

/// How runs are drawn.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProtocolSpec {
    /// Integration period of each run (`10min`, `1h`).
    pub period: Seconds,
    /// Runs per gyro count.
    pub runs: usize,
    /// The gyro counts to sweep.
    pub n: Vec<usize>,
    /// Calibration segment just before each run.
    #[serde(default = "default_calibration")]
    pub calibration: Seconds,
    /// Seed of the run draws.
    #[serde(default)]
    pub seed: u64,
    /// How logged rates relate to motion: `interval-mean` (the simulator, integrating
    /// loggers) or `instantaneous`.
    #[serde(default = "default_sampling")]
    pub sampling: RateSampling,
    /// Where runs start: `random` or `sequential`.
    #[serde(default)]
    pub segments: SegmentChoice,
    /// Which gyros a run uses: `random` or `first`.
    #[serde(default)]
    pub gyro_subsets: SubsetChoice,
    /// Run even when the memory estimate exceeds the 8 GB cap (the CLI's `--allow-large`).
    #[serde(default)]
    pub allow_large: bool,
}

fn default_calibration() -> Seconds {
    Seconds(30.0)
}
fn default_sampling() -> RateSampling {
    RateSampling::IntervalMean
}

/// A motion model to learn before the runs, from the truth of a separate recording.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LearnSpec {
    /// File name of the model in the output folder; a filter's `motion.path` naming it uses it.
    pub output: String,
    /// The training data (needs a truth rate).
    pub data: DataSource,
    /// Histogram bin width, deg/s.
    #[serde(default = "default_bin")]
    pub bin_dps: f64,
    /// Regularising Gaussian kernel, deg/s.
    #[serde(default = "default_kernel")]
    pub kernel_dps: f64,
    /// Give transitions to an exactly zero rate their own component (raig's model, default);
    /// `false`: the kernel-regularised histogram alone, as the paper describes its model.
    #[serde(default = "default_exact_zero")]
    pub exact_zero: bool,
}

fn default_exact_zero() -> bool {
    true
}
fn default_bin() -> f64 {
    1.0
}
fn default_kernel() -> f64 {
    2.0
}

/// A filter to tune before the runs on a separate recording, as `raig tune` does
/// ([`crate::tune`]): the tuned config is written to the output folder, and a filter entry whose
/// `tuned` names it runs it.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TuneEntry {
    /// File name of the tuned filter config (TOML) in the output folder; its report goes beside
    /// it as `<name without .toml>.report.json`.
    pub output: String,
    /// The tuning data (truth is needed only for `objective = "heading"`); `n_gyros` of a
    /// simulator source sets how many gyros it is tuned on.
    pub data: DataSource,
    /// The tuning spec, the table `raig tune --spec` reads (`filter`, `objective`,
    /// `calibration`, `segment`, `warmup`, `max_iterations`, `parameters`); empty: the RAIG
    /// filter's four parameters against the likelihood.
    #[serde(default)]
    pub spec: toml::Table,
}

/// One compared filter as written in the file: a full config, or the output of a `[[tune]]`.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FilterEntry {
    /// Label in tables and figures.
    pub label: String,
    /// The full filter config (`type = "hmm"` and its models).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub config: Option<toml::Value>,
    /// The `output` of a `[[tune]]`: the filter it tunes, with the tuned values.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tuned: Option<String>,
}

/// A claim to check against the summary.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Claim {
    /// `filter`'s error at least `at_least` (a fraction) below `against`'s at every n >= `n_min`.
    Reduction {
        /// What the paper says.
        paper: String,
        /// The filter.
        filter: String,
        /// The reference filter.
        against: String,
        /// Smallest n the claim covers.
        #[serde(default = "one")]
        n_min: usize,
        /// Required reduction, fraction.
        at_least: f64,
    },
    /// `filter`'s error within `tolerance` (fraction) of `against`'s at every n >= `n_min`.
    Within {
        /// What the paper says.
        paper: String,
        /// The filter.
        filter: String,
        /// The reference filter.
        against: String,
        /// Smallest n the claim covers.
        #[serde(default = "one")]
        n_min: usize,
        /// Allowed relative difference.
        tolerance: f64,
    },
    /// `filter` improves by at most `max_improvement` (fraction) from `from_n` to `to_n`.
    Flattening {
        /// What the paper says.
        paper: String,
        /// The filter.
        filter: String,
        /// From this n...
        from_n: usize,
        /// ...to this n.
        to_n: usize,
        /// Largest improvement that still counts as flat.
        max_improvement: f64,
    },
}

impl Claim {
    /// The filter labels the claim compares (one for a flattening, two otherwise).
    pub fn filters(&self) -> Vec<&str> {
        match self {
            Self::Reduction {
                filter, against, ..
            }
            | Self::Within {
                filter, against, ..
            } => vec![filter, against],
            Self::Flattening { filter, .. } => vec![filter],
        }
    }
}

fn one() -> usize {
    1
}

/// Overrides applied by `--quick`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QuickSpec {
    /// Recording length.
    #[serde(default)]
    pub duration: Option<Seconds>,
    /// Integration period.
    #[serde(default)]
    pub period: Option<Seconds>,
    /// Runs per n.
    #[serde(default)]
    pub runs: Option<usize>,
    /// Gyro counts.
    #[serde(default)]
    pub n: Option<Vec<usize>>,
    /// Training-data length of every `[[learn]]` and `[[tune]]`.
    #[serde(default)]
    pub learn_duration: Option<Seconds>,
    /// The `[sweep]`'s x values.
    #[serde(default)]
    pub sweep_x: Option<Vec<f64>>,
    /// The `[sweep]`'s series values.
    #[serde(default)]
    pub sweep_series: Option<Vec<f64>>,
}

/// An experiment file.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExperimentFile {
    /// Short name (file names, report headings).
    pub name: String,
    /// One line saying what is compared.
    #[serde(default)]
    pub title: String,
    /// The data.
    pub data: DataSource,
    /// The protocol.
    pub protocol: ProtocolSpec,
    /// Motion models learned first.
    #[serde(default)]
    pub learn: Vec<LearnSpec>,
    /// Filters tuned first, on separate data.
    #[serde(default)]
    pub tune: Vec<TuneEntry>,
    /// The filters.
    pub filters: Vec<FilterEntry>,
    /// Label of the filter reductions are reported against; default the first.
    #[serde(default)]
    pub baseline: Option<String>,
    /// Claims to check.
    #[serde(default)]
    pub claims: Vec<Claim>,
    /// `--quick` overrides.
    #[serde(default)]
    pub quick: Option<QuickSpec>,
    /// A sweep of simulator keys: the whole experiment runs once per point.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sweep: Option<SweepSpec>,
}

/// A sensitivity sweep: every point sets simulator keys in every simulator source of the file
/// (`data`, `learn.data`, `tune.data`: the same testbed throughout) and runs the experiment;
/// the report gives each filter's reduction against the baseline, with its 95% interval over
/// paired runs, per point and n.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepSpec {
    /// The figure's x axis.
    pub x: SweepAxis,
    /// A second swept quantity, one line per value (optional).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub series: Option<SweepAxis>,
    /// Reference reductions to draw (the paper's figure), as fractions.
    #[serde(default)]
    pub marks: Vec<SweepMark>,
}

/// One swept quantity: each value is set on every key listed (`keys = ["motion.dwell_min_s",
/// "motion.dwell_max_s"]` makes a stop of exactly that length).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepAxis {
    /// Axis or legend label, with unit.
    pub label: String,
    /// Simulator keys (dotted paths), all set to each value.
    pub keys: Vec<String>,
    /// The values, in order.
    pub values: Vec<f64>,
}

/// A reference reduction drawn across the sweep figure.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepMark {
    /// Legend text (`paper, Fig. 8: 45%`).
    pub label: String,
    /// The reduction, a fraction.
    pub reduction: f64,
}
