//! `raig filter --stream`: the bounded-memory path gives the in-memory output bit for bit
//! (columns and arrays, one body axis or three and the attitude, integrated or the `6d` filter's
//! on the accelerometers, every frame or after the calibration), reads stdin and writes stdout
//! a row at a time (the first estimate arrives before the last frame is written), and reports
//! what it cannot know ahead (clipping) instead of guessing.

use std::io::{BufRead, BufReader, Write};

use std::process::{Command, Stdio};

mod common;
use common::{mimu, raig, shared_data, temp_dir};

fn arrays(name: &str) -> String {
    std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../arrays")
        .join(name)
        .display()
        .to_string()
}

#[test]
fn streamed_output_is_the_in_memory_output_bit_for_bit() {
    let dir = temp_dir("stream_equal");
    let exp1 = mimu(1);
    let exp1 = exp1.to_str().unwrap();
    let raw = shared_data().join("real/mimu4444-array/exp1-raw.csv");
    let raw_array = arrays("mimu4444-raw.toml");
    let board = arrays("mimu4444-board.toml");
    let columns = ["--gyros", "imu*_gz", "--scale", "0.060975609756097560"];
    let cases: Vec<(&str, Vec<&str>)> = vec![
        ("mean", vec![exp1]),
        ("hmm", vec![exp1]),
        ("kalman", vec![exp1, "--after-calibration"]),
        ("zupt-mean", vec![exp1]),
        ("hmm", vec![raw.to_str().unwrap(), "--array", &raw_array]),
        // Three body axes and the attitude, one stream.
        ("hmm", vec![exp1, "--array", &board, "--axes", "xyz"]),
        // The attitude filter on the accelerometers, read in the same stream.
        (
            "hmm",
            vec![exp1, "--array", &board, "--axes", "xyz", "--attitude", "6d"],
        ),
        (
            "mean",
            vec![
                exp1,
                "--array",
                &board,
                "--axes",
                "xyz",
                "--attitude",
                "6d",
                "--after-calibration",
            ],
        ),
        (
            "zupt-mean",
            vec![raw.to_str().unwrap(), "--array", &raw_array, "--axes", "zx"],
        ),
    ];
    for (k, (filter, input)) in cases.iter().enumerate() {
        let mut base: Vec<&str> = vec!["filter"];
        base.extend(input.iter().copied());
        if !input.contains(&"--array") {
            base.extend(columns);
        }
        base.extend([
            "--filter",
            filter,
            "--calibration",
            "20s",
            "--full-scale",
            "2000",
        ]);
        let memory = dir.join(format!("{k}-memory.csv"));
        let streamed = dir.join(format!("{k}-stream.csv"));
        let mut a = base.clone();
        a.extend(["-o", memory.to_str().unwrap()]);
        let (ok, _, stderr) = raig(&a);
        assert!(ok, "{stderr}");
        let mut b = base.clone();
        b.extend(["--stream", "-o", streamed.to_str().unwrap()]);
        let (ok, _, stderr) = raig(&b);
        assert!(ok, "{stderr}");
        assert!(stderr.contains("37439 frames read"), "{stderr}");
        let (m, s) = (
            std::fs::read(&memory).unwrap(),
            std::fs::read(&streamed).unwrap(),
        );
        assert!(
            m.len() > 1000 && m == s,
            "{filter} {input:?}: streamed output differs"
        );
    }
}

#[test]
fn stdin_to_stdout_gives_the_first_estimate_before_the_last_frame_is_written() {
    let exp1 = std::fs::read_to_string(mimu(1)).unwrap();
    let lines: Vec<&str> = exp1.lines().collect();
    // The header, the 20-s calibration and a second more: 1,314 rows of 37,439.
    let first_part = 1 + 1251 + 62;
    let mut child = Command::new(env!("CARGO_BIN_EXE_raig"))
        .args([
            "filter",
            "-",
            "--gyros",
            "imu*_gz",
            "--scale",
            "0.06097561",
            "--filter",
            "hmm",
            "--calibration",
            "20s",
            "--full-scale",
            "2000",
            "-o",
            "-",
        ])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    // Lines of stdout as they arrive, on their own thread (a full pipe must not block raig).
    let stdout = BufReader::new(child.stdout.take().unwrap());
    let (send, receive) = std::sync::mpsc::channel::<String>();
    let reader = std::thread::spawn(move || {
        for line in stdout.lines() {
            if send.send(line.unwrap()).is_err() {
                break;
            }
        }
    });
    for line in &lines[..first_part] {
        writeln!(stdin, "{line}").unwrap();
    }
    stdin.flush().unwrap();
    // The pipe stays open: these lines can only come from rows already read.
    let wait = std::time::Duration::from_secs(120);
    let header = receive.recv_timeout(wait).unwrap();
    assert_eq!(header, "t_s,rate_dps,heading_deg,rate_std_dps");
    let mut last = String::new();
    for _ in 0..first_part - 1 {
        last = receive
            .recv_timeout(wait)
            .expect("an estimate for every frame written so far");
    }
    let t: f64 = last.split(',').next().unwrap().parse().unwrap();
    let t_written: f64 = lines[first_part - 1]
        .split(',')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert_eq!(
        t, t_written,
        "the estimate of the last frame written so far"
    );
    for line in &lines[first_part..] {
        writeln!(stdin, "{line}").unwrap();
    }
    drop(stdin);
    reader.join().unwrap();
    let rest = receive.try_iter().count();
    let status = child.wait().unwrap();
    assert!(status.success());
    assert_eq!(first_part - 1 + rest, lines.len() - 1);
}

