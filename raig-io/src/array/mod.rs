//! Array descriptions: one TOML file for a physical array of IMUs (per IMU its gyro columns,
//! their scale into deg/s, its mounting in the body frame, an optional position and an enable
//! flag, and optionally its accelerometer columns and their scale into m/s^2), validated on
//! load with errors naming the IMU and key, the reading of its accelerometers (`accel.rs`), and
//! the reading of any body axis from it: each IMU's readings rotated into the body frame, one column per IMU, so the
//! single-axis filters run on a body axis unchanged.
//!
//! ```toml
//! name = "MIMU4444"
//! time = "t_s"           # the time column, s (default t_s)
//! scale = 0.06097561     # file units -> deg/s for every IMU (16.4 counts per deg/s)
//!
//! [[imu]]
//! name = "imu0"
//! gyro = { x = "imu0_gx", y = "imu0_gy", z = "imu0_gz" }
//! axes = "x,y,z"         # or rpy_deg = [r, p, y], quaternion = [w, x, y, z], matrix = [[..], ..]
//! accel = { x = "imu0_ax", y = "imu0_ay", z = "imu0_az" }   # optional, mounted as the gyro
//! accel_scale = 0.0047884033203125                         # file units -> m/s^2 (9.80665 / 2048)
//!
//! [[imu]]
//! name = "imu1"
//! gyro = { x = "imu1_gx", y = "imu1_gy", z = "imu1_gz" }
//! axes = "-y,-x,-z"      # on the underside: body x = -y, body y = -x, body z = -z
//! ```
//!
//! The mounting conventions are [`raig_core::attitude`]'s (`R_body_from_sensor`, rows = body
//! axes). An IMU contributes to a body axis when it has every sensor column that axis's row
//! of its mounting needs (a z-only gyro turned about z serves body z alone); the others are
//! listed by [`BodyAxisPlan::absent`] and reported, never dropped silently.

use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::Path;

use raig_core::attitude::{Axis, Rotation};
use raig_core::config::from_toml_str;
use raig_core::{ConfigError, Recording};
use thiserror::Error;

use crate::csv_io::{ColumnSelection, CsvError, ReadReport, read_csv_scaled};

mod accel;
mod file;
mod force;
mod read;

pub use accel::{STANDARD_GRAVITY_MPS2, SpecificForce};
pub use file::{ArrayFile, AxisColumns, BagStamps, ImuFile, MAX_ARRAY_SCALE, topic_column};
pub use read::BodyAxisFrames;
use read::{ReadPlan, combine_axes};

/// Why an array file or its recording cannot be used.
#[derive(Debug, Error)]
pub enum ArrayError {
    /// The array file cannot be read.
    #[error("{path}: {source}")]
    Io {
        /// The array file.
        path: String,
        /// What the system said.
        source: std::io::Error,
    },
    /// The array file is not a valid description (names the IMU and key).
    #[error("{path}: {source}")]
    Config {
        /// The array file.
        path: String,
        /// The key at fault.
        source: ConfigError,
    },
    /// A column the array file names is not in the recording.
    #[error(
        "{array}: `{key}` names column `{column}`, which {input} does not have; its columns: {header}"
    )]
    UnknownColumn {
        /// The array file.
        array: String,
        /// The key that names the column (`imu `imu3`.gyro.x`).
        key: String,
        /// The column.
        column: String,
        /// The recording.
        input: String,
        /// The recording's columns.
        header: String,
    },
    /// No enabled IMU declares an accelerometer.
    #[error(
        "{array}: no enabled IMU declares an accelerometer (accel = {{ x = \"...\", y = \"...\", z = \"...\" }} and accel_scale in its [[imu]])"
    )]
    NoAccelerometer {
        /// The array file.
        array: String,
    },
    /// No IMU can give this body axis.
    #[error("{array}: no enabled IMU gives body axis {axis}: {why}")]
    NoSource {
        /// The array file.
        array: String,
        /// The axis.
        axis: Axis,
        /// Which IMU lacks what.
        why: String,
    },
    /// The recording cannot be read.
    #[error(transparent)]
    Csv(#[from] CsvError),
    /// The rotated readings do not form a recording (a non-finite value).
    #[error("{path}: {source}")]
    Recording {
        /// The recording.
        path: String,
        /// What is wrong.
        source: raig_core::RecordingError,
    },
}

