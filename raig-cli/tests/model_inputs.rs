//! A recording's inputs reach the motion model through the CLI: `--inputs` declares columns
//! that are not gyros, `input-gated` switches on one of them, and what the recording lacks or
//! holds badly is refused naming the key, the file, the line and the column; whole or
//! streamed.

use std::path::{Path, PathBuf};

mod common;
use common::{raig, temp_dir};

/// Two gyros reading a slow turn that starts at 40 s, with a `motors_on` flag (`on` before the
/// turn, or everywhere when `always_on`) and a `speed_mps` input; `bad_line` (1-based file
/// line) holds `nan` in `motors_on` when given.
fn recording(dir: &Path, name: &str, always_on: bool, bad_line: Option<usize>) -> PathBuf {
    let path = dir.join(name);
    let mut text = String::from("t_s,g0,motors_on,g1,speed_mps\n");
    for k in 0..6000 {
        let t = k as f64 * 0.01;
        let rate = if t > 40.0 {
            5.0 * (t - 40.0).sin()
        } else {
            0.0
        };
        let noise = |i: usize| 0.05 * (((k * 7919 + i * 104729) % 1000) as f64 / 500.0 - 1.0);
        let moving = t > 35.0;
        let on = if always_on || moving { "1" } else { "0" };
        let on = if bad_line == Some(k + 2) { "nan" } else { on };
        text.push_str(&format!(
            "{t},{},{on},{},{}\n",
            rate + noise(0),
            rate + noise(1) + 0.01,
            if moving { 0.4 } else { 0.0 }
        ));
    }
    std::fs::write(&path, text).unwrap();
    path
}

