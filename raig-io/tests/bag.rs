//! ROS 2 bags: IMU topics read into frames through an array file (values, alignment of
//! jittered and dropped messages, the report), and every bad bag refused with its topic and
//! message number: a truncated file, another message type, a CDR payload of the wrong length,
//! stamps that do not increase, a topic the bag lacks.

use std::collections::BTreeMap;
use std::io::Cursor;

use mcap::records::MessageHeader;
use raig_core::attitude::Axis;
use raig_io::ArrayDescription;
use raig_io::bag::cdr::{ImuMessage, encode_imu};
use raig_io::bag::{BagError, ImuBagWriter, MessageFault, bag_info, read_bag};

const ARRAY: &str = r#"
name = "two"
[[imu]]
name = "a"
topic = "/a/imu"
[[imu]]
name = "b"
topic = "/b/imu"
axes = "-y,-x,-z"
"#;

fn message(stamp_ns: i64, k: usize) -> ImuMessage {
    let v = k as f64;
    ImuMessage {
        stamp_ns,
        frame_id: "imu".into(),
        orientation: [0.0, 0.0, 0.0, 1.0],
        orientation_covariance: [-1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        angular_velocity_rps: [0.01 * v, -0.02 * v, 0.5 + v],
        angular_velocity_covariance: [0.0; 9],
        linear_acceleration_mps2: [0.1, 0.2, 9.81 + 1e-3 * v],
        linear_acceleration_covariance: [0.0; 9],
    }
}

/// A bag of topics `/a/imu` and `/b/imu`, messages in file order as `(topic, stamp, k)`.
fn bag(messages: &[(usize, i64, usize)]) -> Vec<u8> {
    bag_of(&["/a/imu", "/b/imu"], messages, Default::default(), None)
}

/// A bag of `topics`, messages in file order as `(topic index, stamp, k)`, its chunks
/// compressed by `compression` and about `chunk_bytes` long (the writer's default for
/// `None`).
fn bag_of(
    topics: &[&str],
    messages: &[(usize, i64, usize)],
    compression: raig_io::bag::BagCompression,
    chunk_bytes: Option<u64>,
) -> Vec<u8> {
    let mut writer = ImuBagWriter::with_chunk_bytes(
        Cursor::new(Vec::new()),
        topics,
        compression,
        chunk_bytes,
        "test",
    )
    .unwrap();
    for &(topic, stamp, k) in messages {
        writer.write(topic, &message(stamp, k)).unwrap();
    }
    writer.finish().unwrap().into_inner()
}

fn read(bytes: &[u8]) -> Result<(raig_core::Recording, raig_io::bag::BagReport), BagError> {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("t.mcap");
    std::fs::write(&path, bytes).unwrap();
    let description = ArrayDescription::from_toml(ARRAY, "two.toml").unwrap();
    read_bag(&path, &description, "two.toml")
}

/// Both topics at 100 Hz, `/b` 3 ms late.
fn interleaved(frames: usize) -> Vec<(usize, i64, usize)> {
    let mut out = Vec::new();
    for k in 0..frames {
        let t = 1_700_000_000_000_000_000 + k as i64 * 10_000_000;
        out.push((0, t, k));
        out.push((1, t + 3_000_000, k + 1000));
    }
    out
}

#[test]
fn topics_become_frames_at_the_first_topic_s_stamps_with_values_as_sent() {
    let (raw, report) = read(&bag(&interleaved(50))).unwrap();
    assert_eq!(raw.len(), 50);
    assert_eq!(report.frames, 50);
    assert_eq!(report.start_stamp_ns, 1_700_000_000_000_000_000);
    assert_eq!(report.tolerance_ns, 5_000_000);
    assert_eq!(raw.time_s()[7], 0.07);
    assert_eq!(raw.n_gyros(), 12);
    assert_eq!(raw.gyro_names()[0], "/a/imu#angular_velocity.x");
    assert_eq!(raw.gyro_names()[11], "/b/imu#linear_acceleration.z");
    let frame = raw.frames().nth(7).unwrap();
    let (a, b) = (message(0, 7), message(0, 1007));
    assert_eq!(frame.rates_dps[..3], a.angular_velocity_rps);
    assert_eq!(frame.rates_dps[3..6], a.linear_acceleration_mps2);
    assert_eq!(frame.rates_dps[6..9], b.angular_velocity_rps);
    for t in &report.topics {
        assert_eq!(
            (t.messages, t.unused, t.frames_missing, t.gap_count),
            (50, 0, 0, 0)
        );
        assert_eq!(t.nominal_period_s, Some(0.01));
    }
    // Through the array: b is mounted -y,-x,-z, its gyro in rad/s becomes deg/s.
    let description = ArrayDescription::from_toml(ARRAY, "two.toml").unwrap();
    let axes = description
        .body_axes_of(&raw, &Axis::ALL, "two.toml")
        .unwrap();
    let z = &axes[2];
    assert_eq!(z.gyro_names(), ["a", "b"]);
    let frame = z.frames().nth(7).unwrap();
    assert_eq!(frame.rates_dps[0], a.angular_velocity_rps[2].to_degrees());
    assert_eq!(frame.rates_dps[1], -b.angular_velocity_rps[2].to_degrees());
    let force = description.specific_force_of(&raw, "two.toml").unwrap();
    assert_eq!(force.per_imu_mps2[0][7], a.linear_acceleration_mps2);
    assert_eq!(
        force.per_imu_mps2[1][7],
        [-0.2, -0.1, -b.linear_acceleration_mps2[2]]
    );
}

#[test]
fn a_dropped_message_drops_its_frame_and_an_extra_one_joins_none() {
    let mut messages = interleaved(40);
    // /b loses its message of 0.20 s, and has a stray one 1 ms after its message of 0.30 s
    // (4 ms after /a's), which joins no frame.
    messages.retain(|&(topic, _, k)| !(topic == 1 && k == 1020));
    let extra_at = messages
        .iter()
        .position(|&(topic, _, k)| topic == 1 && k == 1030)
        .unwrap();
    let stamp = messages[extra_at].1 + 1_000_000;
    messages.insert(extra_at + 1, (1, stamp, 5000));
    let (raw, report) = read(&bag(&messages)).unwrap();
    assert_eq!(raw.len(), 39);
    let b = &report.topics[1];
    assert_eq!((b.messages, b.frames_missing, b.unused), (40, 1, 1));
    // The frame at 0.20 s is gone; the frame after it is at 0.21 s with /b's message 1021.
    assert_eq!(raw.time_s()[19], 0.19);
    assert_eq!(raw.time_s()[20], 0.21);
    assert_eq!(
        raw.frames().nth(20).unwrap().rates_dps[8],
        message(0, 1021).angular_velocity_rps[2]
    );
    // The nearest message wins: the 1 ms later one is not used at 0.30 s.
    assert_eq!(
        raw.frames().nth(29).unwrap().rates_dps[8],
        message(0, 1030).angular_velocity_rps[2]
    );
    let warnings = report.warnings().join("\n");
    assert!(warnings.contains("/b/imu: 1 frames dropped"), "{warnings}");
    assert!(
        warnings.contains("1 of 40 messages joined no frame"),
        "{warnings}"
    );
}

#[test]
fn a_gap_in_a_topic_is_reported_with_its_message_number() {
    let mut messages = interleaved(60);
    messages.retain(|&(_, _, k)| !(30..35).contains(&(k % 1000)));
    let (raw, report) = read(&bag(&messages)).unwrap();
    assert_eq!(raw.len(), 55);
    for t in &report.topics {
        assert_eq!(t.gap_count, 1, "{t:?}");
        assert_eq!(t.gaps[0].line, 31);
        assert!((t.gaps[0].to_s - t.gaps[0].from_s - 0.06).abs() < 1e-6);
    }
}

#[test]
fn a_truncated_bag_is_refused_saying_how_far_it_got() {
    let bytes = bag(&interleaved(200));
    for cut in [bytes.len() / 2, bytes.len() - 3, 5] {
        let err = read(&bytes[..cut]).unwrap_err();
        assert!(matches!(err, BagError::Mcap { .. }), "cut at {cut}: {err}");
        assert!(
            err.to_string().contains("not a complete MCAP file"),
            "{err}"
        );
    }
}

/// An MCAP writer in memory with the `sensor_msgs/msg/Imu` schema added: the writer and the
/// schema's id, for bags written by hand.
fn raw_writer() -> (mcap::Writer<Cursor<Vec<u8>>>, u16) {
    let mut w = mcap::Writer::new(Cursor::new(Vec::new())).unwrap();
    let imu = w
        .add_schema(
            "sensor_msgs/msg/Imu",
            "ros2msg",
            raig_io::bag::cdr::IMU_SCHEMA.as_bytes(),
        )
        .unwrap();
    (w, imu)
}

/// A bag whose `/b/imu` is written by hand with `schema` and `payload`s.
fn bag_with(schema: (&str, &str), payloads: &[(i64, Vec<u8>)]) -> Vec<u8> {
    let (mut w, imu) = raw_writer();
    let other = w.add_schema(schema.0, "ros2msg", b"").unwrap();
    let a = w
        .add_channel(imu, "/a/imu", "cdr", &BTreeMap::new())
        .unwrap();
    let b = w
        .add_channel(other, "/b/imu", schema.1, &BTreeMap::new())
        .unwrap();
    let mut payload = Vec::new();
    for (k, (stamp, data)) in payloads.iter().enumerate() {
        encode_imu(&message(*stamp, k), &mut payload).unwrap();
        let header = |channel_id| MessageHeader {
            channel_id,
            sequence: k as u32,
            log_time: *stamp as u64,
            publish_time: *stamp as u64,
        };
        w.write_to_known_channel(&header(a), &payload).unwrap();
        w.write_to_known_channel(&header(b), data).unwrap();
    }
    w.finish().unwrap();
    w.into_inner().into_inner()
}

fn imu_payload(stamp: i64, k: usize) -> Vec<u8> {
    let mut out = Vec::new();
    encode_imu(&message(stamp, k), &mut out).unwrap();
    out
}

#[test]
fn a_topic_of_another_type_or_encoding_is_refused_naming_it() {
    let payloads = vec![(1_000, vec![1, 2, 3])];
    let err = read(&bag_with(("std_msgs/msg/String", "cdr"), &payloads)).unwrap_err();
    let text = err.to_string();
    assert!(matches!(err, BagError::WrongType { .. }), "{text}");
    assert!(
        text.contains("topic `/b/imu` holds `std_msgs/msg/String`"),
        "{text}"
    );
    let err = read(&bag_with(("sensor_msgs/msg/Imu", "json"), &payloads)).unwrap_err();
    assert!(err.to_string().contains("encoded as `json`"), "{err}");
}

#[test]
fn a_payload_of_the_wrong_length_is_refused_with_topic_and_message_number() {
    let mut payloads: Vec<(i64, Vec<u8>)> = (0..5)
        .map(|k| (1_000 + k * 10, imu_payload(1_000 + k * 10, k as usize)))
        .collect();
    payloads[3].1.truncate(100);
    let err = read(&bag_with(("sensor_msgs/msg/Imu", "cdr"), &payloads)).unwrap_err();
    match &err {
        BagError::Message {
            topic,
            index,
            what: MessageFault::Cdr(raig_io::bag::cdr::CdrError::Length { found, .. }),
            ..
        } => assert_eq!((topic.as_str(), *index, *found), ("/b/imu", 4, 100)),
        other => panic!("{other}"),
    }
    assert!(
        err.to_string()
            .contains("topic `/b/imu`, message 4: a CDR payload of 100 bytes")
    );
}

#[test]
fn stamps_that_do_not_increase_and_readings_that_are_not_finite_are_refused() {
    let mut payloads: Vec<(i64, Vec<u8>)> = (0..6)
        .map(|k| (1_000 + k * 10, imu_payload(1_000 + k * 10, k as usize)))
        .collect();
    payloads[4].1 = imu_payload(1_020, 4);
    let err = read(&bag_with(("sensor_msgs/msg/Imu", "cdr"), &payloads)).unwrap_err();
    assert!(
        matches!(
            &err,
            BagError::Message {
                index: 5,
                what: MessageFault::Stamp {
                    stamp_ns: 1_020,
                    previous_ns: 1_030
                },
                ..
            }
        ),
        "{err}"
    );
    let mut m = message(1_040, 4);
    m.linear_acceleration_mps2[1] = f64::NAN;
    encode_imu(&m, &mut payloads[4].1).unwrap();
    let err = read(&bag_with(("sensor_msgs/msg/Imu", "cdr"), &payloads)).unwrap_err();
    assert!(
        err.to_string()
            .contains("topic `/b/imu`, message 5: linear_acceleration.y is NaN"),
        "{err}"
    );
}

#[test]
fn a_topic_the_bag_lacks_is_refused_naming_the_key_and_the_topics_present() {
    let bytes = bag_of(
        &["/a/imu", "/c/imu"],
        &[(0, 10, 0)],
        Default::default(),
        None,
    );
    let err = read(&bytes).unwrap_err();
    let text = err.to_string();
    assert!(
        text.starts_with("two.toml: `imu `b`.topic` names topic `/b/imu`, which "),
        "{text}"
    );
    assert!(
        text.ends_with("t.mcap does not have; its topics: /a/imu, /c/imu"),
        "{text}"
    );
    // A channel without messages is refused too.
    let err = read(&bag(&[(0, 10, 0)])).unwrap_err();
    assert!(
        err.to_string().contains("topic `/b/imu` has no messages"),
        "{err}"
    );
}

#[test]
fn info_lists_every_channel_once_with_counts_and_rates() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("t.mcap");
    std::fs::write(&path, bag(&interleaved(101))).unwrap();
    let info = bag_info(&path).unwrap();
    assert_eq!(info.channels.len(), 2);
    for c in &info.channels {
        assert_eq!(c.message_type, "sensor_msgs/msg/Imu");
        assert_eq!(c.messages, 101);
        assert!((c.rate_hz.unwrap() - 100.0).abs() < 1e-9, "{c:?}");
        assert_eq!((c.gap_count, c.not_increasing), (0, 0));
    }
}