/// One IMU of an [`ArrayDescription`].
#[derive(Clone, Debug, PartialEq)]
pub struct Imu {
    /// Its name.
    pub name: String,
    /// Its gyro columns, x, y, z of its own frame.
    pub columns: [Option<String>; 3],
    /// File units -> deg/s.
    pub scale_to_dps: f64,
    /// Its accelerometer, if the file declares one (mounted as the gyro).
    pub accel: Option<Accelerometer>,
    /// `R_body_from_sensor`.
    pub mounting: Rotation,
    /// Position in the body frame, m.
    pub position_m: Option<[f64; 3]>,
    /// Whether it is used.
    pub enabled: bool,
    /// The ROS 2 topic of its messages, for an IMU read from a bag (its columns are then
    /// [`topic_column`]'s names of the message's fields).
    pub topic: Option<String>,
}

/// An IMU's accelerometer: its x, y and z columns in the IMU's frame and their scale.
#[derive(Clone, Debug, PartialEq)]
pub struct Accelerometer {
    /// The x, y and z columns.
    pub columns: [String; 3],
    /// File units -> m/s^2.
    pub scale_to_mps2: f64,
}

/// A checked array description.
#[derive(Clone, Debug, PartialEq)]
pub struct ArrayDescription {
    /// The array's name.
    pub name: Option<String>,
    /// The time column.
    pub time: String,
    /// How the gyros' logged values relate to the motion, where the file says.
    pub sampling: Option<raig_core::RateSampling>,
    /// Which time stamps a bag's message (IMUs read from topics).
    pub stamps: BagStamps,
    /// File units -> deg/s of the truth rate.
    pub truth_scale: f64,
    /// Truth body-rate columns, x, y, z.
    pub truth_rate: [Option<String>; 3],
    /// Truth heading column, deg.
    pub truth_heading: Option<String>,
    /// Input columns (names or globs): signals other than the IMUs' (a motors-on flag, wheel
    /// odometry), read as plain numbers and carried by every body axis to the models.
    pub inputs: Vec<String>,
    /// The IMUs, in file order.
    pub imus: Vec<Imu>,
}

/// One IMU's share of a body axis: the reading is `sum coef * column` over `terms`.
#[derive(Clone, Debug, PartialEq)]
pub struct AxisTerm {
    /// Index of the IMU in the description.
    pub imu: usize,
    /// (sensor axis, coefficient) for each non-zero entry of the mounting's row.
    pub terms: Vec<(Axis, f64)>,
}

/// How a body axis is made: the IMUs that give it and those that cannot.
#[derive(Clone, Debug, PartialEq)]
pub struct BodyAxisPlan {
    /// The body axis.
    pub axis: Axis,
    /// The contributing IMUs, in file order.
    pub sources: Vec<AxisTerm>,
    /// IMUs that do not contribute, with why.
    pub absent: Vec<(usize, String)>,
}

