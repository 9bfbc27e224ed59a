//! Array descriptions: one TOML file for a physical array of IMUs (per IMU its gyro columns,
//! their scale into deg/s, its mounting in the body frame, an optional position and an enable
//! flag), validated on load with errors naming the IMU and key, and the reading of any body
//! axis from it: each IMU's readings rotated into the body frame, one column per IMU, so the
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

use std::collections::{BTreeMap, HashMap};
use std::fmt::Write as _;
use std::path::Path;

use raig_core::attitude::{Axis, Rotation};
use raig_core::config::{Validate, from_toml_str, require_positive};
use raig_core::{ConfigError, Metadata, Recording};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::csv_io::{ColumnSelection, CsvError, ReadReport, read_csv_scaled};
use crate::csv_stream::{CsvFrames, Prefetched, StreamFrame};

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

fn default_time() -> String {
    crate::csv_io::DEFAULT_TIME_COLUMN.into()
}

fn yes() -> bool {
    true
}

/// Columns per axis (each optional).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisColumns {
    /// The x column.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub x: Option<String>,
    /// The y column.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub y: Option<String>,
    /// The z column.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub z: Option<String>,
}

impl AxisColumns {
    /// The column of `axis`.
    pub fn get(&self, axis: Axis) -> Option<&str> {
        match axis {
            Axis::X => self.x.as_deref(),
            Axis::Y => self.y.as_deref(),
            Axis::Z => self.z.as_deref(),
        }
    }
}

/// One IMU of an array file (`[[imu]]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImuFile {
    /// Its name, unique in the array (names its gyro in every report).
    pub name: String,
    /// Its gyro columns in its own frame (any of x, y, z).
    pub gyro: AxisColumns,
    /// File units -> deg/s for this IMU (default: the array's `scale`, else 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scale: Option<f64>,
    /// Mounting as a signed axis map, body x, y, z in turn: `"-y,-x,-z"`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub axes: Option<String>,
    /// Mounting as Z-Y-X roll, pitch, yaw of the IMU in the body frame, deg.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rpy_deg: Option<[f64; 3]>,
    /// Mounting as a unit quaternion `[w, x, y, z]` (sensor -> body).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub quaternion: Option<[f64; 4]>,
    /// Mounting as `R_body_from_sensor`, rows = body axes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub matrix: Option<[[f64; 3]; 3]>,
    /// Position of the IMU in the body frame, m (kept for lever-arm work; unused by the
    /// filters, which assume one rigid body's rate everywhere).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub position_m: Option<[f64; 3]>,
    /// Whether the IMU is used (default true).
    #[serde(default = "yes")]
    pub enabled: bool,
}

/// An array file: the TOML form of an [`ArrayDescription`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArrayFile {
    /// A name for the array.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// The time column, s.
    #[serde(default = "default_time")]
    pub time: String,
    /// File units -> deg/s for every IMU without its own `scale`, and for the truth rate
    /// (default 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scale: Option<f64>,
    /// Ground-truth body rates per axis (file units, scaled by `scale`).
    #[serde(default)]
    pub truth_rate: AxisColumns,
    /// Ground-truth heading (yaw), deg.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub truth_heading: Option<String>,
    /// The IMUs.
    pub imu: Vec<ImuFile>,
}

impl ImuFile {
    fn key(&self, index: usize, field: &str) -> String {
        if self.name.trim().is_empty() {
            format!("imu[{index}].{field}")
        } else {
            format!("imu `{}`.{field}", self.name)
        }
    }

    /// The mounting, from whichever form is given (identity when none is).
    fn mounting(&self, index: usize) -> Result<Rotation, ConfigError> {
        let given: Vec<&str> = [
            ("axes", self.axes.is_some()),
            ("rpy_deg", self.rpy_deg.is_some()),
            ("quaternion", self.quaternion.is_some()),
            ("matrix", self.matrix.is_some()),
        ]
        .into_iter()
        .filter_map(|(k, present)| present.then_some(k))
        .collect();
        if given.len() > 1 {
            return Err(ConfigError::invalid(
                self.key(index, given[1]),
                "one mounting form per IMU (axes, rpy_deg, quaternion or matrix)",
                format!("both `{}` and `{}`", given[0], given[1]),
            ));
        }
        if let Some(axes) = &self.axes {
            Rotation::from_axis_map(axes, &self.key(index, "axes"))
        } else if let Some(rpy) = self.rpy_deg {
            Rotation::from_rpy_deg(rpy, &self.key(index, "rpy_deg"))
        } else if let Some(q) = self.quaternion {
            Rotation::from_quaternion(q, &self.key(index, "quaternion"))
        } else if let Some(m) = self.matrix {
            Rotation::from_matrix(m, &self.key(index, "matrix"))
        } else {
            Ok(Rotation::IDENTITY)
        }
    }
}

