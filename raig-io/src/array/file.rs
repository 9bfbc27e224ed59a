//! The array file as TOML holds it: per IMU its gyro columns, scale, its accelerometer columns
//! and scale, mounting, position and enable flag, validated on load (errors name the IMU and key), and what it becomes, an
//! [`ArrayDescription`].

use std::collections::{BTreeMap, HashMap};

use raig_core::ConfigError;
use raig_core::attitude::{Axis, Rotation};
use raig_core::config::{Validate, require_positive};
use serde::{Deserialize, Serialize};

use super::{Accelerometer, ArrayDescription, Imu};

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
    /// Whether no axis has a column.
    pub fn is_empty(&self) -> bool {
        self.x.is_none() && self.y.is_none() && self.z.is_none()
    }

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
    /// Its gyro columns in its own frame (any of x, y, z); none with `topic`.
    #[serde(default, skip_serializing_if = "AxisColumns::is_empty")]
    pub gyro: AxisColumns,
    /// In a ROS 2 bag (MCAP): the topic of its `sensor_msgs/msg/Imu` messages, instead of
    /// columns (`gyro`, `accel`, `scale` and `accel_scale` then come from the message: rad/s
    /// and m/s^2 in the IMU's own frame).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub topic: Option<String>,
    /// File units -> deg/s for this IMU (default: the array's `scale`, else 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scale: Option<f64>,
    /// Its accelerometer columns in its own frame (all of x, y and z, or none), mounted as its
    /// gyro is: specific force, read for gravity (the rests and the gravity measure).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub accel: Option<AxisColumns>,
    /// File units -> m/s^2 for this IMU's accelerometer (default: the array's `accel_scale`,
    /// else 1; 9.80665 for readings in g, 9.80665 / 2048 for the MIMU4444's counts).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub accel_scale: Option<f64>,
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

