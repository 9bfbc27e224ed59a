//! Array files: the MIMU4444's raw capture read through its mounting equals the board-frame
//! file; identity mountings equal the column flags bit for bit; general mountings rotate
//! readings; bad arrays are refused naming the IMU and key.

use std::path::{Path, PathBuf};

use raig_core::attitude::Axis;
use raig_io::{ArrayDescription, ColumnSelection, read_csv};

#[path = "support/shared_data.rs"]
mod support;
use support::shared_data;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn array(text: &str) -> Result<ArrayDescription, String> {
    ArrayDescription::from_toml(text, "test.toml").map_err(|e| e.to_string())
}

#[test]
fn the_mimu4444_raw_capture_through_its_underside_mounting_is_the_board_frame_file() {
    let dir = shared_data().join("real/mimu4444-array");
    let raw = ArrayDescription::load(&repo().join("arrays/mimu4444-raw.toml")).unwrap();
    let board = ArrayDescription::load(&repo().join("arrays/mimu4444-board.toml")).unwrap();
    let (from_raw, _) = raw
        .read_body_axes(&dir.join("exp1-raw.csv"), &Axis::ALL, "raw")
        .unwrap();
    let (from_board, _) = board
        .read_body_axes(&dir.join("exp1.csv"), &Axis::ALL, "board")
        .unwrap();
    for (axis, (a, b)) in Axis::ALL.iter().zip(from_raw.iter().zip(&from_board)) {
        assert_eq!(a.n_gyros(), 8);
        assert_eq!(a.len(), 37_439, "body {axis}");
        assert_eq!(a.time_s(), b.time_s());
        // A signed column scaled once: the same numbers exactly.
        assert_eq!(a.rates_dps(), b.rates_dps(), "body {axis}");
    }
    // The underside really is turned: imu1's raw z is minus its board z.
    let (raw_z, _) = read_csv(
        &dir.join("exp1-raw.csv"),
        &ColumnSelection {
            gyros: vec!["imu1_gz".into()],
            scale: raw.imus[1].scale_to_dps,
            ..ColumnSelection::default()
        },
    )
    .unwrap();
    let board_z = &from_board[2];
    let moving = (0..board_z.len())
        .find(|&k| board_z.frame(k).rates_dps[1].abs() > 5.0)
        .unwrap();
    assert_eq!(
        raw_z.frame(moving).rates_dps[0],
        -board_z.frame(moving).rates_dps[1]
    );
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn identity_mountings_read_what_the_column_flags_read_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let mut csv = String::from("t_s,a_x,a_z,b_z,truth\n");
    for k in 0..200 {
        let t = k as f64 * 0.01;
        csv.push_str(&format!(
            "{t},{},{},{},{}\n",
            (t * 7.3).sin() * 3.1,
            (t * 1.7).cos() * 101.3 + 0.1,
            -17.0 + t * t,
            t * 0.37
        ));
    }
    let input = write(dir.path(), "in.csv", &csv);
    let description = array(
        r#"
scale = 0.0174533
truth_rate = { z = "truth" }
[[imu]]
name = "a"
gyro = { x = "a_x", z = "a_z" }
[[imu]]
name = "b"
gyro = { z = "b_z" }
rpy_deg = [0, 0, 0]
"#,
    )
    .unwrap();
    let (axes, _) = description
        .read_body_axes(&input, &[Axis::Z], "test.toml")
        .unwrap();
    let (flags, _) = read_csv(
        &input,
        &ColumnSelection {
            gyros: vec!["a_z".into(), "b_z".into()],
            scale: 0.0174533,
            truth_rate: Some("truth".into()),
            ..ColumnSelection::default()
        },
    )
    .unwrap();
    assert_eq!(axes[0].time_s(), flags.time_s());
    assert_eq!(axes[0].rates_dps(), flags.rates_dps());
    assert_eq!(axes[0].truth_rate_dps(), flags.truth_rate_dps());
    // Body x: only `a` has an x column.
    let plan = description.plan(Axis::X);
    assert_eq!(plan.sources.len(), 1);
    assert!(plan.absent[0].1.contains("x column"), "{:?}", plan.absent);
}