impl Validate for ArrayFile {
    fn validate(&self) -> Result<(), ConfigError> {
        self.build().map(|_| ())
    }
}

/// The largest scale an array file accepts, deg/s per file unit: a larger one is a unit
/// mistake (a reading of one count would exceed any gyro's range).
pub const MAX_ARRAY_SCALE: f64 = 1e6;

/// A scale: positive, finite and at most [`MAX_ARRAY_SCALE`].
fn require_scale(key: &str, scale: f64) -> Result<(), ConfigError> {
    require_positive(key, scale, "deg/s per file unit")?;
    if scale > MAX_ARRAY_SCALE {
        return Err(ConfigError::invalid(
            key,
            format!("a scale of at most {MAX_ARRAY_SCALE:e} deg/s per file unit (check the units)"),
            scale,
        ));
    }
    Ok(())
}

impl ArrayFile {
    /// The runtime description, every value checked (keys name the IMU).
    pub fn build(&self) -> Result<ArrayDescription, ConfigError> {
        if self.time.trim().is_empty() {
            return Err(ConfigError::invalid("time", "a column name", "\"\""));
        }
        if let Some(name) = &self.name
            && name.trim().is_empty()
        {
            return Err(ConfigError::invalid(
                "name",
                "a name, or no `name` key",
                "\"\"",
            ));
        }
        let default_scale = self.scale.unwrap_or(1.0);
        require_scale("scale", default_scale)?;
        if self.imu.is_empty() {
            return Err(ConfigError::invalid(
                "imu",
                "at least one [[imu]] table",
                "none",
            ));
        }
        // Who claims each column: two claims of one column are a mistake in the file.
        let mut owners: HashMap<String, String> = HashMap::new();
        let mut claim = |column: &str, key: String| -> Result<(), ConfigError> {
            if column.trim().is_empty() {
                return Err(ConfigError::invalid(key, "a column name", "\"\""));
            }
            match owners.get(column) {
                Some(first) => Err(ConfigError::invalid(
                    key,
                    "a column no other key claims",
                    format!("`{column}`, which `{first}` already names"),
                )),
                None => {
                    owners.insert(column.to_string(), key);
                    Ok(())
                }
            }
        };
        claim(&self.time, "time".into())?;
        for axis in Axis::ALL {
            if let Some(c) = self.truth_rate.get(axis) {
                claim(c, format!("truth_rate.{axis}"))?;
            }
        }
        if let Some(c) = &self.truth_heading {
            claim(c, "truth_heading".into())?;
        }
        let mut names: BTreeMap<&str, usize> = BTreeMap::new();
        let mut imus = Vec::with_capacity(self.imu.len());
        for (index, imu) in self.imu.iter().enumerate() {
            if imu.name.trim().is_empty() {
                return Err(ConfigError::invalid(
                    format!("imu[{index}].name"),
                    "a name",
                    "\"\"",
                ));
            }
            if let Some(first) = names.insert(&imu.name, index) {
                return Err(ConfigError::invalid(
                    format!("imu[{index}].name"),
                    "a name no other IMU has",
                    format!("`{}`, the name of imu[{first}] too", imu.name),
                ));
            }
            let scale = imu.scale.unwrap_or(default_scale);
            require_scale(&imu.key(index, "scale"), scale)?;
            let mut columns: [Option<String>; 3] = Default::default();
            for axis in Axis::ALL {
                if let Some(c) = imu.gyro.get(axis) {
                    claim(c, imu.key(index, &format!("gyro.{axis}")))?;
                    columns[axis.index()] = Some(c.to_string());
                }
            }
            if columns.iter().all(Option::is_none) {
                return Err(ConfigError::invalid(
                    imu.key(index, "gyro"),
                    "at least one gyro column, e.g. gyro = { z = \"g0\" }",
                    "none",
                ));
            }
            let mounting = imu.mounting(index)?;
            if let Some(p) = imu.position_m
                && let Some(v) = p.iter().find(|v| !v.is_finite())
            {
                return Err(ConfigError::invalid(
                    imu.key(index, "position_m"),
                    "three finite coordinates in m",
                    v,
                ));
            }
            imus.push(Imu {
                name: imu.name.clone(),
                columns,
                scale_to_dps: scale,
                mounting,
                position_m: imu.position_m,
                enabled: imu.enabled,
            });
        }
        if imus.iter().all(|i| !i.enabled) {
            return Err(ConfigError::invalid(
                "imu",
                "at least one IMU with enabled = true",
                "every IMU disabled",
            ));
        }
        Ok(ArrayDescription {
            name: self.name.clone(),
            time: self.time.clone(),
            truth_scale: default_scale,
            truth_rate: Axis::ALL.map(|a| self.truth_rate.get(a).map(str::to_string)),
            truth_heading: self.truth_heading.clone(),
            imus,
        })
    }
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
    /// `R_body_from_sensor`.
    pub mounting: Rotation,
    /// Position in the body frame, m.
    pub position_m: Option<[f64; 3]>,
    /// Whether it is used.
    pub enabled: bool,
}

