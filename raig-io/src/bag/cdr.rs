//! The ROS 2 `sensor_msgs/msg/Imu` message in plain CDR (XCDR1, as rmw writes it to rosbag2):
//! decoded and encoded by hand, because its layout is fixed: a 4-byte encapsulation header
//! (`00 01` little-endian, `00 00` big-endian, then two option bytes), the header stamp (int32
//! s, uint32 ns), the frame id (uint32 length with its NUL, the bytes), then 37 float64 aligned
//! to 8 bytes from the end of the encapsulation header: orientation x, y, z, w, its covariance
//! (9), angular velocity x, y, z (rad/s), its covariance (9), linear acceleration x, y, z
//! (m/s^2) and its covariance (9).

use thiserror::Error;

/// The ROS 2 type name of the message.
pub const IMU_TYPE: &str = "sensor_msgs/msg/Imu";

/// The message definition as rosbag2 stores it (`ros2msg` schema encoding): the message, then
/// each type it uses after a line of `=`.
pub const IMU_SCHEMA: &str = "\
std_msgs/Header header

geometry_msgs/Quaternion orientation
float64[9] orientation_covariance

geometry_msgs/Vector3 angular_velocity
float64[9] angular_velocity_covariance

geometry_msgs/Vector3 linear_acceleration
float64[9] linear_acceleration_covariance

================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id

================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec

================================================================================
MSG: geometry_msgs/Quaternion
float64 x
float64 y
float64 z
float64 w

================================================================================
MSG: geometry_msgs/Vector3
float64 x
float64 y
float64 z
";

/// A decoded `sensor_msgs/msg/Imu`.
#[derive(Clone, Debug, PartialEq)]
pub struct ImuMessage {
    /// Header stamp, ns since the epoch of the robot's clock (`sec * 1e9 + nanosec`).
    pub stamp_ns: i64,
    /// Header frame id.
    pub frame_id: String,
    /// Orientation, `[x, y, z, w]` (ROS order).
    pub orientation: [f64; 4],
    /// Its covariance, row major; `[0] = -1` when there is no orientation estimate.
    pub orientation_covariance: [f64; 9],
    /// Angular velocity, rad/s.
    pub angular_velocity_rps: [f64; 3],
    /// Its covariance, (rad/s)^2, row major; all zero when unknown.
    pub angular_velocity_covariance: [f64; 9],
    /// Linear acceleration (specific force), m/s^2.
    pub linear_acceleration_mps2: [f64; 3],
    /// Its covariance, (m/s^2)^2, row major; `[0] = -1` when there is none.
    pub linear_acceleration_covariance: [f64; 9],
}

impl ImuMessage {
    /// A message of frame `frame_id` that carries nothing yet: identity orientation and zero
    /// readings, the orientation and linear acceleration marked absent (covariance `[0] =
    /// -1`, as the message defines), the angular velocity's covariance unknown (zero).
    pub fn empty(frame_id: &str) -> Self {
        let mut absent = [0.0; 9];
        absent[0] = -1.0;
        ImuMessage {
            stamp_ns: 0,
            frame_id: frame_id.into(),
            orientation: [0.0, 0.0, 0.0, 1.0],
            orientation_covariance: absent,
            angular_velocity_rps: [0.0; 3],
            angular_velocity_covariance: [0.0; 9],
            linear_acceleration_mps2: [0.0; 3],
            linear_acceleration_covariance: absent,
        }
    }
}

/// Why a payload is not a plain-CDR `sensor_msgs/msg/Imu`.
#[derive(Debug, Error, PartialEq)]
pub enum CdrError {
    /// The encapsulation header is not plain CDR (little or big endian).
    #[error(
        "encapsulation header {0:02x?} is not plain CDR (00 01 little-endian or 00 00 big-endian)"
    )]
    Encapsulation([u8; 2]),
    /// The payload's length is not the message's.
    #[error(
        "a CDR payload of {found} bytes; a sensor_msgs/msg/Imu with this frame id is {expected}"
    )]
    Length {
        /// What the layout needs.
        expected: usize,
        /// What the payload has.
        found: usize,
    },
    /// The frame id is not a NUL-terminated UTF-8 string.
    #[error("the frame id is not a NUL-terminated UTF-8 string")]
    FrameId,
    /// The stamp's nanoseconds are 1e9 or more.
    #[error("header stamp nanosec {0} is not below 1e9")]
    Nanosec(u32),
}