#[test]
fn a_general_mounting_rotates_the_readings() {
    let dir = tempfile::tempdir().unwrap();
    let input = write(dir.path(), "in.csv", "t_s,x,y,z\n0,1,2,3\n0.01,-4,0.5,10\n");
    // Turned 30 degrees about z: body x = cos30 x - sin30 y, body y = sin30 x + cos30 y.
    let description = array(
        r#"
[[imu]]
name = "tilted"
gyro = { x = "x", y = "y", z = "z" }
rpy_deg = [0, 0, 30]
position_m = [0.01, 0, 0]
"#,
    )
    .unwrap();
    let (axes, _) = description
        .read_body_axes(&input, &Axis::ALL, "test.toml")
        .unwrap();
    let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
    for (k, [x, y, z]) in [[1.0, 2.0, 3.0], [-4.0, 0.5, 10.0]].into_iter().enumerate() {
        approx::assert_relative_eq!(
            axes[0].frame(k).rates_dps[0],
            c * x - s * y,
            epsilon = 1e-12
        );
        approx::assert_relative_eq!(
            axes[1].frame(k).rates_dps[0],
            s * x + c * y,
            epsilon = 1e-12
        );
        assert_eq!(axes[2].frame(k).rates_dps[0], z);
    }
    let text = description.describe(&description.plan(Axis::X));
    assert!(text.contains("+0.866025 * x + -0.500000 * y"), "{text}");
}

#[test]
fn bad_arrays_are_refused_naming_the_imu_and_key() {
    let imu = |extra: &str| {
        format!("[[imu]]\nname = \"a\"\ngyro = {{ x = \"ax\", y = \"ay\", z = \"az\" }}\n{extra}\n")
    };
    let cases = [
        (
            imu("matrix = [[1, 0, 0], [0, 1, 0], [0, 0, -1]]"),
            "imu `a`.matrix",
            "determinant",
        ),
        (
            imu("matrix = [[1, 0.2, 0], [0, 1, 0], [0, 0, 1]]"),
            "imu `a`.matrix",
            "rotation matrix",
        ),
        (imu("axes = \"x,x,z\""), "imu `a`.axes", "twice"),
        (imu("axes = \"x,y\""), "imu `a`.axes", "three signed axes"),
        (imu("scale = 0"), "imu `a`.scale", "positive"),
        (
            imu("quaternion = [1, 0, 0, 0.5]"),
            "imu `a`.quaternion",
            "unit quaternion",
        ),
        (
            imu("axes = \"x,y,z\"\nrpy_deg = [0, 0, 0]"),
            "imu `a`.rpy_deg",
            "one mounting form",
        ),
        (
            format!(
                "{}[[imu]]\nname = \"b\"\ngyro = {{ z = \"az\" }}\n",
                imu("")
            ),
            "imu `b`.gyro.z",
            "`imu `a`.gyro.z` already names",
        ),
        (
            format!(
                "{}[[imu]]\nname = \"a\"\ngyro = {{ z = \"bz\" }}\n",
                imu("")
            ),
            "imu[1].name",
            "no other IMU has",
        ),
        (imu("wobble = 3"), "wobble", "unknown field"),
        (imu("enabled = false"), "imu", "enabled = true"),
        (
            "[[imu]]\nname = \"c\"\ngyro = {}\n".to_string(),
            "imu `c`.gyro",
            "at least one gyro column",
        ),
        (format!("scale = -2\n{}", imu("")), "scale", "positive"),
    ];
    for (text, key, what) in cases {
        let message = array(&text).unwrap_err();
        assert!(
            message.contains(key) && message.contains(what),
            "expected `{key}` and `{what}` in: {message}\n{text}"
        );
    }
    // Unknown columns are named with the key that names them, on reading.
    let dir = tempfile::tempdir().unwrap();
    let input = write(dir.path(), "in.csv", "t_s,ax,ay,az\n0,1,2,3\n");
    let description = array(&format!(
        "{}[[imu]]\nname = \"b\"\ngyro = {{ z = \"bz\" }}\n",
        imu("")
    ))
    .unwrap();
    let e = description
        .read_body_axes(&input, &[Axis::Z], "test.toml")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("imu `b`.gyro.z") && e.contains("`bz`") && e.contains("ax"),
        "{e}"
    );
    // A body axis no IMU can give.
    let z_only = array("[[imu]]\nname = \"g\"\ngyro = { z = \"az\" }\n").unwrap();
    let e = z_only
        .read_body_axes(&input, &[Axis::X], "test.toml")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("body axis x") && e.contains("g body x needs its x column"),
        "{e}"
    );
}