/// A checked array description.
#[derive(Clone, Debug, PartialEq)]
pub struct ArrayDescription {
    /// The array's name.
    pub name: Option<String>,
    /// The time column.
    pub time: String,
    /// File units -> deg/s of the truth rate.
    pub truth_scale: f64,
    /// Truth body-rate columns, x, y, z.
    pub truth_rate: [Option<String>; 3],
    /// Truth heading column, deg.
    pub truth_heading: Option<String>,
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
        let mut indices = Vec::with_capacity(plan.needed.len());
        for (column, _, key) in &plan.needed {
            let index = raw
                .gyro_names()
                .iter()
                .position(|g| g == column)
                .ok_or_else(|| ArrayError::UnknownColumn {
                    array: origin_array.into(),
                    key: key.clone(),
                    column: column.clone(),
                    input: input.clone(),
                    header: raw.gyro_names().join(", "),
                })?;
            indices.push(index);
        }
        // The columns in the plan's order, each scaled as the CSV reader scales it.
        let names = plan.needed.iter().map(|(c, _, _)| c.clone()).collect();
        let recording_error = |source| ArrayError::Recording {
            path: input.clone(),
            source,
        };
        let mut ordered = Recording::with_capacity(names, raw.metadata().clone(), raw.len())
            .map_err(recording_error)?;
        let mut row = vec![0.0; indices.len()];
        for frame in raw.frames() {
            for (v, (&i, &scale)) in row.iter_mut().zip(indices.iter().zip(&plan.scales)) {
                *v = frame.rates_dps[i] * scale;
            }
            ordered
                .push_frame(
                    frame.time_s,
                    &row,
                    frame.truth_rate_dps,
                    frame.truth_heading_deg,
                )
                .map_err(recording_error)?;
        }
        combine_axes(plan, &ordered, &input)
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
        let out = combine_axes(plan, &raw, &input)?;
        Ok((out, report))
    }
}

