//! Integration tests of raig-io's CSV reader and writer: every bad input named in the
//! foundation issue, the bit-exact round trip, a golden file of the written format, and the two
//! real recordings in `shared/data`.

use std::io::Cursor;
use std::path::PathBuf;

use proptest::prelude::*;
use raig_core::{Metadata, Recording};
use raig_io::{ColumnSelection, CsvError, read_csv, read_csv_from, write_csv_to};

fn read(text: &str, columns: &ColumnSelection) -> Result<Recording, CsvError> {
    read_csv_from(Cursor::new(text.as_bytes()), "in.csv", columns).map(|(r, _)| r)
}

fn err(text: &str, columns: &ColumnSelection) -> String {
    read(text, columns).unwrap_err().to_string()
}

fn gyros(patterns: &[&str]) -> ColumnSelection {
    ColumnSelection {
        gyros: patterns.iter().map(|s| s.to_string()).collect(),
        ..ColumnSelection::default()
    }
}

#[test]
fn selects_columns_by_name_and_glob_and_scales() {
    let text = "t_s,imu0_gx,imu0_gz,imu1_gx,imu1_gz,truth\n0,1,2,3,4,5\n0.5,10,20,30,40,50\n";
    let columns = ColumnSelection {
        gyros: vec!["imu*_gz".into()],
        scale: 0.5,
        truth_rate: Some("truth".into()),
        ..ColumnSelection::default()
    };
    let rec = read(text, &columns).unwrap();
    assert_eq!(
        rec.gyro_names(),
        &["imu0_gz".to_string(), "imu1_gz".to_string()]
    );
    assert_eq!(rec.frame(1).rates_dps, &[10.0, 20.0]);
    assert_eq!(rec.truth_rate_dps().unwrap(), &[2.5, 25.0]);
    assert_eq!(rec.metadata().scale_to_dps, 0.5);
    // No --gyros: every column but time and truth.
    let rec = read(
        text,
        &ColumnSelection {
            truth_rate: Some("truth".into()),
            ..ColumnSelection::default()
        },
    )
    .unwrap();
    assert_eq!(rec.n_gyros(), 4);
}

#[test]
fn raigs_own_truth_columns_are_truth_without_naming_them() {
    // `raig simulate`'s columns, plus a three-axis truth quaternion: none of them is a gyro.
    let text = "t_s,g00,g01,truth_rate_dps,truth_heading_deg,truth_q_w\n\
                0,1,2,3,4,1\n0.5,10,20,30,40,1\n";
    let rec = read(text, &ColumnSelection::default()).unwrap();
    assert_eq!(rec.gyro_names(), &["g00".to_string(), "g01".to_string()]);
    assert_eq!(rec.truth_rate_dps().unwrap(), &[3.0, 30.0]);
    assert_eq!(rec.truth_heading_deg().unwrap(), &[4.0, 40.0]);
    // A truth named on the command line wins; the other one still defaults.
    let rec = read(
        text,
        &ColumnSelection {
            gyros: vec!["g00".into()],
            truth_rate: Some("g01".into()),
            ..ColumnSelection::default()
        },
    )
    .unwrap();
    assert_eq!(rec.truth_rate_dps().unwrap(), &[2.0, 20.0]);
    assert_eq!(rec.truth_heading_deg().unwrap(), &[4.0, 40.0]);
    // Asked for by name, a truth_* column is a gyro, the truth columns too; a glob leaves
    // the truth columns to the truth.
    let rec = read(text, &gyros(&["truth_q_w"])).unwrap();
    assert_eq!(rec.frame(1).rates_dps, &[1.0]);
    let rec = read(text, &gyros(&["truth_heading_deg"])).unwrap();
    assert_eq!(rec.frame(1).rates_dps, &[40.0]);
    assert!(rec.truth_heading_deg().is_none());
    assert_eq!(rec.truth_rate_dps().unwrap(), &[3.0, 30.0]);
    let rec = read(text, &gyros(&["*"])).unwrap();
    assert_eq!(rec.n_gyros(), 3, "g00, g01, truth_q_w");
}

