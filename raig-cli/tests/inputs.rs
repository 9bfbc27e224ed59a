//! Inputs that must not hurt: an output that is the input, interrupted writes, sizes beyond
//! any machine, values that pass a parser and mean nothing, and the messages for each (the
//! cases of the faults issue, each a test).

use std::path::{Path, PathBuf};
use std::process::Command;

mod common;
use common::{raig, temp_dir};

fn small_csv(dir: &Path) -> PathBuf {
    let path = dir.join("good.csv");
    let mut text = String::from("t_s,g0,g1\n");
    for k in 0..3000 {
        let t = k as f64 * 0.01;
        text.push_str(&format!(
            "{t},{},{}\n",
            0.01 * (k % 7) as f64,
            -0.02 * (k % 5) as f64
        ));
    }
    std::fs::write(&path, text).unwrap();
    path
}

/// A recording with a truth rate `amplitude * sin(t)` deg/s to train a motion model on.
fn training_csv(dir: &Path, amplitude: f64) -> PathBuf {
    let train = dir.join("train.csv");
    let mut csv = String::from("t_s,g0,truth_rate_dps\n");
    for k in 0..2000 {
        let t = k as f64 * 0.01;
        csv.push_str(&format!("{t},0,{}\n", amplitude * t.sin()));
    }
    std::fs::write(&train, csv).unwrap();
    train
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn an_output_that_is_the_input_is_refused_and_the_input_survives() {
    let dir = temp_dir("same-file");
    let input = small_csv(&dir);
    let before = std::fs::read(&input).unwrap();
    let (ok, _, err) = raig(&["filter", s(&input), "--calibration", "10s", "-o", s(&input)]);
    assert!(!ok && err.contains("is the input"), "{err}");
    let link = dir.join("link.csv");
    let _ = std::fs::remove_file(&link);
    std::os::unix::fs::symlink(&input, &link).unwrap();
    let (ok, _, err) = raig(&["filter", s(&input), "--calibration", "10s", "-o", s(&link)]);
    assert!(!ok && err.contains("is the input"), "{err}");
    assert_eq!(
        std::fs::read(&input).unwrap(),
        before,
        "the input is intact"
    );
}

#[test]
fn a_write_killed_by_a_file_size_limit_leaves_the_old_output() {
    let dir = temp_dir("killed-write");
    let out = dir.join("sim.csv");
    std::fs::write(&out, "old\n").unwrap();
    // 100 blocks of 512 bytes: the simulator's CSV outgrows it and the write fails (or the
    // process is killed by SIGXFSZ) part way.
    let status = Command::new("sh")
        .arg("-c")
        .arg(format!(
            "ulimit -f 100; exec '{}' simulate --duration 2min --gyros 8 -o '{}'",
            env!("CARGO_BIN_EXE_raig"),
            out.display()
        ))
        .status()
        .unwrap();
    assert!(!status.success(), "the write must fail under the limit");
    assert_eq!(
        std::fs::read_to_string(&out).unwrap(),
        "old\n",
        "no truncated output replaced the old file"
    );
}

#[test]
fn oversize_requests_are_refused_with_their_estimate() {
    let dir = temp_dir("oversize");
    let out = dir.join("x.csv");
    for args in [
        vec![
            "simulate",
            "--duration",
            "1min",
            "--gyros",
            "100000",
            "-o",
            s(&out),
        ],
        vec!["simulate", "--duration", "1000000h", "-o", s(&out)],
    ] {
        let (ok, _, err) = raig(&args);
        assert!(
            !ok && err.contains("would need about") && err.contains("--allow-large"),
            "{err}"
        );
    }
    assert!(!out.exists(), "nothing was written");
    let paper = Path::new(env!("CARGO_MANIFEST_DIR")).join("../experiments/paper/fig8.toml");
    let text = std::fs::read_to_string(&paper).unwrap();
    for (name, edited) in [
        (
            "runs.toml",
            text.replace("runs = 100\n", "runs = 1000000000\n"),
        ),
        (
            "duration.toml",
            text.replace("duration = \"3h\"", "duration = \"1000000h\""),
        ),
    ] {
        assert_ne!(edited, text);
        let file = dir.join(name);
        std::fs::write(&file, edited).unwrap();
        let (ok, _, err) = raig(&["experiment", s(&file), "-o", s(&dir.join("out"))]);
        assert!(
            !ok && err.contains("would need about") && err.contains("allow_large"),
            "{err}"
        );
    }
    // A ground robot of 24 IMUs for 30 h holds 155 values a frame (three gyros and three
    // accelerometers per IMU, the attitude, the signals): about 13 GB, refused, where one
    // gyro per IMU would have passed (2.3 GB).
    let robot = Path::new(env!("CARGO_MANIFEST_DIR")).join("../experiments/robot/inputs.toml");
    let text = std::fs::read_to_string(&robot).unwrap();
    let edited = text.replace("duration = \"2h\"", "duration = \"30h\"");
    assert_ne!(edited, text);
    let file = dir.join("robot.toml");
    std::fs::write(&file, edited).unwrap();
    let (ok, _, err) = raig(&["experiment", s(&file), "-o", s(&dir.join("out"))]);
    assert!(
        !ok && err.contains("24 IMUs (152 values a frame)")
            && err.contains("GB")
            && err.contains("allow_large"),
        "{err}"
    );
    let train = training_csv(&dir, 100.0);
    let (ok, _, err) = raig(&[
        "train-motion",
        s(&train),
        "--truth-rate",
        "truth_rate_dps",
        "--bin",
        "0.001",
        "-o",
        s(&dir.join("m.json")),
    ]);
    assert!(
        !ok && err.contains("would need about") && err.contains("coarser bin"),
        "{err}"
    );
    let (ok, _, err) = raig(&["info", "/dev/zero"]);
    assert!(!ok && err.contains("line 1: a line longer than"), "{err}");
    let (ok, _, err) = raig(&[
        "experiment",
        s(&paper),
        "-o",
        s(&dir.join("o")),
        "--threads",
        "100000",
    ]);
    assert!(!ok && err.contains("--threads"), "{err}");
}

#[test]
fn a_header_of_a_million_columns_is_read() {
    let dir = temp_dir("wide");
    let path = dir.join("wide.csv");
    let n = 1_000_000;
    let mut text = String::from("t_s");
    for i in 0..n {
        text.push_str(&format!(",g{i}"));
    }
    text.push('\n');
    for t in ["0", "0.01"] {
        text.push_str(t);
        text.push_str(&",0".repeat(n));
        text.push('\n');
    }
    std::fs::write(&path, text).unwrap();
    let (ok, out, err) = raig(&["info", s(&path), "--gyros", "g99999*"]);
    assert!(ok, "{err}");
    assert!(out.contains("rows         2"), "{out}");
    let (ok, _, err) = raig(&["info", s(&path), "--gyros", "nonesuch"]);
    assert!(
        !ok && err.contains("(1000001 columns in all)"),
        "a bounded list: {}",
        err.len()
    );
}

#[test]
fn values_that_mean_nothing_are_refused_or_warned_about() {
    let dir = temp_dir("meaningless");
    let input = small_csv(&dir);
    let out = dir.join("o.csv");
    let (ok, _, err) = raig(&[
        "filter",
        s(&input),
        "--calibration",
        "10s",
        "--filter",
        "hmm",
        "--set",
        "grid.step_dps=1e300",
        "-o",
        s(&out),
    ]);
    assert!(
        !ok && err.contains("grid.step_dps") && err.contains("16 states"),
        "{err}"
    );
    let (ok, _, err) = raig(&["filter", s(&input), "--gyros", "t_s", "-o", s(&out)]);
    assert!(!ok && err.contains("matches only `t_s`"), "{err}");
    // A reading of 1e308 deg/s: accepted as data, warned about with its line.
    let huge = dir.join("huge.csv");
    std::fs::write(&huge, "t_s,g0\n0,1\n0.01,1e308\n0.02,1\n").unwrap();
    let (ok, _, err) = raig(&["info", s(&huge)]);
    assert!(ok, "{err}");
    assert!(
        err.contains("line 3, column `g0`") && err.contains("beyond any gyro's range"),
        "{err}"
    );
    // A learned-motion file whose numbers are no probabilities.
    let train = training_csv(&dir, 10.0);
    let model = dir.join("m.json");
    let (ok, _, err) = raig(&[
        "train-motion",
        s(&train),
        "--truth-rate",
        "truth_rate_dps",
        "-o",
        s(&model),
    ]);
    assert!(ok, "{err}");
    let text = std::fs::read_to_string(&model).unwrap();
    let mut value: serde_json::Value = serde_json::from_str(&text).unwrap();
    for (key, bad, expect) in [
        ("stay_zero", serde_json::json!(2.0), "`stay_zero`"),
        ("density", serde_json::json!(null), "`density[3]`"),
    ] {
        let mut edited = value.clone();
        if key == "density" {
            edited["density"][3] = serde_json::json!(-1.0);
        } else {
            edited[key] = bad;
        }
        let path = dir.join(format!("bad-{key}.json"));
        std::fs::write(&path, edited.to_string()).unwrap();
        let (ok, _, err) = raig(&[
            "filter",
            s(&input),
            "--calibration",
            "10s",
            "--filter",
            "hmm",
            "--motion",
            &format!("learned:{}", path.display()),
            "-o",
            s(&out),
        ]);
        assert!(!ok && err.contains(expect), "{key}: {err}");
    }
    value["stay_zero"] = serde_json::json!(0.5);
}

/// A `.npy` with `fortran_order: True` (column after column) is read as its columns, not as
/// C order.
#[test]
fn a_fortran_order_npy_is_read_by_column() {
    let dir = temp_dir("fortran");
    let path = dir.join("f.npy");
    // 3 rows x 2 columns (t_s, g0): t = 0, 0.01, 0.02; g0 = 5, 6, 7; stored column-major.
    let header = "{'descr': '<f8', 'fortran_order': True, 'shape': (3, 2), }";
    let mut h = header.to_string();
    while !(10 + h.len() + 1).is_multiple_of(64) {
        h.push(' ');
    }
    h.push('\n');
    let mut bytes = b"\x93NUMPY\x01\x00".to_vec();
    bytes.extend_from_slice(&(h.len() as u16).to_le_bytes());
    bytes.extend_from_slice(h.as_bytes());
    for v in [0.0f64, 0.01, 0.02, 5.0, 6.0, 7.0] {
        bytes.extend_from_slice(&v.to_le_bytes());
    }
    std::fs::write(&path, bytes).unwrap();
    std::fs::write(
        dir.join("f.npy.json"),
        r#"{"columns": ["t_s", "g0"], "units": ["s", "deg/s"], "shape": [3, 2], "source": "test"}"#,
    )
    .unwrap();
    let (recording, _) =
        raig_io::read_recording(&path, &raig_io::ColumnSelection::default()).unwrap();
    assert_eq!(recording.time_s(), &[0.0, 0.01, 0.02]);
    assert_eq!(recording.rates_dps(), &[5.0, 6.0, 7.0]);
}

#[test]
fn messages_name_the_place_once() {
    let dir = temp_dir("messages");
    let input = small_csv(&dir);
    let out = dir.join("o.csv");
    // An OS error is printed once.
    let (ok, _, err) = raig(&["filter", s(&dir.join("nonesuch.csv")), "-o", s(&out)]);
    assert!(!ok);
    assert_eq!(err.matches("No such file or directory").count(), 1, "{err}");
    // A bad model type names `window.type` and its line, not line 1.
    let config = dir.join("bad.toml");
    std::fs::write(&config, "type = \"hmm\"\n\n[window]\ntype = \"nonesuch\"\n").unwrap();
    let (ok, _, err) = raig(&["filter", s(&input), "--config", s(&config), "-o", s(&out)]);
    assert!(
        !ok && err.contains("line 4, column 1, key `window.type`"),
        "{err}"
    );
    std::fs::write(&config, "type = \"mean\"\nfoo = 3\n").unwrap();
    let (ok, _, err) = raig(&["filter", s(&input), "--config", s(&config), "-o", s(&out)]);
    assert!(!ok && err.contains("line 2, column 1, key `foo`"), "{err}");
}

#[test]
fn reproduce_finds_its_experiments_from_any_folder() {
    let dir = raig_bench::reproduce::experiments_dir(None).unwrap();
    assert!(dir.join("static.toml").is_file(), "{}", dir.display());
    let given = raig_bench::reproduce::experiments_dir(Some(Path::new("/nonesuch"))).unwrap();
    assert_eq!(given, Path::new("/nonesuch"));
}