#[test]
fn array_files_with_topics_are_checked_naming_the_imu_and_key() {
    let bad = [
        (
            "[[imu]]\nname = \"a\"\ntopic = \"/a\"\ngyro = { z = \"g\" }\n",
            "imu `a`.gyro",
        ),
        (
            "[[imu]]\nname = \"a\"\ntopic = \"/a\"\nscale = 2.0\n",
            "imu `a`.scale",
        ),
        (
            "[[imu]]\nname = \"a\"\ntopic = \"/a\"\n[[imu]]\nname = \"b\"\ntopic = \"/a\"\n",
            "imu `b`.topic",
        ),
        (
            "[[imu]]\nname = \"a\"\ntopic = \"/a\"\n[[imu]]\nname = \"b\"\ngyro = { z = \"g\" }\n",
            "imu `b`.topic",
        ),
        (
            "truth_heading = \"h\"\n[[imu]]\nname = \"a\"\ntopic = \"/a\"\n",
            "truth_heading",
        ),
        ("[[imu]]\nname = \"a\"\ntopic = \" \"\n", "imu `a`.topic"),
    ];
    for (text, key) in bad {
        let err = ArrayDescription::from_toml(text, "bad.toml")
            .unwrap_err()
            .to_string();
        assert!(err.contains(key), "{key}: {err}");
    }
    let ok = ArrayDescription::from_toml(ARRAY, "two.toml").unwrap();
    assert_eq!(ok.imus[1].topic.as_deref(), Some("/b/imu"));
    assert_eq!(ok.imus[1].scale_to_dps, 1f64.to_degrees());
}