#[test]
fn empty_file() {
    let text = err("", &ColumnSelection::default());
    assert!(text.contains("in.csv") && text.contains("empty"), "{text}");
}

#[test]
fn header_without_rows() {
    let text = err("t_s,g0\n", &ColumnSelection::default());
    assert!(
        text.contains("in.csv") && text.contains("no data rows"),
        "{text}"
    );
}

#[test]
fn missing_time_column() {
    let text = err("time,g0\n0,1\n", &ColumnSelection::default());
    assert!(text.contains("in.csv, line 1"), "{text}");
    assert!(
        text.contains("`t_s`") && text.contains("time column"),
        "{text}"
    );
    assert!(text.contains("time, g0"), "lists the header: {text}");
}

#[test]
fn missing_truth_column() {
    let columns = ColumnSelection {
        truth_heading: Some("yaw".into()),
        ..ColumnSelection::default()
    };
    let text = err("t_s,g0\n0,1\n", &columns);
    assert!(text.contains("line 1") && text.contains("`yaw`"), "{text}");
}

#[test]
fn duplicate_column() {
    let text = err("t_s,g0,g1,g0\n0,1,2,3\n", &ColumnSelection::default());
    assert!(text.contains("in.csv, line 1"), "{text}");
    assert!(
        text.contains("`g0` appears twice (columns 2 and 4)"),
        "{text}"
    );
}

#[test]
fn glob_matching_nothing() {
    let text = err("t_s,g0\n0,1\n", &gyros(&["imu*_gz"]));
    assert!(
        text.contains("line 1") && text.contains("`imu*_gz` matches no column"),
        "{text}"
    );
}

#[test]
fn invalid_glob() {
    let text = err("t_s,g0\n0,1\n", &gyros(&["imu[_gz"]));
    assert!(text.contains("`imu[_gz` is not a valid glob"), "{text}");
}

#[test]
fn non_numeric_field() {
    let text = err(
        "t_s,g0,g1\n0,1,2\n0.01,1,abc\n",
        &ColumnSelection::default(),
    );
    assert!(text.contains("in.csv, line 3, column 3 (`g1`)"), "{text}");
    assert!(text.contains("`abc` is not a number"), "{text}");
}

#[test]
fn empty_field() {
    let text = err("t_s,g0,g1\n0,1,\n", &ColumnSelection::default());
    assert!(text.contains("line 2, column 3 (`g1`)"), "{text}");
}

#[test]
fn nan_and_inf() {
    for bad in ["NaN", "inf", "-inf"] {
        let text = err(
            &format!("t_s,g0\n0,1\n0.01,{bad}\n"),
            &ColumnSelection::default(),
        );
        assert!(text.contains("line 3, column 2 (`g0`)"), "{text}");
        assert!(text.contains("is not finite"), "{text}");
    }
    let text = err("t_s,g0\nnan,1\n", &ColumnSelection::default());
    assert!(text.contains("line 2, column 1 (`t_s`)"), "{text}");
}

#[test]
fn ragged_rows() {
    let text = err("t_s,g0,g1\n0,1,2\n0.01,1\n", &ColumnSelection::default());
    assert!(text.contains("in.csv, line 3: 2 fields"), "{text}");
    assert!(text.contains("header has 3 columns"), "{text}");
    let text = err("t_s,g0\n0,1\n0.01,1,2\n", &ColumnSelection::default());
    assert!(text.contains("line 3: 3 fields"), "{text}");
}

#[test]
fn non_increasing_timestamps() {
    let text = err("t_s,g0\n0,1\n0.02,1\n0.02,1\n", &ColumnSelection::default());
    assert!(text.contains("in.csv, line 4"), "{text}");
    assert!(
        text.contains("not after the previous row's 0.02 s"),
        "{text}"
    );
    let text = err("t_s,g0\n0,1\n-1,1\n", &ColumnSelection::default());
    assert!(text.contains("line 3"), "{text}");
}

#[test]
fn bad_scale() {
    for scale in [0.0, -1.0, f64::NAN] {
        let columns = ColumnSelection {
            scale,
            ..ColumnSelection::default()
        };
        assert!(err("t_s,g0\n0,1\n", &columns).contains("--scale"));
    }
}