/// Which time of a bag's message stamps it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BagStamps {
    /// The message's `header.stamp`.
    #[default]
    Header,
    /// The MCAP message record's log time (when the recorder received it).
    LogTime,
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
    /// File units -> m/s^2 for every accelerometer without its own `accel_scale` (default 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub accel_scale: Option<f64>,
    /// How the gyros' logged values relate to the motion, a property of the logger:
    /// `instantaneous` (rates at their time stamps: trapezoid rule) or `interval-mean` (mean
    /// rates over the interval ending at their time stamp: rectangle sums). What `raig
    /// filter --array` integrates with unless `--sampling` is given; default instantaneous.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sampling: Option<raig_core::RateSampling>,
    /// With IMU topics (a ROS 2 bag): which time stamps a message's, `header` (its
    /// `header.stamp`, the sensor's time; default) or `log-time` (when the recorder logged it,
    /// for drivers that leave the header's stamp empty).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stamps: Option<BagStamps>,
    /// Ground-truth body rates per axis (file units, scaled by `scale`).
    #[serde(default, skip_serializing_if = "AxisColumns::is_empty")]
    pub truth_rate: AxisColumns,
    /// Ground-truth heading (yaw), deg.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub truth_heading: Option<String>,
    /// Input columns, names or globs (`inputs = ["motors_on", "odom_*"]`): signals other than
    /// the IMUs' (a motors-on flag, a commanded velocity, wheel odometry), read as plain
    /// numbers (no scale) and handed to the models every frame by name, on every body axis.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub inputs: Vec<String>,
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

    /// A position, when given, is three finite coordinates.
    fn check_position(&self, index: usize) -> Result<(), ConfigError> {
        if let Some(p) = self.position_m
            && let Some(v) = p.iter().find(|v| !v.is_finite())
        {
            return Err(ConfigError::invalid(
                self.key(index, "position_m"),
                "three finite coordinates in m",
                v,
            ));
        }
        Ok(())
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

/// The name the bag reader gives field `field` (`angular_velocity.x`, ...) of `topic`'s
/// messages, as the column an IMU read from a bag names.
pub fn topic_column(topic: &str, field: &str) -> String {
    format!("{topic}#{field}")
}

/// The IMU an `[[imu]]` with `topic` makes: its gyro and accelerometer are the message's
/// angular velocity (rad/s, so deg/s is `to_degrees`'s factor) and linear acceleration (m/s^2).
fn topic_imu(
    imu: &ImuFile,
    index: usize,
    topic: &str,
    claim: &mut impl FnMut(&str, String) -> Result<(), ConfigError>,
) -> Result<Imu, ConfigError> {
    let key = imu.key(index, "topic");
    if topic.trim().is_empty() {
        return Err(ConfigError::invalid(
            key,
            "a topic name, e.g. \"/imu0/data_raw\"",
            "\"\"",
        ));
    }
    let given = [
        ("gyro", !imu.gyro.is_empty()),
        ("scale", imu.scale.is_some()),
        ("accel", imu.accel.is_some()),
        ("accel_scale", imu.accel_scale.is_some()),
    ];
    if let Some((field, _)) = given.iter().find(|(_, g)| *g) {
        return Err(ConfigError::invalid(
            imu.key(index, field),
            "no columns or scales with `topic` (sensor_msgs/msg/Imu gives rad/s and m/s^2)",
            format!("`{field}` beside topic `{topic}`"),
        ));
    }
    let column = |field: &str, axis: Axis| topic_column(topic, &format!("{field}.{axis}"));
    for axis in Axis::ALL {
        claim(&column("angular_velocity", axis), key.clone()).map_err(|_| {
            ConfigError::invalid(
                key.clone(),
                "a topic no other IMU reads",
                format!("`{topic}`, which another IMU reads"),
            )
        })?;
    }
    let mounting = imu.mounting(index)?;
    imu.check_position(index)?;
    Ok(Imu {
        name: imu.name.clone(),
        columns: Axis::ALL.map(|a| Some(column("angular_velocity", a))),
        scale_to_dps: 180.0f64 / std::f64::consts::PI,
        accel: Some(Accelerometer {
            columns: Axis::ALL.map(|a| column("linear_acceleration", a)),
            scale_to_mps2: 1.0,
        }),
        mounting,
        position_m: imu.position_m,
        enabled: imu.enabled,
        topic: Some(topic.to_string()),
    })
}

impl Validate for ArrayFile {
    fn validate(&self) -> Result<(), ConfigError> {
        self.build().map(|_| ())
    }
}

/// The largest scale an array file accepts, deg/s per file unit: a larger one is a unit
/// mistake (a reading of one count would exceed any gyro's range).
pub const MAX_ARRAY_SCALE: f64 = 1e6;

/// A scale: positive, finite and at most [`MAX_ARRAY_SCALE`] `unit` per file unit.
fn require_scale_in(key: &str, scale: f64, unit: &str) -> Result<(), ConfigError> {
    require_positive(key, scale, &format!("{unit} per file unit"))?;
    if scale > MAX_ARRAY_SCALE {
        return Err(ConfigError::invalid(
            key,
            format!(
                "a scale of at most {MAX_ARRAY_SCALE:e} {unit} per file unit (check the units)"
            ),
            scale,
        ));
    }
    Ok(())
}

/// A gyro scale, deg/s per file unit ([`require_scale_in`]).
fn require_scale(key: &str, scale: f64) -> Result<(), ConfigError> {
    require_scale_in(key, scale, "deg/s")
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
        let default_accel_scale = self.accel_scale.unwrap_or(1.0);
        require_scale_in("accel_scale", default_accel_scale, "m/s^2")?;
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
            if let Some(topic) = &imu.topic {
                imus.push(topic_imu(imu, index, topic, &mut claim)?);
                continue;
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
            let accel = match &imu.accel {
                None => {
                    if imu.accel_scale.is_some() {
                        return Err(ConfigError::invalid(
                            imu.key(index, "accel_scale"),
                            "an accelerometer to scale: accel = { x = ..., y = ..., z = ... }",
                            "accel_scale without accel",
                        ));
                    }
                    None
                }
                Some(columns) => {
                    let mut named: Vec<String> = Vec::with_capacity(3);
                    for axis in Axis::ALL {
                        let key = imu.key(index, &format!("accel.{axis}"));
                        let Some(c) = columns.get(axis) else {
                            return Err(ConfigError::invalid(
                                key,
                                "a column for each of x, y and z (gravity needs the whole vector)",
                                "none",
                            ));
                        };
                        claim(c, key)?;
                        named.push(c.to_string());
                    }
                    let scale = imu.accel_scale.unwrap_or(default_accel_scale);
                    require_scale_in(&imu.key(index, "accel_scale"), scale, "m/s^2")?;
                    Some(Accelerometer {
                        columns: [named[0].clone(), named[1].clone(), named[2].clone()],
                        scale_to_mps2: scale,
                    })
                }
            };
            let mounting = imu.mounting(index)?;
            imu.check_position(index)?;
            imus.push(Imu {
                name: imu.name.clone(),
                columns,
                scale_to_dps: scale,
                accel,
                mounting,
                position_m: imu.position_m,
                enabled: imu.enabled,
                topic: None,
            });
        }
        let topics = imus.iter().filter(|i| i.topic.is_some()).count();
        if topics == 0 && self.stamps.is_some() {
            return Err(ConfigError::invalid(
                "stamps",
                "IMUs read from topics (`stamps` chooses a bag message's time)",
                "columns",
            ));
        }
        if topics > 0 {
            if let Some((index, imu)) = self.imu.iter().enumerate().find(|(_, i)| i.topic.is_none())
            {
                return Err(ConfigError::invalid(
                    imu.key(index, "topic"),
                    "a topic for every IMU or for none (a bag or a CSV recording)",
                    "columns here, topics elsewhere",
                ));
            }
            let truth = [
                ("truth_rate", !self.truth_rate.is_empty()),
                ("truth_heading", self.truth_heading.is_some()),
            ];
            if let Some((key, _)) = truth.iter().find(|(_, given)| *given) {
                return Err(ConfigError::invalid(
                    *key,
                    "no truth columns with IMU topics (a bag's sensor_msgs/msg/Imu carries no truth)",
                    "truth columns",
                ));
            }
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
            sampling: self.sampling,
            stamps: self.stamps.unwrap_or_default(),
            truth_scale: default_scale,
            truth_rate: Axis::ALL.map(|a| self.truth_rate.get(a).map(str::to_string)),
            truth_heading: self.truth_heading.clone(),
            inputs: self.inputs.clone(),
            imus,
        })
    }
}
