//! An array's accelerometers: each IMU's specific force read from its columns, rotated into the
//! body frame by the IMU's mounting (its gyro's), and their mean, what gravity is read from.

use std::path::Path;

use raig_core::attitude::Axis;

use super::read::named_column_error;
use super::{ArrayDescription, ArrayError};
use crate::csv_io::ReadReport;
use crate::csv_io::{ColumnSelection, read_csv_scaled};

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

    /// Read the accelerometers of the CSV recording at `path` ([`SpecificForce`]); an error
    /// when no enabled IMU declares one, or naming the key of a column the recording lacks.
    pub fn read_specific_force(
        &self,
        path: &Path,
        origin_array: &str,
    ) -> Result<(SpecificForce, ReadReport), ArrayError> {
        let input = path.display().to_string();
        let with_accel: Vec<_> = self
            .imus
            .iter()
            .filter(|i| i.enabled)
            .filter_map(|i| i.accel.as_ref().map(|a| (i, a)))
            .collect();
        if with_accel.is_empty() {
            return Err(ArrayError::NoAccelerometer {
                array: origin_array.into(),
            });
        }
        // (column, scale, key) in read order: x, y, z of each IMU in turn.
        let needed: Vec<(String, f64, String)> = with_accel
            .iter()
            .flat_map(|(imu, accel)| {
                Axis::ALL.into_iter().map(move |axis| {
                    (
                        accel.columns[axis.index()].clone(),
                        accel.scale_to_mps2,
                        format!("imu `{}`.accel.{axis}", imu.name),
                    )
                })
            })
            .collect();
        let selection = ColumnSelection {
            time: self.time.clone(),
            gyros: needed
                .iter()
                .map(|(c, _, _)| glob::Pattern::escape(c))
                .collect(),
            scale: 1.0,
            truth_rate: None,
            truth_heading: None,
        };
        let scales: Vec<f64> = needed.iter().map(|(_, s, _)| *s).collect();
        let (raw, report) = read_csv_scaled(path, &selection, &scales)
            .map_err(|e| named_column_error(e, &needed, origin_array, &input))?;
        let n = raw.n_gyros();
        let mut per_imu_mps2: Vec<Vec<[f64; 3]>> =
            vec![Vec::with_capacity(raw.len()); with_accel.len()];
        let mut mean_mps2 = Vec::with_capacity(raw.len());
        for frame in raw.rates_dps().chunks_exact(n) {
            let mut sum = [0.0; 3];
            for (k, ((imu, _), out)) in with_accel.iter().zip(&mut per_imu_mps2).enumerate() {
                let sensor = &frame[3 * k..3 * k + 3];
                let body = Axis::ALL.map(|b| {
                    let row = imu.mounting.row(b);
                    row[0] * sensor[0] + row[1] * sensor[1] + row[2] * sensor[2]
                });
                for (s, v) in sum.iter_mut().zip(body) {
                    *s += v;
                }
                out.push(body);
            }
            mean_mps2.push(sum.map(|s| s / with_accel.len() as f64));
        }
        Ok((
            SpecificForce {
                time_s: raw.time_s().to_vec(),
                imus: with_accel.iter().map(|(i, _)| i.name.clone()).collect(),
                per_imu_mps2,
                mean_mps2,
            },
            report,
        ))
    }
}