#[test]
fn gaps_are_reported_not_filled() {
    let text = "t_s,g0\n0,1\n0.01,1\n0.02,1\n0.05,1\n0.06,1\n";
    let (rec, report) = read_csv_from(
        Cursor::new(text.as_bytes()),
        "in.csv",
        &ColumnSelection::default(),
    )
    .unwrap();
    assert_eq!(rec.len(), 5, "every row kept");
    assert_eq!(report.gaps.len(), 1);
    assert_eq!(report.gaps[0].line, 5);
    assert!(report.gaps[0].to_string().contains("line 5"));
}

/// Gaps anywhere in a file (the reader looks for them in two halves at once: either side of
/// the middle step, and on it) are reported in file order with their lines, blank lines
/// counted.
#[test]
fn gaps_in_both_halves_are_reported_in_order_with_their_lines() {
    let rows = 101;
    // A gap of 0.1 s before these rows: the middle step (row 50 to 51) and both sides of it.
    let gap_before = [11, 50, 51, 52, 90];
    let mut text = String::from("t_s,g0\n");
    let (mut line, mut t) = (1u64, 0.0f64);
    let mut expected = Vec::new();
    for row in 0..rows {
        if row == 70 {
            text.push('\n');
            line += 1;
        }
        let previous = t;
        if row > 0 {
            t += if gap_before.contains(&row) { 0.1 } else { 0.01 };
        }
        line += 1;
        if gap_before.contains(&row) {
            expected.push((line, previous, t));
        }
        text.push_str(&format!("{t:.2},1\n"));
    }
    let (rec, report) = read_csv_from(
        Cursor::new(text.as_bytes()),
        "in.csv",
        &ColumnSelection::default(),
    )
    .unwrap();
    assert_eq!(rec.len(), rows);
    let found: Vec<(u64, f64, f64)> = report
        .gaps
        .iter()
        .map(|g| (g.line, g.from_s, g.to_s))
        .collect();
    assert_eq!(found.len(), expected.len(), "{found:?}");
    for ((line, from, to), (want_line, want_from, want_to)) in found.iter().zip(&expected) {
        assert_eq!(line, want_line);
        assert!((from - want_from).abs() < 1e-9 && (to - want_to).abs() < 1e-9);
    }
    assert!(
        report
            .gaps
            .iter()
            .all(|g| g.nominal_period_s.to_bits() == rec.sample_period_s().unwrap().to_bits())
    );
}

#[test]
fn lines_stay_right_after_blank_lines() {
    let text = "t_s,g0\n0,1\n\n0.01,x\n";
    let text = err(text, &ColumnSelection::default());
    assert!(text.contains("line 4"), "{text}");
}

fn sample_recording(n: usize, frames: usize, truth: bool) -> Recording {
    let names = (0..n).map(|i| format!("g{i:02}")).collect();
    let mut rec = Recording::new(names, Metadata::default()).unwrap();
    for k in 0..frames {
        let t = k as f64 * 0.01 + 1e-7 * (k % 3) as f64;
        let rates: Vec<f64> = (0..n)
            .map(|i| ((k * 31 + i * 17) as f64).sin() * 3.7e-3 + i as f64 / 3.0)
            .collect();
        let (tr, th) = if truth {
            (Some((k as f64 * 0.1).cos() * 90.0), Some(k as f64 / 7.0))
        } else {
            (None, None)
        };
        rec.push_frame(t, &rates, tr, th).unwrap();
    }
    rec
}

fn round_trip(rec: &Recording) -> Recording {
    let mut bytes = Vec::new();
    write_csv_to(&mut bytes, rec).unwrap();
    let columns = ColumnSelection {
        truth_rate: rec.truth_rate_dps().map(|_| "truth_rate_dps".to_string()),
        truth_heading: rec
            .truth_heading_deg()
            .map(|_| "truth_heading_deg".to_string()),
        ..ColumnSelection::default()
    };
    read_csv_from(Cursor::new(bytes), "mem.csv", &columns)
        .unwrap()
        .0
}