/// Bad accelerometer declarations are refused naming the IMU and key: a missing axis, a scale
/// of 0, a scale without an accelerometer, a column another key claims, a position that is
/// not three numbers, and an accelerometer mounting that is not a rotation (it is the gyro's).
#[test]
fn bad_accelerometers_are_refused_naming_the_imu_and_key() {
    let imu = |extra: &str| {
        format!("[[imu]]\nname = \"a\"\ngyro = {{ x = \"gx\", y = \"gy\", z = \"gz\" }}\n{extra}\n")
    };
    let cases = [
        (
            imu("accel = { x = \"ax\", y = \"ay\" }"),
            "imu `a`.accel.z",
            "a column for each of x, y and z",
        ),
        (
            imu("accel = { x = \"ax\", y = \"ay\", z = \"az\" }\naccel_scale = 0"),
            "imu `a`.accel_scale",
            "positive",
        ),
        (
            imu("accel_scale = 9.80665"),
            "imu `a`.accel_scale",
            "an accelerometer to scale",
        ),
        (
            imu("accel = { x = \"ax\", y = \"ay\", z = \"gz\" }"),
            "imu `a`.accel.z",
            "`imu `a`.gyro.z` already names",
        ),
        (
            imu("accel = { x = \"ax\", y = \"ay\", z = \"az\" }\nposition_m = [0.1, 0.2]"),
            "position_m",
            "3",
        ),
        (
            imu(
                "accel = { x = \"ax\", y = \"ay\", z = \"az\" }\nmatrix = [[1, 0, 0], [0, 1, 0], [0, 0, -1]]",
            ),
            "imu `a`.matrix",
            "determinant",
        ),
        (
            format!(
                "accel_scale = -1\n{}",
                imu("accel = { x = \"ax\", y = \"ay\", z = \"az\" }")
            ),
            "accel_scale",
            "positive",
        ),
    ];
    for (text, key, expected) in cases {
        let err = array(&text).expect_err(&text);
        assert!(
            err.contains(key) && err.contains(expected),
            "{text}\n=> {err}"
        );
    }
    let ok = array(&imu("accel = { x = \"ax\", y = \"ay\", z = \"az\" }")).unwrap();
    assert!(ok.has_accelerometers());
    assert!(!array(&imu("")).unwrap().has_accelerometers());
}

