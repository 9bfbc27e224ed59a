//! An array's accelerometers: each IMU's specific force read from its columns, rotated into the
//! body frame by the IMU's mounting (its gyro's), and their mean, what gravity is read from.

use std::path::Path;

use raig_core::Recording;
use raig_core::attitude::{Axis, Rotation};

use super::force::mean_body_force;
use super::read::{column_indices, named_column_error};
use super::{ArrayDescription, ArrayError, Imu};
use crate::csv_io::ReadReport;
use crate::csv_io::{ColumnSelection, read_csv_scaled};

/// A column to read: its name, its scale and the array key that names it.
type NamedColumn = (String, f64, String);

/// Standard gravity, m/s^2 per g.
pub const STANDARD_GRAVITY_MPS2: f64 = 9.80665;

/// The specific force of an array's accelerometers, per sample, in the body frame, m/s^2.
#[derive(Clone, Debug, PartialEq)]
pub struct SpecificForce {
    /// The sample times, s.
    pub time_s: Vec<f64>,
    /// The IMUs with an accelerometer that are enabled, in file order.
    pub imus: Vec<String>,
    /// Per IMU (as `imus`), per sample, its reading rotated into the body frame, m/s^2.
    pub per_imu_mps2: Vec<Vec<[f64; 3]>>,
    /// Per sample, the IMUs' mean in the body frame, m/s^2: the IMUs are used as they are,
    /// without lever-arm terms (at rest, and for gravity's direction, the same).
    pub mean_mps2: Vec<[f64; 3]>,
}

impl ArrayDescription {
    /// Whether an enabled IMU declares an accelerometer.
    pub fn has_accelerometers(&self) -> bool {
        self.imus.iter().any(|i| i.enabled && i.accel.is_some())
    }

    /// The enabled IMUs with an accelerometer, and the columns to read for them: (column,
    /// scale, the key that names it), x, y, z of each IMU in turn.
    pub(super) fn accel_plan(
        &self,
        origin_array: &str,
    ) -> Result<(Vec<&Imu>, Vec<NamedColumn>), ArrayError> {
        let with_accel: Vec<&Imu> = self
            .imus
            .iter()
            .filter(|i| i.enabled && i.accel.is_some())
            .collect();
        if with_accel.is_empty() {
            return Err(ArrayError::NoAccelerometer {
                array: origin_array.into(),
            });
        }
        let needed = with_accel
            .iter()
            .flat_map(|imu| {
                imu.accel.iter().flat_map(move |accel| {
                    Axis::ALL.into_iter().map(move |axis| {
                        (
                            accel.columns[axis.index()].clone(),
                            accel.scale_to_mps2,
                            format!("imu `{}`.accel.{axis}", imu.name),
                        )
                    })
                })
            })
            .collect();
        Ok((with_accel, needed))
    }

    /// Read the accelerometers of the CSV recording at `path` ([`SpecificForce`]); an error
    /// when no enabled IMU declares one, or naming the key of a column the recording lacks.
    pub fn read_specific_force(
        &self,
        path: &Path,
        origin_array: &str,
    ) -> Result<(SpecificForce, ReadReport), ArrayError> {
        let input = path.display().to_string();
        let (with_accel, needed) = self.accel_plan(origin_array)?;
        let selection = ColumnSelection {
            time: self.time.clone(),
            gyros: needed
                .iter()
                .map(|(c, _, _)| glob::Pattern::escape(c))
                .collect(),
            scale: 1.0,
            truth_rate: None,
            truth_heading: None,
            inputs: Vec::new(),
        };
        let scales: Vec<f64> = needed.iter().map(|(_, s, _)| *s).collect();
        let (raw, report) = read_csv_scaled(path, &selection, &scales)
            .map_err(|e| named_column_error(e, &needed, origin_array, &input))?;
        Ok((
            rotate(&with_accel, raw.time_s().to_vec(), |f, j| {
                raw.rates_dps()[f * 3 * with_accel.len() + j]
            }),
            report,
        ))
    }

    /// The accelerometers of a recording already in memory whose columns include every
    /// accelerometer column the array names (by name, in file units: the array's scales
    /// apply), e.g. a numpy block: what [`ArrayDescription::read_specific_force`] makes of the
    /// same columns read from a file.
    pub fn specific_force_of(
        &self,
        raw: &Recording,
        origin_array: &str,
    ) -> Result<SpecificForce, ArrayError> {
        let (with_accel, needed) = self.accel_plan(origin_array)?;
        let indices = column_indices(raw, &needed, origin_array)?;
        // Each accelerometer reading is its raw column scaled as the CSV reader scales it.
        let columns: Vec<(usize, f64)> = indices
            .into_iter()
            .zip(needed.iter().map(|(_, s, _)| *s))
            .collect();
        let width = raw.n_gyros();
        Ok(rotate(&with_accel, raw.time_s().to_vec(), |f, j| {
            let (column, scale) = columns[j];
            raw.rates_dps()[f * width + column] * scale
        }))
    }
}

/// The specific force of `imus` at the frames `time_s` from their scaled readings
/// (`reading(frame, j)`, `j` counting x, y, z of each IMU in turn), rotated into the body
/// frame, and its mean.
pub(super) fn rotate(
    imus: &[&Imu],
    time_s: Vec<f64>,
    reading: impl Fn(usize, usize) -> f64,
) -> SpecificForce {
    let samples = time_s.len();
    let mut per_imu_mps2: Vec<Vec<[f64; 3]>> = vec![Vec::with_capacity(samples); imus.len()];
    let mut mean_mps2 = Vec::with_capacity(samples);
    let mountings: Vec<&Rotation> = imus.iter().map(|i| &i.mounting).collect();
    for f in 0..samples {
        mean_mps2.push(mean_body_force(
            &mountings,
            |j| reading(f, j),
            |k, body| per_imu_mps2[k].push(body),
        ));
    }
    SpecificForce {
        time_s,
        imus: imus.iter().map(|i| i.name.clone()).collect(),
        per_imu_mps2,
        mean_mps2,
    }
}