#[test]
fn a_stream_says_what_it_cannot_know_and_refuses_what_needs_the_whole_log() {
    let dir = temp_dir("stream_refuse");
    let out = dir.join("o.csv");
    let exp1 = mimu(1);
    let base = [
        "filter",
        exp1.to_str().unwrap(),
        "--gyros",
        "imu*_gz",
        "--scale",
        "0.06097561",
        "--calibration",
        "20s",
        "--stream",
        "-o",
        out.to_str().unwrap(),
    ];
    let (ok, _, stderr) = raig(&base);
    assert!(ok, "{stderr}");
    assert!(
        stderr.contains("does not search the data for clipping"),
        "{stderr}"
    );
    let mut smooth = base.to_vec();
    smooth.extend(["--filter", "hmm", "--smooth", "viterbi"]);
    let (ok, _, stderr) = raig(&smooth);
    assert!(!ok && stderr.contains("needs the whole log"), "{stderr}");
    // A bad row is named with its line, as the in-memory reader names it.
    let bad = dir.join("bad.csv");
    let mut text: Vec<String> = std::fs::read_to_string(&exp1)
        .unwrap()
        .lines()
        .take(2000)
        .map(str::to_string)
        .collect();
    text[1500].insert(0, 'x');
    std::fs::write(&bad, text.join("\n")).unwrap();
    let mut args = base.to_vec();
    args[1] = bad.to_str().unwrap();
    let (ok, _, stderr) = raig(&args);
    assert!(!ok && stderr.contains("line 1501"), "{stderr}");
}

/// Everything a frame source gives, as text: each frame, then how it ended.
fn drain(source: &mut dyn raig_fuse::FrameSource) -> Vec<String> {
    let mut seen = vec![format!("{:?}", source.gyro_names())];
    loop {
        match source.next_frame() {
            Ok(Some(f)) => seen.push(format!("{f:?}")),
            Ok(None) => {
                seen.push("end".into());
                break;
            }
            Err(e) => {
                seen.push(format!("error: {e}"));
                break;
            }
        }
    }
    seen
}

#[test]
fn a_prefetched_stream_gives_the_frames_and_the_error_of_the_direct_one() {
    use raig_io::Prefetched;
    let columns = raig_io::ColumnSelection {
        truth_rate: Some("truth_rate_dps".into()),
        ..raig_io::ColumnSelection::default()
    };
    // Past two batches of frames, with and without a bad row in the third batch.
    for bad_row in [None, Some(9000)] {
        let mut text = String::from("t_s,g1,g2,truth_rate_dps\n");
        for k in 0..10_000 {
            if Some(k) == bad_row {
                text.push_str(&format!("{},x,2,0\n", k as f64 * 0.01));
            } else {
                text.push_str(&format!(
                    "{},{},{},0.5\n",
                    k as f64 * 0.01,
                    k % 7,
                    -(k as f64)
                ));
            }
        }
        let open = || {
            raig_io::CsvFrames::new(std::io::Cursor::new(text.clone()), "x.csv", &columns, None)
                .unwrap()
        };
        let direct = drain(&mut open());
        let mut prefetched = Prefetched::new(open());
        let ahead = drain(&mut prefetched);
        // Past its end or its error, a prefetched source gives nothing more.
        assert!(matches!(prefetched.next_frame(), Ok(None)));
        let differ = direct.iter().zip(&ahead).position(|(a, b)| a != b);
        assert_eq!(
            (direct.len(), differ.map(|k| (&direct[k], &ahead[k]))),
            (ahead.len(), None)
        );
        match bad_row {
            Some(_) => assert!(
                direct[direct.len() - 1].contains("line 9002"),
                "{:?}",
                direct.last()
            ),
            None => assert_eq!(direct.len(), 10_000 + 2),
        }
    }
}