/// The MIMU4444 accelerometers: the raw capture through the underside mountings gives the board
/// frame file's readings, bit for bit (the accelerometers are mounted as the gyros), their mean
/// at rest is 1 g, a missing column is named by its key, and an array without accelerometers
/// says so.
#[test]
fn the_mimu4444_accelerometers_through_their_mountings_are_the_board_frame() {
    let data = shared_data().join("real/mimu4444-array");
    let load = |name: &str| ArrayDescription::load(&repo().join("arrays").join(name)).unwrap();
    let (board, _) = load("mimu4444-board.toml")
        .read_specific_force(&data.join("exp1.csv"), "mimu4444-board.toml")
        .unwrap();
    let (raw, _) = load("mimu4444-raw.toml")
        .read_specific_force(&data.join("exp1-raw.csv"), "mimu4444-raw.toml")
        .unwrap();
    assert_eq!(board.imus.len(), 8);
    assert_eq!(board.time_s, raw.time_s);
    assert_eq!(board.per_imu_mps2, raw.per_imu_mps2);
    assert_eq!(board.mean_mps2, raw.mean_mps2);
    // Read with the body axes in one pass: the same force and the same axes, bit for bit.
    let description = load("mimu4444-board.toml");
    let (axes, together, _) = description
        .read_body_axes_with_force(&data.join("exp1.csv"), &Axis::ALL, "mimu4444-board.toml")
        .unwrap();
    let (apart, _) = description
        .read_body_axes(&data.join("exp1.csv"), &Axis::ALL, "mimu4444-board.toml")
        .unwrap();
    assert_eq!(together, board);
    assert_eq!(axes.len(), 3);
    for (a, b) in axes.iter().zip(&apart) {
        assert_eq!(a.rates_dps(), b.rates_dps());
        assert_eq!(a.time_s(), b.time_s());
        assert_eq!(a.gyro_names(), b.gyro_names());
    }
    // The first second is at rest: the mean specific force is gravity, within the
    // accelerometers' calibration (a few percent).
    let norm = |v: &[f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    let rest: Vec<f64> = board.mean_mps2[..60].iter().map(norm).collect();
    let g = rest.iter().sum::<f64>() / rest.len() as f64;
    assert!((g - 9.80665).abs() < 0.3, "{g} m/s^2 at rest");
    // Each IMU is the board's columns times the count scale.
    let selection = ColumnSelection {
        gyros: vec!["imu3_ax".into(), "imu3_ay".into(), "imu3_az".into()],
        scale: 9.80665 / 2048.0,
        ..ColumnSelection::default()
    };
    let (columns, _) = read_csv(&data.join("exp1.csv"), &selection).unwrap();
    for (k, f) in columns.frames().take(100).enumerate() {
        assert_eq!(&board.per_imu_mps2[3][k][..], f.rates_dps, "sample {k}");
    }

    // The same columns already in memory (as Python's block): the same force, bit for bit.
    let names: Vec<String> = (0..8)
        .flat_map(|k| ["x", "y", "z"].map(|a| format!("imu{k}_a{a}")))
        .collect();
    let (unscaled, _) = read_csv(
        &data.join("exp1.csv"),
        &ColumnSelection {
            gyros: names,
            ..ColumnSelection::default()
        },
    )
    .unwrap();
    let in_memory = load("mimu4444-board.toml")
        .specific_force_of(&unscaled, "mimu4444-board.toml")
        .unwrap();
    assert_eq!(in_memory, board);

    let dir = std::env::temp_dir().join(format!("raig-accel-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = write(
        &dir,
        "missing.toml",
        "[[imu]]\nname = \"imu3\"\ngyro = { z = \"imu3_gz\" }\naccel = { x = \"imu3_ax\", y = \"imu3_ay\", z = \"imu3_aw\" }\n",
    );
    let err = ArrayDescription::load(&path)
        .unwrap()
        .read_specific_force(&data.join("exp1.csv"), "missing.toml")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("`imu `imu3`.accel.z` names column `imu3_aw`"),
        "{err}"
    );
    let path = write(
        &dir,
        "none.toml",
        "[[imu]]\nname = \"imu3\"\ngyro = { z = \"imu3_gz\" }\n",
    );
    let err = ArrayDescription::load(&path)
        .unwrap()
        .read_specific_force(&data.join("exp1.csv"), "none.toml")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("no enabled IMU declares an accelerometer"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// The array file's `sampling`: the logger's rule, read as given (BROAD's says
/// `interval-mean`), absent when not given, and a value that is neither rule refused naming
/// the key and both rules.
#[test]
fn the_sampling_key_is_read_and_checked() {
    let imu = "[[imu]]\nname = \"a\"\ngyro = { z = \"g\" }\n";
    let with = array(&format!("sampling = \"interval-mean\"\n{imu}")).unwrap();
    assert_eq!(with.sampling, Some(raig_core::RateSampling::IntervalMean));
    assert_eq!(array(imu).unwrap().sampling, None);
    let broad = ArrayDescription::load(&repo().join("arrays/broad.toml")).unwrap();
    assert_eq!(broad.sampling, Some(raig_core::RateSampling::IntervalMean));
    let e = array(&format!("sampling = \"trapezoid\"\n{imu}")).unwrap_err();
    assert!(
        e.contains("sampling") && e.contains("instantaneous") && e.contains("interval-mean"),
        "{e}"
    );
}