/// Bytes of the encapsulation header.
const ENCAPSULATION: usize = 4;
/// The float64 fields after the header (angular velocity at 13..16, linear acceleration at
/// 25..28).
pub const FLOATS: usize = 4 + 9 + 3 + 9 + 3 + 9;

/// The payload length of a message whose frame id has `frame_id_len` bytes (without NUL).
pub fn imu_payload_len(frame_id_len: usize) -> usize {
    // sec, nanosec, string length, then the string and its NUL, padded to 8.
    let header = (12 + frame_id_len + 1).next_multiple_of(8);
    ENCAPSULATION + header + 8 * FLOATS
}

/// The stamp (ns), angular velocity (rad/s), linear acceleration (m/s^2) and the first
/// entry of the linear acceleration's covariance of a `sensor_msgs/msg/Imu` CDR payload,
/// without copying its frame id or reading the other fields: what the bag reader takes of
/// every message (the layout checked as [`decode_imu`] checks it).
pub fn decode_imu_rates(payload: &[u8]) -> Result<(i64, [f64; 7]), CdrError> {
    let (stamp, little, start) = header(payload)?;
    let at = |k: usize| {
        let from = ENCAPSULATION + start + 8 * k;
        let bytes: [u8; 8] = payload[from..from + 8].try_into().unwrap_or_default();
        if little {
            f64::from_le_bytes(bytes)
        } else {
            f64::from_be_bytes(bytes)
        }
    };
    Ok((
        stamp,
        [at(13), at(14), at(15), at(25), at(26), at(27), at(28)],
    ))
}

/// The stamp, frame id and floats of a payload, every length and string checked.
fn parse(payload: &[u8]) -> Result<(i64, &str, [f64; FLOATS]), CdrError> {
    let (stamp, little, start) = header(payload)?;
    let string_len = start_string_len(payload, little);
    let text = &payload[ENCAPSULATION + 12..ENCAPSULATION + 12 + string_len];
    let frame_id = match text.split_last() {
        Some((0, name)) => std::str::from_utf8(name).map_err(|_| CdrError::FrameId)?,
        _ => return Err(CdrError::FrameId),
    };
    let mut floats = [0.0; FLOATS];
    for (k, value) in floats.iter_mut().enumerate() {
        let at = ENCAPSULATION + start + 8 * k;
        let bytes: [u8; 8] = payload[at..at + 8].try_into().unwrap_or_default();
        *value = if little {
            f64::from_le_bytes(bytes)
        } else {
            f64::from_be_bytes(bytes)
        };
    }
    Ok((stamp, frame_id, floats))
}

/// The frame id's length field (with its NUL) of a payload whose header checked.
fn start_string_len(payload: &[u8], little: bool) -> usize {
    let bytes: [u8; 4] = payload[ENCAPSULATION + 8..ENCAPSULATION + 12]
        .try_into()
        .unwrap_or_default();
    (if little {
        u32::from_le_bytes(bytes)
    } else {
        u32::from_be_bytes(bytes)
    }) as usize
}

/// The stamp, byte order and offset of the floats (from the end of the encapsulation header)
/// of a payload: the encapsulation, length, NUL of the frame id and nanoseconds checked.
fn header(payload: &[u8]) -> Result<(i64, bool, usize), CdrError> {
    if payload.len() < ENCAPSULATION + 12 {
        return Err(CdrError::Length {
            expected: imu_payload_len(0),
            found: payload.len(),
        });
    }
    let little = match [payload[0], payload[1]] {
        [0, 1] => true,
        [0, 0] => false,
        other => return Err(CdrError::Encapsulation(other)),
    };
    let body = &payload[ENCAPSULATION..];
    let u32_at = |at: usize| {
        let bytes: [u8; 4] = body[at..at + 4].try_into().unwrap_or_default();
        if little {
            u32::from_le_bytes(bytes)
        } else {
            u32::from_be_bytes(bytes)
        }
    };
    let sec = u32_at(0) as i32;
    let nanosec = u32_at(4);
    let string_len = u32_at(8) as usize;
    // A length above the payload is a wrong length, not a string to read.
    let expected = imu_payload_len(string_len.saturating_sub(1).min(payload.len()));
    if string_len == 0 || payload.len() != expected {
        return Err(CdrError::Length {
            expected,
            found: payload.len(),
        });
    }
    if body[12 + string_len - 1] != 0 {
        return Err(CdrError::FrameId);
    }
    if nanosec >= 1_000_000_000 {
        return Err(CdrError::Nanosec(nanosec));
    }
    Ok((
        i64::from(sec) * 1_000_000_000 + i64::from(nanosec),
        little,
        (12 + string_len).next_multiple_of(8),
    ))
}