/// The body-axis recordings of `raw`, whose gyros are `plan`'s columns in its order.
fn combine_axes(
    plan: ReadPlan,
    raw: &Recording,
    input: &str,
) -> Result<Vec<Recording>, ArrayError> {
    let origin_array = plan.origin_array.clone();
    let input = input.to_string();
    let axes = plan.into_axes();
    let mut out = Vec::with_capacity(axes.len());
    let n_raw = raw.n_gyros();
    for AxisRead {
        axis,
        slots: per_imu,
        truth,
        names,
    } in axes
    {
        let mut metadata: Metadata = raw.metadata().clone();
        metadata.extra.insert("array".into(), origin_array.clone());
        metadata
            .extra
            .insert("body_axis".into(), axis.name().to_string());
        let mut recording =
            Recording::with_capacity(names, metadata, raw.len()).map_err(|source| {
                ArrayError::Recording {
                    path: input.clone(),
                    source,
                }
            })?;
        let mut rates = vec![0.0; per_imu.len()];
        let heading = (axis == Axis::Z).then(|| raw.truth_heading_deg()).flatten();
        for (k, frame) in raw.rates_dps().chunks_exact(n_raw).enumerate() {
            for (rate, terms) in rates.iter_mut().zip(&per_imu) {
                *rate = combine(frame, terms);
            }
            recording
                .push_frame(
                    raw.time_s()[k],
                    &rates,
                    truth.map(|s| frame[s]),
                    heading.map(|h| h[k]),
                )
                .map_err(|source| ArrayError::Recording {
                    path: input.clone(),
                    source,
                })?;
        }
        out.push(recording);
    }
    Ok(out)
}

/// One IMU's body-axis reading: `coef * value` for one term (exact for +-1), the sum in
/// sensor-axis order for more.
fn combine(frame: &[f64], terms: &[(usize, f64)]) -> f64 {
    match terms {
        [(slot, coef)] => coef * frame[*slot],
        _ => terms.iter().map(|&(slot, coef)| coef * frame[slot]).sum(),
    }
}

/// The columns a read of body axes needs and how each axis is made of them.
struct ReadPlan {
    plans: Vec<BodyAxisPlan>,
    /// (column, scale, the key that names it), in read order.
    needed: Vec<(String, f64, String)>,
    selection: ColumnSelection,
    scales: Vec<f64>,
    /// Per axis, per contributing IMU: (slot in `needed`, coefficient).
    axis_slots: Vec<Vec<Vec<(usize, f64)>>>,
    /// Per axis, the slot of its truth rate.
    truth_slots: Vec<Option<usize>>,
    /// Per axis, its gyros' (IMUs') names.
    names: Vec<Vec<String>>,
    origin_array: String,
}

/// One body axis of a [`ReadPlan`]: what its readings are made of.
struct AxisRead {
    axis: Axis,
    /// Per contributing IMU: (slot in the read columns, coefficient).
    slots: Vec<Vec<(usize, f64)>>,
    /// The slot of its truth rate.
    truth: Option<usize>,
    /// Its gyros' (IMUs') names.
    names: Vec<String>,
}

impl ReadPlan {
    /// The plan's axes, each with its slots, truth and names.
    fn into_axes(self) -> Vec<AxisRead> {
        self.plans
            .iter()
            .zip(self.axis_slots)
            .zip(self.truth_slots)
            .zip(self.names)
            .map(|(((p, slots), truth), names)| AxisRead {
                axis: p.axis,
                slots,
                truth,
                names,
            })
            .collect()
    }

    /// A reader's error, with a missing column named by the array key that names it.
    fn csv_error(&self, e: CsvError, input: &str) -> ArrayError {
        match e {
            CsvError::NoMatch {
                pattern, header, ..
            } => match self
                .needed
                .iter()
                .find(|(c, _, _)| glob::Pattern::escape(c) == pattern)
            {
                Some((column, _, key)) => ArrayError::UnknownColumn {
                    array: self.origin_array.clone(),
                    key: key.clone(),
                    column: column.clone(),
                    input: input.into(),
                    header,
                },
                None => ArrayError::Csv(CsvError::NoMatch {
                    path: input.into(),
                    pattern,
                    header,
                }),
            },
            other => ArrayError::Csv(other),
        }
    }
}

/// Body axes of an array, frame by frame from a CSV stream ([`CsvFrames`]): each frame's IMU
/// readings rotated as [`ArrayDescription::read_body_axes`] rotates them, bit for bit.
pub struct BodyAxisFrames<R: std::io::Read> {
    frames: Frames<R>,
    axes: Vec<AxisStream>,
    /// The last frame's line, time and truth heading.
    current: (u64, f64, Option<f64>),
}

/// The CSV frames of a [`BodyAxisFrames`]: read on demand, or ahead on their own thread.
enum Frames<R: std::io::Read> {
    Direct(Box<CsvFrames<R>>),
    Ahead(Box<Prefetched>),
}

