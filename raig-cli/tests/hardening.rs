//! raig never destroys what is not its own: one test per case of the outside probe (devices and
//! FIFOs as targets, symlinks in output folders, interrupted streams and batch writes, npy
//! pairs, merge onto a shard, tune's segment, a wild reading, a constant gyro under `olc`,
//! error text, file modes, and the messages), each reproducing the case and checking the fixed
//! behaviour.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

mod common;
use common::{fresh_dir, mimu, raig};

/// The MIMU4444 z gyros as the probe ran them.
const A: [&str; 6] = [
    "--gyros",
    "imu*_gz",
    "--scale",
    "0.06097561",
    "--calibration",
    "20s",
];

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn filter_args<'a>(input: &'a str, output: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let mut args = vec!["filter", input];
    args.extend(A);
    args.extend(extra);
    args.extend(["-o", output]);
    args
}

fn is_root() -> bool {
    Command::new("id")
        .arg("-u")
        .output()
        .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "0")
}

fn send(pid: u32, signal: &str) {
    let status = Command::new("kill")
        .args([signal, &pid.to_string()])
        .status()
        .unwrap();
    assert!(status.success());
}

/// The final heading `raig filter` reports on stderr.
fn final_heading(stderr: &str) -> f64 {
    let at = stderr
        .rfind("final heading ")
        .unwrap_or_else(|| panic!("no final heading in {stderr}"));
    stderr[at + "final heading ".len()..]
        .split_whitespace()
        .next()
        .unwrap()
        .parse()
        .unwrap()
}

/// Case 1: `-o` at a device node or a FIFO writes to it and leaves it what it was.
#[test]
fn case_1_a_device_or_fifo_target_is_written_directly_and_stays_what_it_was() {
    use std::os::unix::fs::FileTypeExt;
    let d = fresh_dir("hardening-devices");
    let input = mimu(1);
    // The FIFO, with and without --stream: the reader gets every row.
    for stream in [false, true] {
        let fifo = d.join(format!("f{stream}"));
        assert!(
            Command::new("mkfifo")
                .arg(&fifo)
                .status()
                .unwrap()
                .success()
        );
        let reader = {
            let fifo = fifo.clone();
            std::thread::spawn(move || std::fs::read_to_string(fifo).unwrap())
        };
        let extra: &[&str] = if stream { &["--stream"] } else { &[] };
        let (ok, _, stderr) = raig(&filter_args(s(&input), s(&fifo), extra));
        assert!(ok, "{stderr}");
        let text = reader.join().unwrap();
        assert_eq!(
            text.lines().count(),
            37439 + 1,
            "every row reached the reader"
        );
        let ty = std::fs::symlink_metadata(&fifo).unwrap().file_type();
        assert!(ty.is_fifo(), "the FIFO is still a FIFO");
    }
    if !is_root() {
        println!("skipped the device-node part: mknod needs root");
        return;
    }
    let null = d.join("mynull");
    let made = Command::new("mknod")
        .args(["-m", "666", s(&null), "c", "1", "3"])
        .status()
        .unwrap();
    assert!(made.success());
    for extra in [&[][..], &["--stream"][..]] {
        let (ok, _, stderr) = raig(&filter_args(s(&input), s(&null), extra));
        assert!(ok, "{stderr}");
        let ty = std::fs::symlink_metadata(&null).unwrap().file_type();
        assert!(
            ty.is_char_device(),
            "{extra:?}: the device node is still one"
        );
    }
    let left: Vec<_> = std::fs::read_dir(&d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".partial"))
        .collect();
    assert!(left.is_empty(), "no partials: {left:?}");
}

const TINY: &str = r#"
name = "probe"
title = "a tiny comparison"
baseline = "mean"

[data]
type = "simulator"
preset = "paper-servo"
duration = "8min"
seed = 3
n_gyros = 4

[protocol]
period = "1min"
runs = 2
n = [1, 4]
calibration = "20s"
seed = 5

[[filters]]
label = "mean"
config = { type = "mean" }

[[filters]]
label = "zupt"
config = { type = "zupt-mean" }
"#;

