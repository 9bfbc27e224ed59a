//! The example's own `ground-robot-raig` binary runs every raig command with the
//! `commanded-turns` model loaded by TOML: `filter` (whole and `--stream`, the same bytes),
//! `experiment` and `tune`, on the simulated ground robot and its logged commands; a
//! recording without the command is refused naming the key.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

fn run(args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_ground-robot-raig"))
        .args(args)
        .output()
        .expect("the example's binary runs");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn dir() -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("ground-robot-example");
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

const MODEL: &str = "type = \"hmm\"\n[motion]\ntype = \"commanded-turns\"\nstraight = 0.9\nstraight_sigma_dps = 0.05\n";

/// Three minutes of the simulated ground robot with two upright IMUs (written once).
fn robot() -> &'static PathBuf {
    static ROBOT: OnceLock<PathBuf> = OnceLock::new();
    ROBOT.get_or_init(|| {
        let csv = dir().join("robot.csv");
        let (ok, err) = run(&[
            "simulate",
            "--body",
            "ground-robot",
            "--imus",
            "2",
            "--duration",
            "3min",
            "--seed",
            "4",
            "-o",
            s(&csv),
        ]);
        assert!(ok, "{err}");
        csv
    })
}

fn filter(extra: &[&str], out: &Path) -> (bool, String) {
    let config = dir().join("commanded.toml");
    std::fs::write(&config, MODEL).unwrap();
    let mut args = vec![
        "filter",
        s(robot()),
        "--gyros",
        "imu*_gz",
        "--calibration",
        "20s",
        "--config",
        s(&config),
        "-o",
        s(out),
    ];
    args.extend(extra);
    let (ok, err) = run(&args);
    (ok, err)
}

#[test]
fn filter_whole_and_streamed_uses_the_command_and_a_missing_one_is_refused() {
    let (whole, streamed, plain) = (
        dir().join("whole.csv"),
        dir().join("streamed.csv"),
        dir().join("plain.csv"),
    );
    let (ok, err) = filter(&["--inputs", "cmd_*"], &whole);
    assert!(ok, "{err}");
    let (ok, err) = filter(&["--inputs", "cmd_*", "--stream"], &streamed);
    assert!(ok, "{err}");
    let text = std::fs::read_to_string(&whole).unwrap();
    assert!(
        text.lines().count() > 17_000,
        "{} lines",
        text.lines().count()
    );
    assert_eq!(text, std::fs::read_to_string(&streamed).unwrap());
    // Without the command the model is refused naming its key and the inputs there are.
    let (ok, err) = filter(&["--inputs", "motors_on"], &plain);
    assert!(
        !ok && err.contains("motion.command") && err.contains("motors_on"),
        "{err}"
    );
    // The command matters: the robot's plain RAIG filter gives another estimate.
    let (ok, err) = run(&[
        "filter",
        s(robot()),
        "--gyros",
        "imu*_gz",
        "--calibration",
        "20s",
        "-o",
        s(&plain),
    ]);
    assert!(ok, "{err}");
    assert_ne!(text, std::fs::read_to_string(&plain).unwrap());
}

#[test]
fn an_experiment_compares_the_model_with_the_paper_s() {
    let file = dir().join("experiment.toml");
    std::fs::write(
        &file,
        format!(
            "name = \"commanded\"\ntitle = \"commanded turns\"\nbaseline = \"raig\"\n\
             [data]\ntype = \"ground-robot\"\nduration = \"15min\"\nimus = 3\n\
             [protocol]\nperiod = \"2min\"\nruns = 3\nn = [2]\ncalibration = \"20s\"\n\
             [[filters]]\nlabel = \"raig\"\nconfig = {{ type = \"hmm\" }}\n\
             [[filters]]\nlabel = \"commanded\"\n[filters.config]\n{}",
            MODEL.replace("[motion]", "[filters.config.motion]")
        ),
    )
    .unwrap();
    let out = dir().join("experiment");
    let (ok, err) = run(&["experiment", s(&file), "-o", s(&out)]);
    assert!(ok, "{err}");
    let report = std::fs::read_to_string(out.join("REPORT.md")).unwrap();
    assert!(report.contains("| commanded | 2 | 3 |"), "{report}");
}

#[test]
fn tune_chooses_the_model_s_parameter_by_likelihood() {
    let spec = dir().join("tune.toml");
    std::fs::write(
        &spec,
        format!(
            "objective = \"likelihood\"\ncalibration = \"20s\"\nsegment = \"1min\"\nwarmup = \"10s\"\nmax_iterations = 3\n\
             [filter]\n{}\n[parameters]\n\"motion.straight\" = [0.5, 0.99]\n",
            MODEL.replace("[motion]", "[filter.motion]")
        ),
    )
    .unwrap();
    let (tuned, report) = (dir().join("tuned.toml"), dir().join("tune.json"));
    let (ok, err) = run(&[
        "tune",
        s(robot()),
        "--gyros",
        "imu*_gz",
        "--inputs",
        "cmd_yaw_dps",
        "--spec",
        s(&spec),
        "--report",
        s(&report),
        "--force",
        "-o",
        s(&tuned),
    ]);
    assert!(ok, "{err}");
    let text = std::fs::read_to_string(&tuned).unwrap();
    assert!(
        text.contains("commanded-turns") && text.contains("straight"),
        "{text}"
    );
    let json: String = std::fs::read_to_string(&report).unwrap();
    assert!(json.contains("motion.straight"), "{json}");
}