/// One axis of a [`BodyAxisFrames`].
struct AxisStream {
    axis: Axis,
    slots: Vec<Vec<(usize, f64)>>,
    truth: Option<usize>,
    names: Vec<String>,
    rates: Vec<f64>,
    truth_rate: Option<f64>,
}

impl ArrayDescription {
    /// Stream body axis `axis` of the CSV text `reader` yields (named `input` in errors).
    pub fn stream_body_axis<R: std::io::Read>(
        &self,
        reader: R,
        input: &str,
        axis: Axis,
        origin_array: &str,
    ) -> Result<BodyAxisFrames<R>, ArrayError> {
        self.stream_body_axes(reader, input, &[axis], origin_array)
    }

    /// Stream body axes `axes` of the CSV text `reader` yields, every axis from one read.
    pub fn stream_body_axes<R: std::io::Read>(
        &self,
        reader: R,
        input: &str,
        axes: &[Axis],
        origin_array: &str,
    ) -> Result<BodyAxisFrames<R>, ArrayError> {
        let plan = self.read_plan(axes, origin_array)?;
        let frames = CsvFrames::new(reader, input, &plan.selection, Some(&plan.scales))
            .map_err(|e| plan.csv_error(e, input))?;
        let axes = plan
            .into_axes()
            .into_iter()
            .map(|a| AxisStream {
                axis: a.axis,
                rates: vec![0.0; a.slots.len()],
                slots: a.slots,
                truth: a.truth,
                names: a.names,
                truth_rate: None,
            })
            .collect();
        Ok(BodyAxisFrames {
            frames: Frames::Direct(Box::new(frames)),
            axes,
            current: (0, 0.0, None),
        })
    }
}

impl<R: std::io::Read> BodyAxisFrames<R> {
    /// The first axis's gyros (the contributing IMUs' names).
    pub fn gyro_names(&self) -> &[String] {
        &self.axes[0].names
    }

    /// The streamed axes, in order.
    pub fn axes(&self) -> Vec<Axis> {
        self.axes.iter().map(|a| a.axis).collect()
    }

    /// Axis `index`'s gyros.
    pub fn axis_gyro_names(&self, index: usize) -> &[String] {
        &self.axes[index].names
    }

    /// Read the next frame into every axis; `false` at the end.
    pub fn advance(&mut self) -> Result<bool, CsvError> {
        let frame = match &mut self.frames {
            Frames::Direct(frames) => frames.next_frame()?,
            Frames::Ahead(frames) => frames.next_frame()?,
        };
        let Some(frame) = frame else {
            return Ok(false);
        };
        for axis in &mut self.axes {
            for (rate, terms) in axis.rates.iter_mut().zip(&axis.slots) {
                *rate = combine(frame.rates_dps, terms);
            }
            axis.truth_rate = axis.truth.map(|s| frame.rates_dps[s]);
        }
        self.current = (frame.line, frame.time_s, frame.truth_heading_deg);
        Ok(true)
    }

    /// Axis `index` of the frame [`BodyAxisFrames::advance`] read last (the truth heading
    /// goes with body z alone).
    pub fn axis_frame(&self, index: usize) -> StreamFrame<'_> {
        let axis = &self.axes[index];
        let (line, time_s, heading) = self.current;
        StreamFrame {
            line,
            time_s,
            rates_dps: &axis.rates,
            truth_rate_dps: axis.truth_rate,
            truth_heading_deg: if axis.axis == Axis::Z { heading } else { None },
        }
    }

    /// The next frame of the first axis, `None` at the end.
    pub fn next_frame(&mut self) -> Result<Option<StreamFrame<'_>>, CsvError> {
        Ok(if self.advance()? {
            Some(self.axis_frame(0))
        } else {
            None
        })
    }

    /// The same frames, the CSV read a batch ahead on its own thread (see [`Prefetched`]): for
    /// files, not for a live pipe.
    pub fn read_ahead(self) -> Self
    where
        R: Send + 'static,
    {
        let frames = match self.frames {
            Frames::Direct(frames) => Frames::Ahead(Box::new(Prefetched::new(*frames))),
            ahead => ahead,
        };
        Self { frames, ..self }
    }
}