/// Case 2: symlinks already in an output folder are replaced, never written through
/// (experiment outputs and its progress file, `simulate --bias-plot`, `train-motion --plot`).
#[test]
fn case_2_symlinks_in_an_output_folder_are_replaced_not_followed() {
    let d = fresh_dir("hardening-symlinks");
    let file = d.join("base.toml");
    std::fs::write(&file, TINY).unwrap();
    let out = d.join("o");
    let (ok, _, stderr) = raig(&["experiment", s(&file), "-o", s(&out)]);
    assert!(ok, "{stderr}");
    // Every file the run wrote, and its progress file, becomes a link to a file outside.
    let mut names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.push("results.partial.csv".into());
    assert!(names.iter().any(|n| n.ends_with(".png")), "{names:?}");
    let outside = d.join("outside");
    std::fs::create_dir_all(&outside).unwrap();
    for name in &names {
        let target = outside.join(name);
        std::fs::write(&target, "precious\n").unwrap();
        let link = out.join(name);
        let _ = std::fs::remove_file(&link);
        std::os::unix::fs::symlink(&target, &link).unwrap();
    }
    let (ok, _, stderr) = raig(&["experiment", s(&file), "-o", s(&out)]);
    assert!(ok, "{stderr}");
    for name in &names {
        assert_eq!(
            std::fs::read_to_string(outside.join(name)).unwrap(),
            "precious\n",
            "{name} outside the folder is untouched"
        );
        if let Ok(m) = std::fs::symlink_metadata(out.join(name)) {
            assert!(!m.file_type().is_symlink(), "{name} is raig's own file now");
        }
    }
    // simulate --bias-plot and train-motion --plot through a link.
    let precious = outside.join("plot.png");
    std::fs::write(&precious, "precious\n").unwrap();
    let link = d.join("link.png");
    std::os::unix::fs::symlink(&precious, &link).unwrap();
    let sim = d.join("sim.csv");
    let (ok, _, stderr) = raig(&[
        "simulate",
        "--preset",
        "paper-static",
        "--duration",
        "3min",
        "--gyros",
        "4",
        "--bias-plot",
        s(&link),
        "-o",
        s(&sim),
    ]);
    assert!(ok, "{stderr}");
    assert_eq!(std::fs::read_to_string(&precious).unwrap(), "precious\n");
    assert!(std::fs::symlink_metadata(&link).unwrap().is_file());
    let servo = d.join("servo.csv");
    let (ok, _, stderr) = raig(&[
        "simulate",
        "--duration",
        "3min",
        "--gyros",
        "4",
        "-o",
        s(&servo),
    ]);
    assert!(ok, "{stderr}");
    std::fs::remove_file(&link).unwrap();
    std::os::unix::fs::symlink(&precious, &link).unwrap();
    let model = d.join("motion.json");
    let (ok, _, stderr) = raig(&[
        "train-motion",
        s(&servo),
        "--plot",
        s(&link),
        "--output",
        s(&model),
    ]);
    assert!(ok, "{stderr}");
    assert_eq!(std::fs::read_to_string(&precious).unwrap(), "precious\n");
    assert!(std::fs::symlink_metadata(&link).unwrap().is_file());
}