/// Decode a `sensor_msgs/msg/Imu` CDR payload (the message record's data).
pub fn decode_imu(payload: &[u8]) -> Result<ImuMessage, CdrError> {
    let (stamp_ns, frame_id, floats) = parse(payload)?;
    let take = |from: usize, out: &mut [f64]| out.copy_from_slice(&floats[from..from + out.len()]);
    let mut m = ImuMessage {
        stamp_ns,
        frame_id: frame_id.to_string(),
        orientation: [0.0; 4],
        orientation_covariance: [0.0; 9],
        angular_velocity_rps: [0.0; 3],
        angular_velocity_covariance: [0.0; 9],
        linear_acceleration_mps2: [0.0; 3],
        linear_acceleration_covariance: [0.0; 9],
    };
    take(0, &mut m.orientation);
    take(4, &mut m.orientation_covariance);
    take(13, &mut m.angular_velocity_rps);
    take(16, &mut m.angular_velocity_covariance);
    take(25, &mut m.linear_acceleration_mps2);
    take(28, &mut m.linear_acceleration_covariance);
    Ok(m)
}

/// Why a message cannot be encoded.
#[derive(Debug, Error, PartialEq)]
pub enum EncodeError {
    /// The stamp is outside `sensor_msgs`' int32 seconds.
    #[error("stamp {0} ns is outside the int32 seconds of a ROS 2 time")]
    Stamp(i64),
}

