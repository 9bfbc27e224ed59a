//! A CSV recording of an array written as a ROS 2 bag, one `sensor_msgs/msg/Imu` topic per
//! IMU in its own frame (its gyro scaled into rad/s, its accelerometer into m/s^2, the time
//! column as header stamps), with the array file that reads the bag back: what a robot's
//! recorder would have logged, for tests and for users moving recordings to ROS tools; and
//! back, a bag's readings as a CSV recording with the array file that reads it.

use std::path::Path;

use raig_core::attitude::Axis;

use super::BagError;
use super::cdr::ImuMessage;
use super::write::write_imu_bag;
use crate::array::{ArrayDescription, ArrayFile, AxisColumns};
use crate::csv_io::{ColumnSelection, read_csv_scaled};

/// What [`write_bag_from_csv`] wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct BagWritten {
    /// Messages per topic.
    pub frames: usize,
    /// The topics, one per IMU in the array's order.
    pub topics: Vec<String>,
}

/// The array file that reads the bag [`write_bag_from_csv`] writes from a recording of `file`:
/// each IMU keeps its name, mounting, position and enable flag and reads topic
/// `topic_of(name)` instead of columns (no time, scales, truth or input columns).
pub fn bag_array_file(file: &ArrayFile, topic_of: &dyn Fn(&str) -> String) -> ArrayFile {
    let mut out = file.clone();
    out.time = crate::csv_io::DEFAULT_TIME_COLUMN.into();
    out.scale = None;
    out.accel_scale = None;
    out.truth_rate = AxisColumns::default();
    out.truth_heading = None;
    // The bag holds the IMUs' messages alone.
    out.inputs = Vec::new();
    for imu in &mut out.imu {
        imu.topic = Some(topic_of(&imu.name));
        imu.gyro = AxisColumns::default();
        imu.scale = None;
        imu.accel = None;
        imu.accel_scale = None;
    }
    out
}

/// Write the CSV recording `input` of the array `description` (every IMU, enabled or not, each
/// with its three gyro columns) as the bag `out`, IMU `k` on `topics[k]` with frame id its
/// name: angular velocity `to_radians` of its deg/s, linear acceleration its m/s^2 (an IMU
/// without an accelerometer says so with `linear_acceleration_covariance[0] = -1`), stamps
/// the time column in ns (rounded); no orientation (`orientation_covariance[0] = -1`), the
/// other covariances unknown (zero).
pub fn write_bag_from_csv(
    input: &Path,
    description: &ArrayDescription,
    topics: &[String],
    compression: super::BagCompression,
    out: &Path,
) -> Result<BagWritten, BagError> {
    let name = input.display().to_string();
    let write_error = |what: String| BagError::Write {
        path: out.display().to_string(),
        what,
    };
    if topics.len() != description.imus.len() {
        return Err(write_error(format!(
            "{} topics for {} IMUs",
            topics.len(),
            description.imus.len()
        )));
    }
    let mut columns: Vec<String> = Vec::new();
    let mut scales: Vec<f64> = Vec::new();
    let mut layout: Vec<(usize, Option<usize>)> = Vec::new();
    for imu in &description.imus {
        let Some(gyro) = Axis::ALL
            .map(|a| imu.columns[a.index()].clone())
            .into_iter()
            .collect::<Option<Vec<_>>>()
        else {
            return Err(write_error(format!(
                "imu `{}` does not give all of gyro x, y and z; a sensor_msgs/msg/Imu carries three axes",
                imu.name
            )));
        };
        let at = columns.len();
        columns.extend(gyro);
        scales.extend([imu.scale_to_dps; 3]);
        let accel = imu.accel.as_ref().map(|a| {
            let at = columns.len();
            columns.extend(a.columns.iter().cloned());
            scales.extend([a.scale_to_mps2; 3]);
            at
        });
        layout.push((at, accel));
    }
    let selection = ColumnSelection {
        time: description.time.clone(),
        gyros: columns.iter().map(|c| glob::Pattern::escape(c)).collect(),
        scale: 1.0,
        truth_rate: None,
        truth_heading: None,
        inputs: Vec::new(),
    };
    let (raw, _) = read_csv_scaled(input, &selection, &scales)?;
    let index: Vec<usize> = columns
        .iter()
        .map(|c| raw.gyro_names().iter().position(|n| n == c).unwrap_or(0))
        .collect();
    let topic_refs: Vec<&str> = topics.iter().map(String::as_str).collect();
    let mut message = ImuMessage::empty("");
    write_imu_bag(out, &topic_refs, compression, |writer| {
        for (row, frame) in raw.frames().enumerate() {
            let stamp = frame.time_s * 1e9;
            if !stamp.is_finite() || stamp.abs() > 9.2e18 {
                return Err(BagError::Write {
                    path: name.clone(),
                    what: format!("row {}: time {} s has no ns stamp", row + 1, frame.time_s),
                });
            }
            message.stamp_ns = stamp.round() as i64;
            for (k, (imu, &(gyro, accel))) in description.imus.iter().zip(&layout).enumerate() {
                message.frame_id.clear();
                message.frame_id.push_str(&imu.name);
                for a in 0..3 {
                    message.angular_velocity_rps[a] = frame.rates_dps[index[gyro + a]].to_radians();
                }
                match accel {
                    Some(at) => {
                        for a in 0..3 {
                            message.linear_acceleration_mps2[a] = frame.rates_dps[index[at + a]];
                        }
                        message.linear_acceleration_covariance[0] = 0.0;
                    }
                    None => {
                        message.linear_acceleration_mps2 = [0.0; 3];
                        message.linear_acceleration_covariance[0] = -1.0;
                    }
                }
                writer.write(k, &message)?;
            }
        }
        Ok(())
    })?;
    Ok(BagWritten {
        frames: raw.len(),
        topics: topics.to_vec(),
    })
}