#[test]
fn every_compression_and_thread_count_reads_the_same_frames() {
    // Chunks of 8 KiB: hundreds of them (3.6 MB of messages), so that at every thread count
    // the reader goes through many batches, each decoded while the one before is handed over.
    let messages = interleaved(5000);
    let mut first: Option<raig_core::Recording> = None;
    for compression in [
        raig_io::bag::BagCompression::Zstd,
        raig_io::bag::BagCompression::Lz4,
        raig_io::bag::BagCompression::None,
    ] {
        let bytes = bag_of(&["/a/imu", "/b/imu"], &messages, compression, Some(8 << 10));
        let info = {
            let dir = tempfile::tempdir().unwrap();
            let path = dir.path().join("t.mcap");
            std::fs::write(&path, &bytes).unwrap();
            bag_info(&path).unwrap()
        };
        assert_eq!(info.channels.len(), 2);
        assert!(info.channels.iter().all(|c| c.messages == 5000));
        for threads in [1, 2, 3] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let (raw, report) = pool.install(|| read(&bytes)).unwrap();
            assert_eq!(report.frames, 5000, "{compression:?}, {threads} threads");
            match &first {
                None => first = Some(raw),
                Some(f) => {
                    assert_eq!(f.time_s(), raw.time_s(), "{compression:?}, {threads}");
                    assert_eq!(f.rates_dps(), raw.rates_dps(), "{compression:?}, {threads}");
                }
            }
        }
    }
}