/// Encode `m` as a little-endian plain-CDR payload into `out` (cleared first).
pub fn encode_imu(m: &ImuMessage, out: &mut Vec<u8>) -> Result<(), EncodeError> {
    let sec = m.stamp_ns.div_euclid(1_000_000_000);
    let nanosec = m.stamp_ns.rem_euclid(1_000_000_000) as u32;
    let sec = i32::try_from(sec).map_err(|_| EncodeError::Stamp(m.stamp_ns))?;
    out.clear();
    out.extend_from_slice(&[0, 1, 0, 0]);
    out.extend_from_slice(&sec.to_le_bytes());
    out.extend_from_slice(&nanosec.to_le_bytes());
    out.extend_from_slice(&(m.frame_id.len() as u32 + 1).to_le_bytes());
    out.extend_from_slice(m.frame_id.as_bytes());
    out.push(0);
    out.resize(
        ENCAPSULATION + (out.len() - ENCAPSULATION).next_multiple_of(8),
        0,
    );
    let fields: [&[f64]; 6] = [
        &m.orientation,
        &m.orientation_covariance,
        &m.angular_velocity_rps,
        &m.angular_velocity_covariance,
        &m.linear_acceleration_mps2,
        &m.linear_acceleration_covariance,
    ];
    for value in fields.into_iter().flatten() {
        out.extend_from_slice(&value.to_le_bytes());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn message(frame_id: &str) -> ImuMessage {
        fn seq<const N: usize>(from: f64) -> [f64; N] {
            std::array::from_fn(|k| from + k as f64 * 0.25)
        }
        ImuMessage {
            stamp_ns: 1_700_000_000_123_456_789,
            frame_id: frame_id.into(),
            orientation: seq(0.5),
            orientation_covariance: seq(-1.0),
            angular_velocity_rps: seq(-0.1),
            angular_velocity_covariance: seq(1e-6),
            linear_acceleration_mps2: seq(9.8),
            linear_acceleration_covariance: seq(2.0),
        }
    }

    #[test]
    fn every_frame_id_length_round_trips_at_the_layout_length() {
        let mut bytes = Vec::new();
        for len in 0..20 {
            let m = message(&"f".repeat(len));
            encode_imu(&m, &mut bytes).unwrap();
            assert_eq!(bytes.len(), imu_payload_len(len), "frame id of {len} bytes");
            assert_eq!((bytes.len() - 4) % 8, 0);
            assert_eq!(decode_imu(&bytes).unwrap(), m);
        }
    }

    #[test]
    fn the_layout_is_rmw_s_a_known_message_decodes_field_by_field() {
        // A message built byte by byte as plain CDR lays it out: stamp 5 s + 7 ns, frame id
        // "imu_link" (length 9 with its NUL, then 3 bytes of padding to 8), 37 float64.
        let mut bytes = vec![0, 1, 0, 0];
        bytes.extend_from_slice(&5i32.to_le_bytes());
        bytes.extend_from_slice(&7u32.to_le_bytes());
        bytes.extend_from_slice(&9u32.to_le_bytes());
        bytes.extend_from_slice(b"imu_link\0");
        bytes.extend_from_slice(&[0; 3]);
        for k in 0..37 {
            bytes.extend_from_slice(&(k as f64).to_le_bytes());
        }
        assert_eq!(bytes.len(), 4 + 24 + 296);
        let m = decode_imu(&bytes).unwrap();
        assert_eq!(m.stamp_ns, 5_000_000_007);
        assert_eq!(m.frame_id, "imu_link");
        assert_eq!(m.orientation, [0.0, 1.0, 2.0, 3.0]);
        assert_eq!(m.angular_velocity_rps, [13.0, 14.0, 15.0]);
        assert_eq!(m.linear_acceleration_mps2, [25.0, 26.0, 27.0]);
        assert_eq!(m.linear_acceleration_covariance[8], 36.0);
    }

    #[test]
    fn big_endian_payloads_decode_to_the_same_message() {
        let m = message("base");
        let mut le = Vec::new();
        encode_imu(&m, &mut le).unwrap();
        // Swap every field to big endian: stamp words, string length, floats.
        let mut be = vec![0, 0, 0, 0];
        for word in le[4..16].chunks(4) {
            be.extend(word.iter().rev());
        }
        let floats_at = 4 + (12 + 5usize).next_multiple_of(8);
        be.extend_from_slice(&le[16..floats_at]);
        for float in le[floats_at..].chunks(8) {
            be.extend(float.iter().rev());
        }
        assert_eq!(decode_imu(&be).unwrap(), m);
    }

    #[test]
    fn wrong_lengths_encapsulations_and_strings_are_refused() {
        let mut bytes = Vec::new();
        encode_imu(&message("imu"), &mut bytes).unwrap();
        let full = bytes.len();
        for cut in [0, 3, 10, full - 8, full - 1] {
            let err = decode_imu(&bytes[..cut]).unwrap_err();
            assert!(
                matches!(err, CdrError::Length { found, .. } if found == cut),
                "{err}"
            );
        }
        let mut longer = bytes.clone();
        longer.extend_from_slice(&[0; 8]);
        assert_eq!(
            decode_imu(&longer).unwrap_err(),
            CdrError::Length {
                expected: full,
                found: full + 8
            }
        );
        let mut xcdr2 = bytes.clone();
        xcdr2[1] = 7;
        assert_eq!(
            decode_imu(&xcdr2).unwrap_err(),
            CdrError::Encapsulation([0, 7])
        );
        // A string length reaching past the payload is a length error, not a panic.
        let mut huge = bytes.clone();
        huge[12..16].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(matches!(
            decode_imu(&huge).unwrap_err(),
            CdrError::Length { .. }
        ));
        let mut no_nul = bytes.clone();
        no_nul[19] = b'x';
        assert_eq!(decode_imu(&no_nul).unwrap_err(), CdrError::FrameId);
        let mut nanos = bytes;
        nanos[8..12].copy_from_slice(&1_000_000_000u32.to_le_bytes());
        assert_eq!(
            decode_imu(&nanos).unwrap_err(),
            CdrError::Nanosec(1_000_000_000)
        );
    }

    #[test]
    fn negative_stamps_encode_with_positive_nanoseconds() {
        let mut m = message("");
        m.stamp_ns = -1;
        let mut bytes = Vec::new();
        encode_imu(&m, &mut bytes).unwrap();
        assert_eq!(&bytes[4..8], &(-1i32).to_le_bytes());
        assert_eq!(&bytes[8..12], &999_999_999u32.to_le_bytes());
        assert_eq!(decode_imu(&bytes).unwrap().stamp_ns, -1);
        m.stamp_ns = i64::from(i32::MAX) * 1_000_000_000 + 1_000_000_000;
        assert!(encode_imu(&m, &mut bytes).is_err());
    }
}