/// The CSV column name of a topic field's column (`/imu0/data_raw#angular_velocity.x` ->
/// `imu0_data_raw_angular_velocity_x`).
fn csv_column(column: &str) -> String {
    column.trim_start_matches('/').replace(['/', '#', '.'], "_")
}

/// Write the readings `raw` of the bag `bag` as [`super::read_bag`] read them through
/// `description` (whose IMUs name topics) as the CSV recording `out`: `t_s` (seconds after
/// the first frame's stamp), then per IMU its angular velocity (rad/s) and linear
/// acceleration (m/s^2), shortest round-trip decimals. Returns the array file (TOML) that
/// reads that CSV as the bag is read: the same numbers, so the same output bit for bit.
pub fn write_csv_from_bag(
    raw: &raig_core::Recording,
    bag: &Path,
    description: &ArrayDescription,
    out: &Path,
) -> Result<String, BagError> {
    let names: Vec<String> = raw.gyro_names().iter().map(|n| csv_column(n)).collect();
    let columns: Vec<Vec<f64>> = (0..raw.n_gyros())
        .map(|g| raw.gyro_rates_dps(g).collect())
        .collect();
    let mut refs: Vec<&str> = vec![crate::csv_io::DEFAULT_TIME_COLUMN];
    refs.extend(names.iter().map(String::as_str));
    let mut slices: Vec<&[f64]> = vec![raw.time_s()];
    slices.extend(columns.iter().map(Vec::as_slice));
    crate::write_columns_csv(out, &refs, &slices)?;
    let mut text = format!(
        "# The readings of {} as CSV (rad/s and m/s^2): scale is to_degrees' factor.\nscale = {:?}\n",
        bag.display(),
        1f64.to_degrees()
    );
    if let Some(name) = &description.name {
        text = format!("name = {name:?}\n{text}");
    }
    for imu in description.imus.iter().filter(|i| i.topic.is_some()) {
        let col = |c: &Option<String>| csv_column(c.as_deref().unwrap_or_default());
        let accel = imu
            .accel
            .as_ref()
            .map(|a| a.columns.clone())
            .unwrap_or_default();
        text += &format!(
            "\n[[imu]]\nname = {:?}\ngyro = {{ x = {:?}, y = {:?}, z = {:?} }}\naccel = {{ x = {:?}, y = {:?}, z = {:?} }}\nmatrix = {:?}\nenabled = {}\n",
            imu.name,
            col(&imu.columns[0]),
            col(&imu.columns[1]),
            col(&imu.columns[2]),
            csv_column(&accel[0]),
            csv_column(&accel[1]),
            csv_column(&accel[2]),
            imu.mounting.matrix(),
            imu.enabled
        );
        if let Some(p) = imu.position_m {
            text += &format!("position_m = {p:?}\n");
        }
    }
    Ok(text)
}