/// A `raig filter --stream -o out` fed through a pipe this test holds: `lines` rows first,
/// then `signal`, then (after `pause`) the rest. Returns (exit code, stderr).
fn interrupted_stream(
    out: &Path,
    lines: usize,
    signal: &str,
    pause: std::time::Duration,
) -> (Option<i32>, String) {
    let text = std::fs::read_to_string(mimu(1)).unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_raig"))
        .args(filter_args("-", s(out), &["--stream"]))
        .stdin(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let mut rows = text.lines();
    for line in rows.by_ref().take(lines) {
        writeln!(stdin, "{line}").unwrap();
    }
    stdin.flush().unwrap();
    // Until the estimates of those rows are on disk (each is flushed as it is made).
    let temp_rows = || {
        std::fs::read_dir(out.parent().unwrap())
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().ends_with(".partial"))
            .map(|e| {
                std::fs::read_to_string(e.path())
                    .unwrap_or_default()
                    .lines()
                    .count()
            })
            .max()
            .unwrap_or(0)
    };
    let start = std::time::Instant::now();
    while temp_rows() < lines / 2 && start.elapsed().as_secs() < 60 {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    send(child.id(), signal);
    std::thread::sleep(pause);
    // The rest, if the process still reads.
    for line in rows {
        if writeln!(stdin, "{line}").is_err() {
            break;
        }
    }
    drop(stdin);
    let output = child.wait_with_output().unwrap();
    (
        output.status.code(),
        String::from_utf8_lossy(&output.stderr).into_owned(),
    )
}

/// Case 3: `--stream -o FILE` keeps what it wrote on SIGINT or SIGTERM, whole lines only,
/// renamed into place, and says so; a stalled input does not hold it.
#[test]
fn case_3_an_interrupted_stream_puts_its_whole_lines_in_place() {
    let d = fresh_dir("hardening-stream");
    for (signal, code, pause_ms) in [("-INT", 130, 0), ("-TERM", 143, 0), ("-INT", 130, 3000)] {
        let out = d.join(format!("s{signal}{pause_ms}.csv"));
        let (status, stderr) = interrupted_stream(
            &out,
            1600,
            signal,
            std::time::Duration::from_millis(pause_ms),
        );
        assert_eq!(status, Some(code), "{stderr}");
        assert!(stderr.contains("interrupted"), "{stderr}");
        let text = std::fs::read_to_string(&out).expect("the output is in place");
        assert!(text.ends_with('\n'), "whole lines only");
        let rows: Vec<&str> = text.lines().collect();
        assert_eq!(rows[0], "t_s,rate_dps,heading_deg,rate_std_dps");
        assert!(
            rows.len() > 1600 / 2 && rows.len() <= 37440,
            "{} rows",
            rows.len()
        );
        for row in &rows[1..] {
            assert_eq!(row.split(',').count(), 4, "a whole row: {row}");
        }
        let partials = std::fs::read_dir(&d)
            .unwrap()
            .filter(|e| {
                e.as_ref()
                    .unwrap()
                    .file_name()
                    .to_string_lossy()
                    .ends_with(".partial")
            })
            .count();
        assert_eq!(partials, 0);
    }
}

fn simulate_npy(out: &Path, seed: &str, duration: &str) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_raig"))
        .args([
            "simulate",
            "--preset",
            "paper-static",
            "--duration",
            duration,
            "--gyros",
            "4",
            "--seed",
            seed,
            "-o",
            s(out),
        ])
        .stderr(Stdio::null())
        .spawn()
        .unwrap()
}

fn partials_in(d: &Path) -> Vec<PathBuf> {
    std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.to_string_lossy().ends_with(".partial"))
        .collect()
}

/// Case 4: an npy pair appears together or not at all: a killed run leaves the old pair (and
/// removes its partials on SIGTERM; the next run removes a SIGKILL's), and a sidecar that does
/// not match its data is refused, naming both files.
#[test]
fn case_4_npy_pairs_are_written_together_and_checked() {
    let d = fresh_dir("hardening-npy");
    let x = d.join("x.npy");
    assert!(simulate_npy(&x, "1", "10min").wait().unwrap().success());
    let before = (
        std::fs::read(&x).unwrap(),
        std::fs::read(d.join("x.npy.json")).unwrap(),
    );
    let (ok, stdout, stderr) = raig(&["info", s(&x)]);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("60000"), "{stdout}");
    // A long run of another seed, stopped while it writes.
    for signal in ["-TERM", "-KILL"] {
        let mut child = simulate_npy(&x, "5", "100h");
        let start = std::time::Instant::now();
        while partials_in(&d).is_empty() && start.elapsed().as_secs() < 60 {
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        std::thread::sleep(std::time::Duration::from_millis(300));
        send(child.id(), signal);
        let status = child.wait().unwrap();
        assert!(!status.success());
        assert_eq!(
            std::fs::read(&x).unwrap(),
            before.0,
            "{signal}: the old data"
        );
        assert_eq!(
            std::fs::read(d.join("x.npy.json")).unwrap(),
            before.1,
            "{signal}: the old sidecar"
        );
        if signal == "-TERM" {
            assert!(partials_in(&d).is_empty(), "SIGTERM removes the partials");
        }
    }
    // The next run writing the target removes what SIGKILL left.
    assert!(!partials_in(&d).is_empty(), "SIGKILL leaves its partial");
    assert!(simulate_npy(&x, "1", "10min").wait().unwrap().success());
    assert!(partials_in(&d).is_empty(), "the next run removed it");
    // A sidecar from another pair with the same shape: refused, naming both files.
    let y = d.join("y.npy");
    assert!(simulate_npy(&y, "5", "10min").wait().unwrap().success());
    std::fs::copy(d.join("y.npy.json"), d.join("x.npy.json")).unwrap();
    let (ok, _, stderr) = raig(&["info", s(&x)]);
    assert!(!ok);
    assert!(
        stderr.contains("x.npy and its sidecar") && stderr.contains("x.npy.json"),
        "{stderr}"
    );
    assert!(stderr.contains("CRC-32"), "{stderr}");
}