fn bits(values: &[f64]) -> Vec<u64> {
    values.iter().map(|v| v.to_bits()).collect()
}

#[test]
fn round_trip_is_bit_exact() {
    for truth in [false, true] {
        let rec = sample_recording(5, 500, truth);
        let back = round_trip(&rec);
        assert_eq!(back.gyro_names(), rec.gyro_names());
        assert_eq!(bits(back.time_s()), bits(rec.time_s()));
        assert_eq!(bits(back.rates_dps()), bits(rec.rates_dps()));
        assert_eq!(
            back.truth_rate_dps().map(bits),
            rec.truth_rate_dps().map(bits)
        );
        assert_eq!(
            back.truth_heading_deg().map(bits),
            rec.truth_heading_deg().map(bits)
        );
    }
}

proptest! {
    #[test]
    fn any_finite_values_round_trip(values in proptest::collection::vec(proptest::num::f64::NORMAL | proptest::num::f64::SUBNORMAL | proptest::num::f64::ZERO, 3..60)) {
        let names = vec!["a".to_string(), "b".to_string(), "c".to_string()];
        let mut rec = Recording::new(names, Metadata::default()).unwrap();
        for (k, chunk) in values.chunks_exact(3).enumerate() {
            rec.push_frame(k as f64 * 0.5 - 3.0, chunk, None, None).unwrap();
        }
        prop_assume!(!rec.is_empty());
        let back = round_trip(&rec);
        prop_assert_eq!(bits(back.rates_dps()), bits(rec.rates_dps()));
        prop_assert_eq!(bits(back.time_s()), bits(rec.time_s()));
    }
}

#[test]
fn written_format_matches_golden_file() {
    let rec = sample_recording(3, 4, true);
    let mut bytes = Vec::new();
    write_csv_to(&mut bytes, &rec).unwrap();
    let golden = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/golden/recording.csv");
    if std::env::var_os("RAIG_BLESS").is_some() {
        std::fs::write(&golden, &bytes).unwrap();
    }
    let expected = std::fs::read_to_string(&golden).unwrap();
    assert_eq!(String::from_utf8(bytes).unwrap(), expected);
}

#[path = "support/shared_data.rs"]
mod support;
use support::shared_data;

#[test]
fn real_mimu4444_loads_by_glob_and_scale() {
    let path = shared_data().join("real/mimu4444-array/exp1.csv");
    let columns = ColumnSelection {
        gyros: vec!["imu*_gz".into()],
        scale: 1.0 / 16.4,
        ..ColumnSelection::default()
    };
    let (rec, report) = read_csv(&path, &columns).unwrap();
    assert_eq!(rec.len(), 37_439);
    assert_eq!(rec.n_gyros(), 8);
    assert_eq!(rec.gyro_names()[7], "imu7_gz");
    let rate = rec.sample_rate_hz().unwrap();
    assert!((rate - 62.5).abs() < 0.5, "{rate} Hz");
    assert_eq!(report.rows, 37_439);
    // Raw counts scaled into deg/s: the first reading of imu0_gz is -3 counts.
    assert_eq!(rec.frame(0).rates_dps[0], -3.0 / 16.4);
}

#[test]
fn real_adis16405_loads_by_name() {
    let path = shared_data().join("real/adis16405-static/session1.csv");
    let (rec, report) = read_csv(&path, &gyros(&["gz_dps"])).unwrap();
    assert_eq!(rec.len(), 1_000_000);
    assert_eq!(rec.n_gyros(), 1);
    assert!((rec.sample_rate_hz().unwrap() - 100.0).abs() < 1e-6);
    assert!((rec.duration_s() - 9999.99).abs() < 1e-6);
    assert!(
        report.gaps.is_empty(),
        "{:?}",
        &report.gaps[..report.gaps.len().min(3)]
    );
}

#[test]
fn lines_stay_right_with_crlf_endings() {
    let text = "t_s,g0\r\n0,1\r\n\r\n\r\n0.01,x\r\n";
    let text = err(text, &ColumnSelection::default());
    assert!(text.contains("line 5"), "{text}");
}