fn gated_config(dir: &Path, input: &str) -> PathBuf {
    let path = dir.join(format!("gated-{input}.toml"));
    std::fs::write(
        &path,
        format!(
            "type = \"hmm\"\n[motion]\ntype = \"input-gated\"\ninput = \"{input}\"\n\
             [motion.on]\ntype = \"zero-velocity\"\n\
             [motion.off]\ntype = \"still-or-moving\"\nmean_rest_s = 3600.0\n"
        ),
    )
    .unwrap();
    path
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn filter(input: &Path, extra: &[&str], out: &Path) -> (bool, String, String) {
    let mut args = vec![
        "filter",
        s(input),
        "--gyros",
        "g*",
        "--calibration",
        "20s",
        "-o",
        s(out),
    ];
    args.extend(extra);
    raig(&args)
}

/// An input that is always on picks the `on` model at every step: the output is the plain
/// RAIG filter's, byte for byte; a flag that is off at rest changes the estimate there.
#[test]
fn an_always_on_gate_is_the_plain_filter_and_an_off_gate_changes_the_rest() {
    let dir = temp_dir("model-inputs-gate");
    let on = recording(&dir, "on.csv", true, None);
    let config = gated_config(&dir, "motors_on");
    let (gated, plain) = (dir.join("gated.csv"), dir.join("plain.csv"));
    let (ok, _, err) = filter(
        &on,
        &["--inputs", "motors_on,speed_*", "--config", s(&config)],
        &gated,
    );
    assert!(ok, "{err}");
    let (ok, _, err) = filter(
        &on,
        &["--inputs", "motors_on,speed_*", "--filter", "hmm"],
        &plain,
    );
    assert!(ok, "{err}");
    let gated_text = std::fs::read_to_string(&gated).unwrap();
    assert!(gated_text.lines().count() > 5000, "{}", gated_text.len());
    assert_eq!(gated_text, std::fs::read_to_string(&plain).unwrap());

    // The inputs are not gyros: declaring them leaves the two-gyro estimate as it was.
    let (ok, _, err) = filter(&on, &["--filter", "hmm"], &dir.join("no-inputs.csv"));
    assert!(ok, "{err}");
    assert_eq!(
        std::fs::read_to_string(dir.join("no-inputs.csv")).unwrap(),
        gated_text
    );

    let off = recording(&dir, "off.csv", false, None);
    let (ok, _, err) = filter(
        &off,
        &["--inputs", "motors_on", "--config", s(&config)],
        &dir.join("gated-off.csv"),
    );
    assert!(ok, "{err}");
    let gated_off = std::fs::read_to_string(dir.join("gated-off.csv")).unwrap();
    assert_ne!(
        gated_off, gated_text,
        "the off model is used where the motors are off"
    );
    // Streamed, frame by frame, the inputs reach the model the same way: the same bytes.
    let (ok, _, err) = filter(
        &off,
        &["--inputs", "motors_on", "--config", s(&config), "--stream"],
        &dir.join("gated-off-stream.csv"),
    );
    assert!(ok, "{err}");
    assert_eq!(
        std::fs::read_to_string(dir.join("gated-off-stream.csv")).unwrap(),
        gated_off
    );
}

/// A model's input the recording does not declare is refused naming the key and the inputs
/// present; an input with NaN names the file, the line and the column; a pattern that
/// matches no column is refused naming it.
#[test]
fn missing_and_bad_inputs_are_refused_naming_the_key_file_line_and_column() {
    let dir = temp_dir("model-inputs-refused");
    let on = recording(&dir, "on.csv", true, None);
    let out = dir.join("o.csv");
    let config = gated_config(&dir, "armed");
    let (ok, _, err) = filter(
        &on,
        &["--inputs", "motors_on,speed_mps", "--config", s(&config)],
        &out,
    );
    assert!(!ok, "a missing input is refused");
    assert!(
        err.contains("motion.input")
            && err.contains("armed")
            && err.contains("motors_on, speed_mps"),
        "{err}"
    );
    let (ok, _, err) = filter(&on, &["--config", s(&config)], &out);
    assert!(
        !ok && err.contains("motion.input") && err.contains("--inputs"),
        "{err}"
    );

    let bad = recording(&dir, "nan.csv", true, Some(1234));
    let config = gated_config(&dir, "motors_on");
    let (ok, _, err) = filter(
        &bad,
        &["--inputs", "motors_on", "--config", s(&config)],
        &out,
    );
    assert!(!ok, "a NaN input is refused");
    assert!(
        err.contains("nan.csv") && err.contains("line 1234") && err.contains("motors_on"),
        "{err}"
    );

    // An input of the wrong kind (text where a number belongs) is refused the same way.
    let text = std::fs::read_to_string(&on).unwrap();
    let mut lines: Vec<&str> = text.lines().collect();
    let edited = lines[99].replacen(",1,", ",on,", 1);
    lines[99] = &edited;
    let worded = dir.join("worded.csv");
    std::fs::write(&worded, lines.join("\n") + "\n").unwrap();
    let (ok, _, err) = filter(
        &worded,
        &["--inputs", "motors_on", "--config", s(&config)],
        &out,
    );
    assert!(
        !ok && err.contains("worded.csv") && err.contains("line 100") && err.contains("motors_on"),
        "{err}"
    );

    let (ok, _, err) = filter(&on, &["--inputs", "wheel_*", "--config", s(&config)], &out);
    assert!(!ok && err.contains("wheel_*"), "{err}");
    assert!(!out.exists(), "nothing was written");
}

/// An array file declares its inputs (`inputs = [...]`, as `raig simulate --body` writes it
/// for the ground robot's signals): every body axis carries them to the models, whole and
/// streamed alike (the same bytes), and `--inputs` adds to them.
#[test]
fn an_array_file_s_inputs_reach_the_models_whole_and_streamed() {
    let dir = temp_dir("model-inputs-array");
    let csv = dir.join("robot.csv");
    let (ok, _, err) = raig(&[
        "simulate",
        "--body",
        "ground-robot",
        "--imus",
        "2",
        "--duration",
        "3min",
        "-o",
        s(&csv),
    ]);
    assert!(ok, "{err}");
    let array = dir.join("robot.array.toml");
    let text = std::fs::read_to_string(&array).unwrap();
    assert!(
        text.contains(
            "inputs = [\"motors_on\", \"cmd_speed_mps\", \"cmd_yaw_dps\", \"odom_yaw_dps\"]"
        ),
        "{text}"
    );
    let config = gated_config(&dir, "motors_on");
    let run = |extra: &[&str], out: &Path| {
        let mut args = vec![
            "filter",
            s(&csv),
            "--array",
            s(&array),
            "--calibration",
            "20s",
            "--config",
            s(&config),
            "-o",
            s(out),
        ];
        args.extend(extra);
        raig(&args)
    };
    let (whole, streamed) = (dir.join("whole.csv"), dir.join("streamed.csv"));
    let (ok, _, err) = run(&[], &whole);
    assert!(ok, "{err}");
    let (ok, _, err) = run(&["--stream"], &streamed);
    assert!(ok, "{err}");
    assert_eq!(
        std::fs::read_to_string(&whole).unwrap(),
        std::fs::read_to_string(&streamed).unwrap()
    );
    // Without the declaration the gate's input is missing, and named.
    std::fs::write(
        &array,
        text.lines()
            .filter(|l| !l.starts_with("inputs"))
            .collect::<Vec<_>>()
            .join("\n"),
    )
    .unwrap();
    let (ok, _, err) = run(&[], &whole);
    assert!(!ok && err.contains("motion.input"), "{err}");
    let (ok, _, err) = run(&["--inputs", "motors_on"], &whole);
    assert!(ok, "{err}");
}

/// `raig simulate --body ground-robot --drive-wander-dps`: the robot's yaw wanders while it
/// drives (the truth's yaw rate differs from the straight run's in drives alone, where the
/// commanded speed is positive), and the flag is refused for the servo and for a negative
/// value, naming itself.
#[test]
fn the_drive_wander_flag_moves_the_yaw_in_drives_and_is_checked() {
    let dir = temp_dir("model-inputs-wander");
    let simulate = |name: &str, extra: &[&str]| {
        let csv = dir.join(name);
        let mut args = vec![
            "simulate",
            "--body",
            "ground-robot",
            "--imus",
            "1",
            "--duration",
            "2min",
            "-o",
            s(&csv),
        ];
        args.extend(extra);
        let (ok, _, err) = raig(&args);
        (ok, err, csv)
    };
    let (ok, err, straight) = simulate("straight.csv", &[]);
    assert!(ok, "{err}");
    let (ok, err, wander) = simulate("wander.csv", &["--drive-wander-dps", "0.5"]);
    assert!(ok, "{err}");
    let column = |path: &Path, name: &str| -> Vec<f64> {
        let text = std::fs::read_to_string(path).unwrap();
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let i = header.iter().position(|h| *h == name).unwrap();
        lines
            .map(|l| l.split(',').nth(i).unwrap().parse().unwrap())
            .collect()
    };
    let (a, b) = (
        column(&straight, "truth_rate_z_dps"),
        column(&wander, "truth_rate_z_dps"),
    );
    let speed = column(&straight, "cmd_speed_mps");
    assert_eq!(a.len(), b.len());
    let moved_in_drives = (0..a.len())
        .filter(|&k| speed[k] > 0.0 && a[k] != b[k])
        .count();
    assert!(
        moved_in_drives > 100,
        "{moved_in_drives} drive frames moved"
    );
    for k in 1..a.len() {
        if speed[k] == 0.0 && speed[k - 1] == 0.0 {
            assert!((a[k] - b[k]).abs() < 1e-9, "frame {k} outside the drives");
        }
    }
    let (ok, err, _) = simulate("bad.csv", &["--drive-wander-dps=-1"]);
    assert!(!ok && err.contains("--drive-wander-dps"), "{err}");
    let (ok, _, err) = raig(&[
        "simulate",
        "--body",
        "servo",
        "--imus",
        "1",
        "--duration",
        "1min",
        "--drive-wander-dps",
        "0.5",
        "-o",
        s(&dir.join("servo.csv")),
    ]);
    assert!(!ok && err.contains("--drive-wander-dps"), "{err}");
}