#[test]
fn a_chunk_whose_records_do_not_match_its_crc_is_refused_naming_it() {
    let mut bytes = bag_of(
        &["/a/imu", "/b/imu"],
        &interleaved(100),
        raig_io::bag::BagCompression::None,
        None,
    );
    // A byte of a message payload, inside the (uncompressed) first chunk: its last float.
    let payload = imu_payload(0, 0);
    let tail = &payload[payload.len() - 8..];
    let at = bytes
        .windows(8)
        .position(|w| w == tail)
        .expect("the first message's last float is in the file");
    bytes[at] ^= 1;
    let err = read(&bytes).unwrap_err();
    assert!(
        matches!(&err, BagError::Chunk { chunk: 1, .. }) && err.to_string().contains("CRC"),
        "{err}"
    );
}

#[test]
fn a_driver_that_leaves_header_stamps_empty_is_read_by_log_time() {
    // Both topics' headers say 0; the recorder's log times step by 10 ms.
    let (mut w, schema) = raw_writer();
    let channels =
        ["/a/imu", "/b/imu"].map(|t| w.add_channel(schema, t, "cdr", &BTreeMap::new()).unwrap());
    for k in 0..40u64 {
        for (i, &channel_id) in channels.iter().enumerate() {
            let log_time = 5_000_000_000 + k * 10_000_000 + i as u64 * 1_000_000;
            let header = MessageHeader {
                channel_id,
                sequence: k as u32,
                log_time,
                publish_time: log_time,
            };
            w.write_to_known_channel(&header, &imu_payload(0, k as usize))
                .unwrap();
        }
    }
    w.finish().unwrap();
    let bytes = w.into_inner().into_inner();
    let err = read(&bytes).unwrap_err();
    assert!(
        matches!(
            &err,
            BagError::Message {
                index: 2,
                what: MessageFault::Stamp { .. },
                ..
            }
        ),
        "{err}"
    );
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("t.mcap");
    std::fs::write(&path, &bytes).unwrap();
    let by_log = format!("stamps = \"log-time\"\n{ARRAY}");
    let description = ArrayDescription::from_toml(&by_log, "two.toml").unwrap();
    let (raw, report) = read_bag(&path, &description, "two.toml").unwrap();
    assert_eq!(raw.len(), 40);
    assert_eq!(report.start_stamp_ns, 5_000_000_000);
    assert_eq!(raw.time_s()[39], 0.39);
    assert!(report.method_line().contains("log-time stamps of /a/imu"));
    // `stamps` belongs to topics.
    let err = ArrayDescription::from_toml(
        "stamps = \"log-time\"\n[[imu]]\nname = \"a\"\ngyro = { z = \"g\" }\n",
        "c.toml",
    )
    .unwrap_err();
    assert!(err.to_string().contains("stamps"), "{err}");
}