/// One home for the reading checks: the same recording with a gap in time and an implausible
/// reading, written as CSV and as `.npy`, reports the same gap (at the row after it: CSV file
/// line 5, `.npy` row 4) and the same reading.
#[test]
fn csv_and_npy_report_the_same_gaps_and_implausible_readings() {
    let mut recording = Recording::new(
        vec!["g0".into(), "g1".into()],
        Metadata {
            source: "test".into(),
            scale_to_dps: 1.0,
            extra: Default::default(),
        },
    )
    .unwrap();
    for (k, t) in [0.0, 0.01, 0.02, 0.05, 0.06, 0.07].into_iter().enumerate() {
        let g1 = if k == 4 { 5.0e5 } else { 0.5 };
        recording.push_frame(t, &[0.1, g1], None, None).unwrap();
    }
    let dir = std::env::temp_dir().join(format!("raig-io-checks-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut reports = Vec::new();
    for name in ["gap.csv", "gap.npy"] {
        let path = dir.join(name);
        raig_io::write_recording(&path, &recording).unwrap();
        let (_, report) = raig_io::read_recording(&path, &ColumnSelection::default()).unwrap();
        reports.push(report);
    }
    let (csv, npy) = (&reports[0], &reports[1]);
    assert_eq!(csv.gaps.len(), 1, "{:?}", csv.gaps);
    assert_eq!(npy.gaps.len(), 1, "{:?}", npy.gaps);
    assert_eq!((csv.gaps[0].line, npy.gaps[0].line), (5, 4));
    for report in [csv, npy] {
        assert_eq!((report.gaps[0].from_s, report.gaps[0].to_s), (0.02, 0.05));
        assert_eq!(report.implausible.count, 1);
        assert_eq!(report.implausible.listed[0].1, "g1");
        assert_eq!(report.implausible.listed[0].2, 5.0e5);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A gzip-compressed recording (BROAD's trials are shipped so) reads exactly as its plain
/// text: the same frames bit for bit and the same report, whole or streamed, and a file of
/// several gzip members as `zcat` reads it; a truncated one is an error naming the file.
#[test]
fn a_gzip_compressed_csv_reads_as_its_plain_text() {
    use flate2::Compression;
    use flate2::write::GzEncoder;
    use std::io::Write;
    let gz = |bytes: &[u8]| {
        let mut e = GzEncoder::new(Vec::new(), Compression::default());
        e.write_all(bytes).unwrap();
        e.finish().unwrap()
    };
    let mut text = String::from("t_s,g0,g1\n");
    for k in 0..5000 {
        let t = k as f64 * 0.01 + if k >= 3000 { 0.5 } else { 0.0 };
        text.push_str(&format!("{t},{},{}\n", (k as f64).sin(), -0.25 * k as f64));
    }
    let dir = tempfile::tempdir().unwrap();
    let plain = dir.path().join("r.csv");
    // The magic bytes decide, not the name: this one has no `.gz`.
    let packed = dir.path().join("r.csv.packed");
    let bytes = text.as_bytes();
    std::fs::write(&plain, bytes).unwrap();
    std::fs::write(&packed, gz(bytes)).unwrap();
    let columns = ColumnSelection::default();
    let (expected, expected_report) = read_csv(&plain, &columns).unwrap();
    // The same frames, bit for bit (the metadata names each file).
    let same = |got: &Recording| {
        got.gyro_names() == expected.gyro_names()
            && got.time_s() == expected.time_s()
            && got.rates_dps() == expected.rates_dps()
    };
    let (got, report) = read_csv(&packed, &columns).unwrap();
    assert!(same(&got));
    assert_eq!(report, expected_report);
    assert_eq!(report.gaps.len(), 1);
    // Two members, split inside a line.
    let members = dir.path().join("r2.csv.gz");
    let cut = bytes.len() / 2 + 3;
    let mut two = gz(&bytes[..cut]);
    two.extend(gz(&bytes[cut..]));
    std::fs::write(&members, two).unwrap();
    assert!(same(&read_csv(&members, &columns).unwrap().0));
    // Streamed frame by frame from the opened input.
    let input = raig_io::open_input(&packed).unwrap();
    assert!(input.compressed && input.bytes.is_none());
    let mut frames = raig_io::CsvFrames::new(input.reader, &input.origin, &columns, None).unwrap();
    let mut k = 0;
    while let Some(frame) = frames.next_frame().unwrap() {
        assert_eq!(frame.time_s.to_bits(), expected.time_s()[k].to_bits());
        assert_eq!(frame.rates_dps, expected.frame(k).rates_dps);
        k += 1;
    }
    assert_eq!(k, expected.len());
    // Truncated: an error that names the file, never a shorter recording.
    let truncated = dir.path().join("cut.csv.gz");
    let whole = gz(bytes);
    std::fs::write(&truncated, &whole[..whole.len() / 2]).unwrap();
    let message = read_csv(&truncated, &columns).unwrap_err().to_string();
    assert!(message.contains("cut.csv.gz"), "{message}");
}

/// Issue 44: input columns are read as plain numbers into the recording's inputs, never as
/// gyros (the default gyro set and a gyro glob skip them), unscaled, with no implausible-rate
/// warning for their values; a NaN input is refused with the file, the line and the column;
/// an input pattern that matches nothing names the header.
#[test]
fn input_columns_are_the_recording_s_inputs_never_gyros() {
    let text = "t_s,g0,g1,motors_on,wheel_ticks\n0,1,2,0,250000\n0.5,10,20,1,250100\n";
    let columns = ColumnSelection {
        inputs: vec!["motors_on".into(), "wheel_*".into()],
        scale: 0.5,
        ..ColumnSelection::default()
    };
    let (rec, report) = read_csv_from(Cursor::new(text.as_bytes()), "in.csv", &columns).unwrap();
    assert_eq!(rec.gyro_names(), &["g0".to_string(), "g1".to_string()]);
    assert_eq!(
        rec.input_names(),
        &["motors_on".to_string(), "wheel_ticks".to_string()]
    );
    assert_eq!(rec.frame(1).rates_dps, &[5.0, 10.0]);
    assert_eq!(rec.frame(0).inputs, &[0.0, 250000.0]);
    assert_eq!(rec.frame(1).inputs, &[1.0, 250100.0]);
    assert_eq!(report.gyro_columns, rec.gyro_names());
    assert_eq!(report.implausible.count, 0, "inputs are not gyro readings");
    assert_eq!(
        rec.metadata().extra["input_columns"],
        "motors_on,wheel_ticks"
    );
    assert_eq!(rec.metadata().extra["gyro_columns"], "g0,g1");
    // A gyro glob that would take an input leaves it to the inputs.
    let rec = read(
        text,
        &ColumnSelection {
            gyros: vec!["*".into()],
            inputs: vec!["motors_on".into()],
            ..ColumnSelection::default()
        },
    )
    .unwrap();
    assert_eq!(rec.n_gyros(), 3, "{:?}", rec.gyro_names());
    assert_eq!(rec.input_names(), &["motors_on".to_string()]);
    // The same through the csv crate's path (a quoted header).
    let quoted = text.replacen("motors_on", "\"motors_on\"", 1);
    let rec = read(&quoted, &columns).unwrap();
    assert_eq!(rec.frame(1).inputs, &[1.0, 250100.0]);
    for bad in ["NaN", "inf"] {
        let text = err(
            &format!("t_s,g0,motors_on\n0,1,0\n0.01,1,{bad}\n"),
            &ColumnSelection {
                inputs: vec!["motors_on".into()],
                ..ColumnSelection::default()
            },
        );
        assert!(
            text.contains("in.csv, line 3, column 3 (`motors_on`)"),
            "{text}"
        );
    }
    let text = err(
        "t_s,g0\n0,1\n",
        &ColumnSelection {
            inputs: vec!["motors_on".into()],
            ..ColumnSelection::default()
        },
    );
    assert!(
        text.contains("the input pattern `motors_on` matches no column")
            && text.contains("t_s, g0"),
        "{text}"
    );
}