/// Case 4, the other pair: `simulate --body` writes OUT.csv and the array file that reads it;
/// a run stopped while it writes leaves the old CSV without its old array file (the reader
/// then names the missing file), never a new CSV described by the old array.
#[test]
fn case_4_a_simulated_array_and_its_array_file_are_never_mismatched() {
    let d = fresh_dir("hardening-body");
    let csv = d.join("b.csv");
    let array = d.join("b.array.toml");
    let body = |duration: &str, mountings: &str| {
        Command::new(env!("CARGO_BIN_EXE_raig"))
            .args([
                "simulate",
                "--body",
                "ground-robot",
                "--imus",
                "4",
                "--duration",
            ])
            .args([
                duration,
                "--mountings",
                mountings,
                "--seed",
                "2",
                "-o",
                s(&csv),
            ])
            .stderr(Stdio::null())
            .spawn()
            .unwrap()
    };
    assert!(body("2min", "identity").wait().unwrap().success());
    let old_csv = std::fs::read(&csv).unwrap();
    assert!(array.exists());
    let mut child = body("3h", "mixed");
    let start = std::time::Instant::now();
    while partials_in(&d).is_empty() && start.elapsed().as_secs() < 120 {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    send(child.id(), "-TERM");
    assert!(!child.wait().unwrap().success());
    assert_eq!(std::fs::read(&csv).unwrap(), old_csv, "the old CSV");
    assert!(
        !array.exists(),
        "the old array file is gone with the data it no longer describes"
    );
    let (ok, _, stderr) = raig(&[
        "filter",
        s(&csv),
        "--array",
        s(&array),
        "-o",
        s(&d.join("o.csv")),
    ]);
    assert!(!ok);
    assert!(stderr.contains("b.array.toml"), "{stderr}");
}

/// Case 5: merge refuses an output folder that is one of its shards.
#[test]
fn case_5_merge_refuses_a_shard_as_its_output() {
    let d = fresh_dir("hardening-merge");
    let file = d.join("e.toml");
    std::fs::write(&file, TINY).unwrap();
    let mut dirs = Vec::new();
    for k in 1..=2 {
        let out = d.join(format!("s{k}"));
        let shard = format!("{k}/2");
        let (ok, _, stderr) = raig(&["experiment", s(&file), "--shard", &shard, "-o", s(&out)]);
        assert!(ok, "{stderr}");
        dirs.push(out);
    }
    let results = std::fs::read(dirs[1].join("results.csv")).unwrap();
    let (ok, _, stderr) = raig(&[
        "experiment",
        "merge",
        s(&dirs[0]),
        s(&dirs[1]),
        "-o",
        s(&dirs[1]),
    ]);
    assert!(!ok);
    assert!(stderr.contains("is the shard folder"), "{stderr}");
    assert_eq!(std::fs::read(dirs[1].join("results.csv")).unwrap(), results);
    let merged = d.join("m");
    let (ok, _, stderr) = raig(&[
        "experiment",
        "merge",
        s(&dirs[0]),
        s(&dirs[1]),
        "-o",
        s(&merged),
    ]);
    assert!(ok, "the shards still merge: {stderr}");
    // After an edit of the file, the message says what differs.
    std::fs::write(&file, TINY.replace("runs = 2", "runs = 3")).unwrap();
    let (ok, _, stderr) = raig(&[
        "experiment",
        "merge",
        s(&dirs[0]),
        s(&dirs[1]),
        "-o",
        s(&merged),
    ]);
    assert!(!ok);
    assert!(stderr.contains("changed"), "{stderr}");
}

/// Case 6: a tuning segment of a fraction of a frame is refused at once, naming the key, from
/// the CLI and from an experiment's `[[tune]]`.
#[test]
fn case_6_tune_refuses_a_segment_too_short_or_too_many() {
    let d = fresh_dir("hardening-tune");
    let spec = d.join("spec.toml");
    let input = mimu(1);
    let started = std::time::Instant::now();
    let tune = |text: &str| {
        std::fs::write(&spec, text).unwrap();
        let (ok, _, stderr) = raig(&[
            "tune",
            s(&input),
            "--gyros",
            "imu*_gz",
            "--scale",
            "0.06097561",
            "--spec",
            s(&spec),
            "-o",
            s(&d.join("t.toml")),
        ]);
        assert!(!ok, "{text}");
        stderr
    };
    let stderr = tune("calibration = \"20s\"\nsegment = \"0.01s\"\nmax_iterations = 1\n");
    assert!(
        stderr.contains("segment") && stderr.contains("at least 8 frames"),
        "{stderr}"
    );
    // 0.5 s is 31 frames, but cuts the file into more than 1000 segments.
    let stderr =
        tune("calibration = \"20s\"\nsegment = \"0.5s\"\nwarmup = \"0s\"\nmax_iterations = 1\n");
    assert!(
        stderr.contains("segment") && stderr.contains("at most 1000 segments"),
        "{stderr}"
    );
    let experiment = TINY.replace(
        "[[filters]]\nlabel = \"mean\"",
        "[[tune]]\noutput = \"t.toml\"\nspec = { segment = \"0.01s\", max_iterations = 1 }\n[tune.data]\ntype = \"simulator\"\npreset = \"paper-servo\"\nduration = \"6min\"\nseed = 11\nn_gyros = 4\n\n[[filters]]\nlabel = \"tuned\"\ntuned = \"t.toml\"\n\n[[filters]]\nlabel = \"mean\"",
    );
    let file = d.join("e.toml");
    std::fs::write(&file, experiment).unwrap();
    let (ok, _, stderr) = raig(&["experiment", s(&file), "-o", s(&d.join("o"))]);
    assert!(!ok);
    assert!(stderr.contains("segment"), "{stderr}");
    assert!(started.elapsed().as_secs() < 120, "refused, not run");
}

/// exp1 with one reading of `column` at `line` (1 = the header) set to `value`.
fn edited_exp1(d: &Path, name: &str, edit: impl Fn(usize, &mut Vec<String>, usize)) -> PathBuf {
    let text = std::fs::read_to_string(mimu(1)).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    let columns: Vec<&str> = header.split(',').collect();
    let mut out = String::with_capacity(text.len());
    out.push_str(header);
    out.push('\n');
    for (k, line) in lines.enumerate() {
        let mut fields: Vec<String> = line.split(',').map(str::to_string).collect();
        let column = columns.iter().position(|c| *c == "imu3_gz").unwrap();
        edit(k + 2, &mut fields, column);
        out.push_str(&fields.join(","));
        out.push('\n');
    }
    let path = d.join(name);
    std::fs::write(&path, out).unwrap();
    path
}

/// Case 7: one reading far beyond the full scale is a fault of its gyro at its frame: the
/// in-memory RAIG filter runs, with and without --full-scale, and the heading is the clean
/// file's to within a hundredth of a degree.
#[test]
fn case_7_a_wild_reading_is_a_fault_not_a_grid_size() {
    let d = fresh_dir("hardening-wild");
    let wild = edited_exp1(&d, "wild.csv", |line, f, c| {
        if line == 5001 {
            f[c] = "2000000".into();
        }
    });
    let clean = mimu(1);
    for extra in [
        &["--filter", "hmm", "--full-scale", "2000"][..],
        &["--filter", "hmm"][..],
    ] {
        let (ok, _, stderr) = raig(&filter_args(s(&wild), s(&d.join("w.csv")), extra));
        assert!(ok, "{extra:?}: {stderr}");
        let (ok, _, clean_err) = raig(&filter_args(s(&clean), s(&d.join("c.csv")), extra));
        assert!(ok, "{clean_err}");
        let (a, b) = (final_heading(&stderr), final_heading(&clean_err));
        assert!((a - b).abs() < 0.01, "{extra:?}: {a} against {b}");
        assert!(
            stderr.contains("imu3_gz"),
            "the reading is reported: {stderr}"
        );
    }
}

/// Case 8: `olc` excludes a constant gyro as the other filters do, and no filter lets it move
/// the heading: each is within 2 deg of the same filter on the other seven gyros (17 to 56 deg
/// off before, through the all-gyro fallback at saturation).
#[test]
fn case_8_a_constant_gyro_is_excluded_by_every_filter() {
    let d = fresh_dir("hardening-constant");
    let constant = edited_exp1(&d, "const.csv", |_, f, c| f[c] = "7".into());
    let clean = mimu(1);
    for filter in ["olc", "mean", "hmm", "kalman"] {
        let (ok, _, stderr) = raig(&filter_args(
            s(&constant),
            s(&d.join("c.csv")),
            &["--filter", filter],
        ));
        assert!(ok, "{filter}: {stderr}");
        assert!(
            stderr.contains("imu3_gz: excluded 100.00% of frames"),
            "{filter}: {stderr}"
        );
        let mut args = vec!["filter", s(&clean)];
        args.extend([
            "--gyros",
            "imu[0-24-7]_gz",
            "--scale",
            "0.06097561",
            "--calibration",
            "20s",
            "--filter",
            filter,
            "-o",
        ]);
        let seven = d.join("seven.csv");
        args.push(s(&seven));
        let (ok, _, seven_err) = raig(&args);
        assert!(ok, "{seven_err}");
        let (a, b) = (final_heading(&stderr), final_heading(&seven_err));
        assert!(
            (a - b).abs() < 2.0,
            "{filter}: {a} with the dead gyro, {b} without"
        );
    }
}

/// Case 9: an error quotes at most about 80 characters of its input, control bytes escaped.
#[test]
fn case_9_errors_quote_little_of_their_input() {
    let d = fresh_dir("hardening-quotes");
    let long = d.join("long.csv");
    std::fs::write(
        &long,
        format!("t_s,g0\n0,1\n0.01,{}x\n", "9".repeat(10_000_000)),
    )
    .unwrap();
    let (ok, _, stderr) = raig(&["info", s(&long)]);
    assert!(!ok);
    assert!(stderr.len() < 2000, "{} bytes of error", stderr.len());
    let binary = d.join("binary.csv");
    std::fs::write(&binary, b"\x1b[31mt_s\x07,\x00g0\n0,1\n").unwrap();
    let (ok, _, stderr) = raig(&["info", s(&binary), "--gyros", "nothing"]);
    assert!(!ok);
    assert!(
        !stderr.contains('\x1b') && !stderr.contains('\x07'),
        "{stderr:?}"
    );
    assert!(stderr.contains("\\u{1b}"), "{stderr:?}");
}

/// Case 10: outputs follow the umask (0644 under the usual 022), as a file the shell makes.
#[test]
fn case_10_outputs_follow_the_umask() {
    use std::os::unix::fs::PermissionsExt;
    let d = fresh_dir("hardening-modes");
    let probe = d.join("probe");
    std::fs::File::create(&probe).unwrap();
    let expected = std::fs::metadata(&probe).unwrap().permissions().mode() & 0o777;
    let out = d.join("out.csv");
    let (ok, _, stderr) = raig(&filter_args(s(&mimu(1)), s(&out), &[]));
    assert!(ok, "{stderr}");
    let mode = std::fs::metadata(&out).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode, expected, "{mode:o} against {expected:o}");
    let file = d.join("e.toml");
    std::fs::write(&file, TINY).unwrap();
    let (ok, _, stderr) = raig(&["experiment", s(&file), "-o", s(&d.join("o"))]);
    assert!(ok, "{stderr}");
    for entry in std::fs::read_dir(d.join("o")).unwrap() {
        let path = entry.unwrap().path();
        let mode = std::fs::metadata(&path).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, expected, "{}: {mode:o}", path.display());
    }
}