impl ArrayDescription {
    /// Load and check an array file.
    pub fn load(path: &Path) -> Result<ArrayDescription, ArrayError> {
        let origin = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ArrayError::Io {
            path: origin.clone(),
            source,
        })?;
        Self::from_toml(&text, &origin)
    }

    /// Parse and check the text of an array file; `origin` names it in errors.
    pub fn from_toml(text: &str, origin: &str) -> Result<ArrayDescription, ArrayError> {
        let config = |source| ArrayError::Config {
            path: origin.into(),
            source,
        };
        let file: ArrayFile = from_toml_str(text, origin).map_err(config)?;
        file.build().map_err(config)
    }

    /// How body axis `axis` is made.
    pub fn plan(&self, axis: Axis) -> BodyAxisPlan {
        let mut sources = Vec::new();
        let mut absent = Vec::new();
        for (index, imu) in self.imus.iter().enumerate() {
            if !imu.enabled {
                absent.push((index, "disabled (enabled = false)".to_string()));
                continue;
            }
            let row = imu.mounting.row(axis);
            let terms: Vec<(Axis, f64)> = Axis::ALL
                .into_iter()
                .filter(|a| row[a.index()] != 0.0)
                .map(|a| (a, row[a.index()]))
                .collect();
            let missing: Vec<&str> = terms
                .iter()
                .filter(|(a, _)| imu.columns[a.index()].is_none())
                .map(|(a, _)| a.name())
                .collect();
            if missing.is_empty() {
                sources.push(AxisTerm { imu: index, terms });
            } else {
                absent.push((
                    index,
                    format!(
                        "body {axis} needs its {} column{}, which `gyro` does not give",
                        missing.join(", "),
                        if missing.len() > 1 { "s" } else { "" }
                    ),
                ));
            }
        }
        BodyAxisPlan {
            axis,
            sources,
            absent,
        }
    }

    /// A line per contributing IMU (`imu1: -1 * imu1_gy`) and per absent one, for `raig array
    /// check`.
    pub fn describe(&self, plan: &BodyAxisPlan) -> String {
        let mut out = String::new();
        let _ = writeln!(
            out,
            "body {}: {} IMU{}",
            plan.axis,
            plan.sources.len(),
            if plan.sources.len() == 1 { "" } else { "s" }
        );
        for source in &plan.sources {
            let imu = &self.imus[source.imu];
            let parts: Vec<String> = source
                .terms
                .iter()
                .map(|&(a, c)| {
                    let column = imu.columns[a.index()].as_deref().unwrap_or("?");
                    if c == 1.0 {
                        column.to_string()
                    } else if c == -1.0 {
                        format!("-{column}")
                    } else {
                        format!("{c:+.6} * {column}")
                    }
                })
                .collect();
            let _ = writeln!(
                out,
                "  {}: ({}) * {} deg/s per unit",
                imu.name,
                parts.join(" + "),
                imu.scale_to_dps
            );
        }
        for (index, why) in &plan.absent {
            let _ = writeln!(out, "  {}: not used, {why}", self.imus[*index].name);
        }
        out
    }

    /// What reading body axes `axes` takes: every column once (its scale and the key that
    /// names it), and per axis the columns and coefficients of each contributing IMU.
    fn read_plan(&self, axes: &[Axis], origin_array: &str) -> Result<ReadPlan, ArrayError> {
        let plans: Vec<BodyAxisPlan> = axes.iter().map(|&a| self.plan(a)).collect();
        for plan in &plans {
            if plan.sources.is_empty() {
                let why = plan
                    .absent
                    .iter()
                    .map(|(i, w)| format!("{} {w}", self.imus[*i].name))
                    .collect::<Vec<_>>()
                    .join("; ");
                return Err(ArrayError::NoSource {
                    array: origin_array.into(),
                    axis: plan.axis,
                    why,
                });
            }
        }
        let mut needed: Vec<(String, f64, String)> = Vec::new();
        let mut slot: HashMap<String, usize> = HashMap::new();
        let mut want = |column: &str, scale: f64, key: String| -> usize {
            *slot.entry(column.to_string()).or_insert_with(|| {
                needed.push((column.to_string(), scale, key));
                needed.len() - 1
            })
        };
        let mut axis_slots: Vec<Vec<Vec<(usize, f64)>>> = Vec::new();
        let mut truth_slots: Vec<Option<usize>> = Vec::new();
        for plan in &plans {
            let mut per_imu = Vec::new();
            for source in &plan.sources {
                let imu = &self.imus[source.imu];
                per_imu.push(
                    source
                        .terms
                        .iter()
                        .map(|&(a, c)| {
                            let column = imu.columns[a.index()].as_deref().unwrap_or_default();
                            let key = format!("imu `{}`.gyro.{a}", imu.name);
                            (want(column, imu.scale_to_dps, key), c)
                        })
                        .collect(),
                );
            }
            axis_slots.push(per_imu);
            truth_slots.push(
                self.truth_rate[plan.axis.index()]
                    .as_deref()
                    .map(|c| want(c, self.truth_scale, format!("truth_rate.{}", plan.axis))),
            );
        }
        let selection = ColumnSelection {
            time: self.time.clone(),
            gyros: needed
                .iter()
                .map(|(c, _, _)| glob::Pattern::escape(c))
                .collect(),
            scale: self.truth_scale,
            truth_rate: None,
            truth_heading: self.truth_heading.clone(),
            inputs: self.inputs.clone(),
        };
        let scales = needed.iter().map(|(_, s, _)| *s).collect();
        let names = plans
            .iter()
            .map(|p| {
                p.sources
                    .iter()
                    .map(|s| self.imus[s.imu].name.clone())
                    .collect()
            })
            .collect();
        Ok(ReadPlan {
            plans,
            needed,
            selection,
            scales,
            axis_slots,
            truth_slots,
            names,
            origin_array: origin_array.into(),
        })
    }

    /// Body axes `axes` of a recording already in memory whose gyros include every column the
    /// array names (by name, in any order; the truth-rate columns too), in file units (the
    /// array's scales apply), e.g. a simulated one or a numpy block: what
    /// [`ArrayDescription::read_body_axes`] makes of the same columns read from a file.
    pub fn body_axes_of(
        &self,
        raw: &Recording,
        axes: &[Axis],
        origin_array: &str,
    ) -> Result<Vec<Recording>, ArrayError> {
        let input = raw.metadata().source.clone();
        let plan = self.read_plan(axes, origin_array)?;
        let indices = read::column_indices(raw, &plan.needed, origin_array)?;
        // Each read slot is its raw column scaled as the CSV reader scales it.
        let columns: Vec<(usize, f64)> = indices.into_iter().zip(plan.scales.clone()).collect();
        combine_axes(plan, raw, &columns, &input)
    }

    /// Read body axes `axes` of the CSV recording at `path`: one recording per axis, whose
    /// gyros are the contributing IMUs (named by IMU) and whose readings are their rotated,
    /// scaled readings. The z recording carries the truth heading; each its own truth rate.
    pub fn read_body_axes(
        &self,
        path: &Path,
        axes: &[Axis],
        origin_array: &str,
    ) -> Result<(Vec<Recording>, ReadReport), ArrayError> {
        let input = path.display().to_string();
        let plan = self.read_plan(axes, origin_array)?;
        let (raw, report) = read_csv_scaled(path, &plan.selection, &plan.scales)
            .map_err(|e| plan.csv_error(e, &input))?;
        // The reader scaled the plan's columns, in its order.
        let columns: Vec<(usize, f64)> = (0..plan.needed.len()).map(|s| (s, 1.0)).collect();
        let out = combine_axes(plan, &raw, &columns, &input)?;
        Ok((out, report))
    }

    /// [`ArrayDescription::read_body_axes`] and [`ArrayDescription::read_specific_force`] in
    /// one read of the file: the body axes and the accelerometers' specific force, the same
    /// numbers as the two reads give.
    pub fn read_body_axes_with_force(
        &self,
        path: &Path,
        axes: &[Axis],
        origin_array: &str,
    ) -> Result<(Vec<Recording>, SpecificForce, ReadReport), ArrayError> {
        let input = path.display().to_string();
        let mut plan = self.read_plan(axes, origin_array)?;
        let (with_accel, accel_columns) = self.accel_plan(origin_array)?;
        let slots = plan.want_all(accel_columns);
        let (raw, report) = read_csv_scaled(path, &plan.selection, &plan.scales)
            .map_err(|e| plan.csv_error(e, &input))?;
        let width = raw.n_gyros();
        let force = accel::rotate(&with_accel, raw.time_s().to_vec(), |f, j| {
            raw.rates_dps()[f * width + slots[j]]
        });
        let columns: Vec<(usize, f64)> = (0..plan.needed.len()).map(|s| (s, 1.0)).collect();
        let out = combine_axes(plan, &raw, &columns, &input)?;
        Ok((out, force, report))
    }
}