/// Case 11: the messages the probe found unclear.
#[test]
fn case_11_messages_name_things_once_and_fully() {
    let d = fresh_dir("hardening-messages");
    let input = mimu(1);
    // stdin named once.
    let mut child = Command::new(env!("CARGO_BIN_EXE_raig"))
        .args(["filter", "-", "--stream", "-o", "-"])
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(b"t_s,g0,g1\n0,1,2\n0.01,1\n")
        .unwrap();
    let stderr = String::from_utf8_lossy(&child.wait_with_output().unwrap().stderr).into_owned();
    assert!(stderr.contains("<stdin>, line 3"), "{stderr}");
    assert!(!stderr.contains("<stdin>: <stdin>"), "{stderr}");
    // A malformed TOML file named once.
    let bad = d.join("malformed.toml");
    std::fs::write(&bad, "type = \"mean\n").unwrap();
    let (ok, _, stderr) = raig(&filter_args(
        s(&input),
        s(&d.join("o.csv")),
        &["--config", s(&bad)],
    ));
    assert!(!ok);
    assert_eq!(stderr.matches("malformed.toml").count(), 1, "{stderr}");
    // --set names the full key.
    let (ok, _, stderr) = raig(&["config", "mean", "--set", "faults.bogus=1"]);
    assert!(!ok);
    assert!(stderr.contains("`faults.bogus`"), "{stderr}");
    let (ok, _, stderr) = raig(&["config", "mean", "--set", "faults.stuck_time_s=abc"]);
    assert!(!ok);
    assert!(stderr.contains("`faults.stuck_time_s`"), "{stderr}");
    // A directory as the output file, a file as the output folder.
    let (ok, _, stderr) = raig(&filter_args(s(&input), &format!("{}/", d.display()), &[]));
    assert!(!ok);
    assert!(stderr.contains("is a directory"), "{stderr}");
    let afile = d.join("afile");
    std::fs::write(&afile, "mine\n").unwrap();
    let file = d.join("e.toml");
    std::fs::write(&file, TINY).unwrap();
    let (ok, _, stderr) = raig(&["experiment", s(&file), "-o", s(&afile)]);
    assert!(!ok);
    assert!(stderr.contains("it is a file"), "{stderr}");
    assert_eq!(std::fs::read_to_string(&afile).unwrap(), "mine\n");
    // A negative duration names its full key.
    std::fs::write(&file, TINY.replace("\"8min\"", "\"-5min\"")).unwrap();
    let (ok, _, stderr) = raig(&["experiment", s(&file), "-o", s(&d.join("o"))]);
    assert!(!ok);
    assert!(stderr.contains("data.duration"), "{stderr}");
    // At 1 MHz the calibration error suggests a period the recording holds, not the one it
    // refused, and the suggestion runs.
    let fast = d.join("mhz.csv");
    let mut text = String::from("t_s,g0,g1\n");
    for k in 0..200_000u32 {
        let noise = f64::from(k.wrapping_mul(2_654_435_761) % 1000) / 1e4;
        text.push_str(&format!("{},{noise},{}\n", f64::from(k) * 1e-6, -noise));
    }
    std::fs::write(&fast, text).unwrap();
    let out = d.join("m.csv");
    let (ok, _, stderr) = raig(&["filter", s(&fast), "--calibration", "10s", "-o", s(&out)]);
    assert!(!ok);
    let suggested = stderr
        .rsplit_once("--calibration ")
        .and_then(|(_, rest)| rest.split(')').next())
        .unwrap_or_else(|| panic!("{stderr}"))
        .to_string();
    assert_ne!(suggested, "10s", "{stderr}");
    let (ok, _, stderr) = raig(&[
        "filter",
        s(&fast),
        "--calibration",
        &suggested,
        "-o",
        s(&out),
    ]);
    assert!(ok, "{suggested}: {stderr}");
    // With fault handling off, no exclusion is claimed.
    let (ok, _, stderr) = raig(&filter_args(
        s(&input),
        s(&d.join("o.csv")),
        &["--set", "faults.enabled=false"],
    ));
    assert!(ok, "{stderr}");
    assert!(!stderr.contains("excluded"), "{stderr}");
    // Array values beyond physical sense are refused, naming the IMU and key.
    let array = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../arrays/mimu4444-board.toml"),
    )
    .unwrap();
    for (from, to, key) in [
        ("scale = 0.060975609756097560", "scale = 1e300", "`scale`"),
        (
            "name = \"imu4\"\ngyro = { x = \"imu4_gx\", y = \"imu4_gy\", z = \"imu4_gz\" }\naxes = \"x,y,z\"",
            "name = \"imu4\"\ngyro = { x = \"imu4_gx\", y = \"imu4_gy\", z = \"imu4_gz\" }\nrpy_deg = [0.0, 0.0, 1e300]",
            "imu `imu4`.rpy_deg",
        ),
        ("name = \"imu4\"", "name = \"\"", "imu[4].name"),
    ] {
        assert!(array.contains(from), "{from}");
        let edited = d.join("a.toml");
        std::fs::write(&edited, array.replacen(from, to, 1)).unwrap();
        let (ok, _, stderr) = raig(&["array", "check", s(&edited), s(&input)]);
        assert!(!ok, "{to}");
        assert!(stderr.contains(key), "{stderr}");
    }
}
