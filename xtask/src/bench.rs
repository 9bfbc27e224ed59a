//! `cargo xtask bench`: raig beside its Python peers, in one run on this machine, with ratios.
//! Peers are installed into `target/peer-venv` from `xtask/peers/requirements.txt`.

use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{Context, ensure};
use serde_json::Value;

use crate::util::{
    build_release, build_release_bin, build_release_target, floats, peer_python, root, run,
    run_measured,
};

/// One OADEV comparison: returns (raig seconds all threads, raig 1 thread, allantools, max
/// relative difference).
fn oadev_case(
    python: &Path,
    raig_peer: &Path,
    label: &str,
    samples: usize,
    factors: &[usize],
    peer_repeat: usize,
) -> anyhow::Result<()> {
    let dir = root().join("target/xtask-bench");
    std::fs::create_dir_all(&dir)?;
    let data = dir.join(format!("{label}.f64"));
    let peer_json = dir.join(format!("{label}.allantools.json"));
    let factor_list = factors
        .iter()
        .map(|m| m.to_string())
        .collect::<Vec<_>>()
        .join(",");
    let factor_file = dir.join(format!("{label}.factors"));
    std::fs::write(&factor_file, &factor_list)?;
    eprintln!(
        "xtask: allantools.oadev, {label}: {samples} samples, {} taus ...",
        factors.len()
    );
    run(Command::new(python)
        .arg(root().join("xtask/peers/allan_bench.py"))
        .args(["--samples", &samples.to_string()])
        .arg("--factors-file")
        .arg(&factor_file)
        .args(["--repeat", &peer_repeat.to_string()])
        .arg("--data")
        .arg(&data)
        .arg("--out")
        .arg(&peer_json))?;
    let peer: Value = serde_json::from_str(&std::fs::read_to_string(&peer_json)?)?;
    let mut raig_runs = Vec::new();
    for threads in [0usize, 1] {
        let out = run(Command::new(raig_peer)
            .args(["oadev", "--threads", &threads.to_string()])
            .args(["--repeat", &peer_repeat.to_string()])
            .arg("--factors-file")
            .arg(&factor_file)
            .arg("--data")
            .arg(&data))?;
        raig_runs.push(serde_json::from_str::<Value>(&out)?);
    }
    let peer_m = floats(&peer, "m")?;
    let peer_dev = floats(&peer, "oadev")?;
    let raig_m = floats(&raig_runs[0], "m")?;
    let raig_dev = floats(&raig_runs[0], "oadev")?;
    let mut worst: f64 = 0.0;
    let mut compared = 0;
    for (m, d) in peer_m.iter().zip(&peer_dev) {
        if let Some(i) = raig_m.iter().position(|x| x == m) {
            worst = worst.max((raig_dev[i] - d).abs() / d.abs());
            compared += 1;
        }
    }
    ensure!(
        compared > 0,
        "{label}: no tau in common between raig and allantools"
    );
    let peer_s = peer["seconds"].as_f64().unwrap_or(f64::NAN);
    let all_s = raig_runs[0]["seconds"].as_f64().unwrap_or(f64::NAN);
    let one_s = raig_runs[1]["seconds"].as_f64().unwrap_or(f64::NAN);
    let curve_s = raig_runs[0]["seconds_curve"].as_f64().unwrap_or(f64::NAN);
    let threads = raig_runs[0]["threads"].as_u64().unwrap_or(0);
    println!(
        "| oadev {label} | {samples} | {compared} | {peer_s:.3} | {one_s:.4} | {all_s:.4} ({threads} threads) | {:.1}x | {:.1}x | {curve_s:.4} ({:.1}x) | {worst:.1e} |",
        peer_s / one_s,
        peer_s / all_s,
        peer_s / curve_s
    );
    ensure!(
        worst <= 1e-9,
        "{label}: raig and allantools differ by {worst:e} relative (limit 1e-9)"
    );
    Ok(())
}

/// Octave averaging factors with at least 2 terms for `samples` rate samples.
fn octave(samples: usize) -> Vec<usize> {
    let n_phase = samples + 1;
    std::iter::successors(Some(1usize), |m| Some(m * 2))
        .take_while(|&m| n_phase >= 2 * m + 2)
        .collect()
}

/// `cargo xtask bench allan`: `allantools.oadev` and raig on the same data, best of the same
/// number of runs. "raig s" is what allantools returns (deviations and term counts) from the
/// rates, with raig forming the angles in the record's buffer (`Phase::from_rates_vec`); "raig
/// full curve" is `raig allan`'s path: a new angle buffer and chi-squared intervals per point.
pub fn allan() -> anyhow::Result<()> {
    let python = peer_python()?;
    let raig_peer = build_release()?;
    println!("\n## Overlapping Allan deviation: raig vs allantools (`cargo xtask bench allan`)\n");
    println!(
        "| case | samples | taus compared | allantools s | raig s (1 thread) | raig s | ratio (1 thread) | ratio | raig full curve s (ratio) | max rel. diff |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    oadev_case(
        &python,
        &raig_peer,
        "octave-25h",
        9_000_000,
        &octave(9_000_000),
        3,
    )?;
    let all: Vec<usize> = (1..=(100_000 + 1 - 2) / 2).collect();
    oadev_case(&python, &raig_peer, "all-100k", 100_000, &all, 1)?;
    Ok(())
}

/// Where the Rust tests find the filterpy golden cases: per-gyro noise levels (the dense
/// algorithm) and pooled ones (the structured algorithm).
const KALMAN_GOLDEN: &str = "raig-filters/tests/data/kalman-filterpy-golden.json";
const KALMAN_GOLDEN_STRUCTURED: &str =
    "raig-filters/tests/data/kalman-filterpy-golden-structured.json";

/// One Kalman case of `cargo xtask bench kalman`.
struct KalmanCase {
    n: usize,
    frames: usize,
    /// `raig-peer kalman` flags beyond `--n` and `--frames`.
    flags: &'static [&'static str],
    /// What the table calls the model.
    model: &'static str,
    /// The golden file this case writes with `--update-golden`.
    golden: Option<&'static str>,
}

/// The comparison's cases: the golden ones at n = 8, then the paper's array.
const KALMAN_CASES: [KalmanCase; 5] = [
    KalmanCase {
        n: 8,
        frames: 600,
        flags: &["--rho=-0.01"],
        model: "per-gyro sigma, rho = -0.01",
        golden: Some(KALMAN_GOLDEN),
    },
    KalmanCase {
        n: 8,
        frames: 600,
        flags: &["--rho=-0.01", "--pooled"],
        model: "pooled sigma, rho = -0.01",
        golden: Some(KALMAN_GOLDEN_STRUCTURED),
    },
    KalmanCase {
        n: 72,
        frames: 2000,
        flags: &["--rho=-0.01"],
        model: "per-gyro sigma, rho = -0.01",
        golden: None,
    },
    KalmanCase {
        n: 72,
        frames: 2000,
        flags: &["--rho=-0.01", "--pooled"],
        model: "pooled sigma, rho = -0.01",
        golden: None,
    },
    KalmanCase {
        n: 72,
        frames: 2000,
        flags: &["--empirical", "--pooled"],
        model: "pooled sigma, empirical C",
        golden: None,
    },
];

/// One Kalman comparison: raig's time-varying filter and filterpy's `KalmanFilter` on the same
/// case; returns (raig s/step, filterpy s/step, max relative difference, the case, filterpy's).
fn kalman_case(
    python: &Path,
    raig_peer: &Path,
    case: &KalmanCase,
    tag: usize,
) -> anyhow::Result<(f64, f64, f64, Value, Value)> {
    let dir = root().join("target/xtask-bench");
    std::fs::create_dir_all(&dir)?;
    let case_path = dir.join(format!("kalman-{}-{tag}.json", case.n));
    let peer_path = dir.join(format!("kalman-{}-{tag}.filterpy.json", case.n));
    run(Command::new(raig_peer)
        .args([
            "kalman",
            "--n",
            &case.n.to_string(),
            "--frames",
            &case.frames.to_string(),
        ])
        .args(case.flags)
        .arg("--out")
        .arg(&case_path))?;
    eprintln!(
        "xtask: filterpy KalmanFilter, n = {}, {}, {} steps ...",
        case.n, case.model, case.frames
    );
    run(Command::new(python)
        .arg(root().join("xtask/peers/kalman_bench.py"))
        .arg("--case")
        .arg(&case_path)
        .arg("--out")
        .arg(&peer_path))?;
    let ours_case: Value = serde_json::from_str(&std::fs::read_to_string(&case_path)?)?;
    let peer: Value = serde_json::from_str(&std::fs::read_to_string(&peer_path)?)?;
    let ours = floats(&ours_case, "raig_rates")?;
    let theirs = floats(&peer, "rates")?;
    ensure!(
        ours.len() == theirs.len(),
        "n = {}: rate counts differ",
        case.n
    );
    let worst = ours
        .iter()
        .zip(&theirs)
        .map(|(a, b)| (a - b).abs() / b.abs().max(1.0))
        .fold(0.0f64, f64::max);
    let raig_s = ours_case["raig_seconds_per_step"]
        .as_f64()
        .unwrap_or(f64::NAN);
    let peer_s = peer["seconds_per_step"].as_f64().unwrap_or(f64::NAN);
    Ok((raig_s, peer_s, worst, ours_case, peer))
}

/// `cargo xtask bench kalman [--update-golden]`: equivalence with filterpy to 1e-9 and the time
/// per step side by side, for the dense (per-gyro noise levels) and the structured (pooled
/// levels, uniform or empirical correlation) algorithms, at 8 gyros and at the paper's 72.
pub fn kalman(update_golden: bool) -> anyhow::Result<()> {
    let python = peer_python()?;
    let raig_peer = build_release()?;
    println!("\n## Kalman filter: raig vs filterpy (`cargo xtask bench kalman`)\n");
    println!(
        "| gyros (states) | model | raig algorithm | steps | filterpy us/step | raig us/step | ratio | max rel. diff of the rates |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    for (tag, case) in KALMAN_CASES.iter().enumerate() {
        let (raig_s, peer_s, worst, ours, peer) = kalman_case(&python, &raig_peer, case, tag)?;
        let n = case.n;
        println!(
            "| {n} ({}) | {} | {} | {} | {:.1} | {:.2} | {:.0}x | {worst:.1e} |",
            n + 1,
            case.model,
            ours["algorithm"].as_str().unwrap_or("?"),
            case.frames,
            peer_s * 1e6,
            raig_s * 1e6,
            peer_s / raig_s
        );
        // filterpy's dense form (and raig's) at n = 72 with the uninformative rate prior
        // (p_rate = 1e4 (deg/s)^2) loses about eight digits in the first update's factor of
        // S (condition number ~ n p_rate / sigma^2 = 3e8; `cargo test -p raig-filters --test
        // kalman structured_is_exact` measures raig's dense form at 1.7e-9 from the closed form
        // and the structured one at 1e-15), so the n = 72 cases are held to 1e-8, the others
        // to 1e-9.
        let ill_conditioned = n > 8;
        let limit = if ill_conditioned { 1e-8 } else { 1e-9 };
        ensure!(
            worst <= limit,
            "n = {n}, {}: raig and filterpy differ by {worst:e} relative (limit {limit:e})",
            case.model
        );
        if let (true, Some(golden_path)) = (update_golden, case.golden) {
            // A short prefix keeps the golden file small.
            let keep = 200;
            let golden = serde_json::json!({
                "about": format!("raig's Kalman model (8 simulated gyros, paper-servo, {}) and filterpy's KalmanFilter rates on it; written by `cargo xtask bench kalman --update-golden`", case.model),
                "peer": peer["peer"],
                "model": ours["model"],
                "readings": ours["readings"].as_array().map(|r| r[..keep].to_vec()),
                "filterpy_rates": peer["rates"].as_array().map(|r| r[..keep].to_vec()),
            });
            let path = root().join(golden_path);
            std::fs::create_dir_all(path.parent().expect("a folder"))?;
            std::fs::write(&path, serde_json::to_string_pretty(&golden)?)?;
            eprintln!("xtask: wrote {}", path.display());
        }
    }
    Ok(())
}

/// `cargo xtask bench hmm`: raig's dense forward path beside hmmlearn's `forward_scaling` on
/// the same 128-state problem (same transition matrix, same frame likelihoods).
pub fn hmm() -> anyhow::Result<()> {
    let python = peer_python()?;
    let raig_peer = build_release()?;
    let dir = root().join("target/xtask-bench/hmm-dense");
    eprintln!("xtask: dense forward pass, 128 states, 20000 frames ...");
    run(Command::new(&raig_peer)
        .args(["hmm-dense", "--states", "128", "--frames", "20000", "--out"])
        .arg(&dir))?;
    let peer_path = dir.join("hmmlearn.json");
    run(Command::new(&python)
        .arg(root().join("xtask/peers/hmm_bench.py"))
        .arg("--dir")
        .arg(&dir)
        .arg("--out")
        .arg(&peer_path))?;
    let ours: Value = serde_json::from_str(&std::fs::read_to_string(dir.join("raig.json"))?)?;
    let theirs: Value = serde_json::from_str(&std::fs::read_to_string(&peer_path)?)?;
    let (a, b) = (
        ours["log_likelihood"].as_f64().unwrap_or(f64::NAN),
        theirs["log_likelihood"].as_f64().unwrap_or(f64::NAN),
    );
    let diff = (a - b).abs() / b.abs();
    let (ra, pe) = (
        ours["seconds_per_step"].as_f64().unwrap_or(f64::NAN),
        theirs["seconds_per_step"].as_f64().unwrap_or(f64::NAN),
    );
    println!("\n## Dense forward pass: raig vs hmmlearn (`cargo xtask bench hmm`)\n");
    println!(
        "| states | frames | hmmlearn us/step | raig us/step | ratio | log-likelihood rel. diff |"
    );
    println!("|---|---|---|---|---|---|");
    println!(
        "| 128 | 20000 | {:.2} | {:.2} | {:.1}x | {diff:.1e} |",
        pe * 1e6,
        ra * 1e6,
        pe / ra
    );
    ensure!(
        diff <= 1e-9,
        "raig and hmmlearn log-likelihoods differ by {diff:e} relative"
    );
    Ok(())
}

/// `cargo xtask bench python`: the Python package (installed into the peer venv from
/// `raig-py`) beside allantools in one process, and the streaming filter's cost per step
/// from Python (`xtask/peers/python_bench.py`).
pub fn python() -> anyhow::Result<()> {
    let python = peer_python()?;
    let root = root();
    eprintln!("xtask: pip install ./raig-py into the peer venv (release build) ...");
    run(Command::new(&python).current_dir(&root).args([
        "-m",
        "pip",
        "install",
        "--quiet",
        "./raig-py",
    ]))?;
    let data = std::env::var_os("RAIG_SHARED_DATA")
        .map_or_else(|| root.join("../shared/data"), PathBuf::from)
        .join("real/adis16405-static/session1.csv");
    ensure!(
        data.exists(),
        "{} is missing (set RAIG_SHARED_DATA)",
        data.display()
    );
    let out = run(Command::new(&python)
        .arg(root.join("xtask/peers/python_bench.py"))
        .arg("--adis")
        .arg(&data))?;
    print!("{out}");
    Ok(())
}

/// `cargo xtask bench csv`: reading a 9-million-row, two-column CSV (201 MB, written once into
/// `target/xtask-bench/`) with pandas' `read_csv` and with raig's reader (what `raig info` and
/// `raig filter` use), on one core and on all (pandas 3 parses on several threads, so its
/// 1-core run is pinned to one); the column sums must agree. Then the whole
/// job of an Allan analysis of that file: `pandas.read_csv` + `allantools.oadev` (octave taus,
/// timed inside Python, imports excluded) against the `raig allan --deviations oadev` process
/// (start to exit, confidence intervals included); the deviations must agree.
pub fn csv() -> anyhow::Result<()> {
    let python = peer_python()?;
    let raig_peer = build_release()?;
    let raig = build_release_bin("raig")?;
    let dir = root().join("target/xtask-bench");
    std::fs::create_dir_all(&dir)?;
    let file = dir.join("csv-9M.csv");
    // The peer script with `flags`, its JSON result written to `out` in `dir`.
    let pandas = |flags: &[&str], out: &str| -> anyhow::Result<Value> {
        let out = dir.join(out);
        run(Command::new(&python)
            .arg(root().join("xtask/peers/csv_bench.py"))
            .args(["--rows", "9000000", "--repeat", "3"])
            .args(flags)
            .arg("--file")
            .arg(&file)
            .arg("--out")
            .arg(&out))?;
        Ok(serde_json::from_str(&std::fs::read_to_string(&out)?)?)
    };
    eprintln!("xtask: pandas read_csv (writing the file first if missing) ...");
    let peer = pandas(&["--allan"], "csv-9M.pandas.json")?;
    // pandas 3 parses on several threads: the 1-thread comparison pins it to one core.
    eprintln!("xtask: pandas read_csv on one core ...");
    let peer_one = pandas(&["--one-core"], "csv-9M.pandas-one-core.json")?;
    let ours = |threads: &str| -> anyhow::Result<Value> {
        let out = run(Command::new(&raig_peer)
            .args(["csv", "--threads", threads, "--file"])
            .arg(&file))?;
        Ok(serde_json::from_str(out.trim())?)
    };
    let (one, all) = (ours("1")?, ours("0")?);
    let number = |v: &Value, key: &str| v[key].as_f64().unwrap_or(f64::NAN);
    for key in ["sum_time", "sum_rates"] {
        let (a, b) = (number(&all, key), number(&peer, key));
        let diff = (a - b).abs() / b.abs().max(1.0);
        ensure!(
            diff <= 1e-9 && number(&one, key) == a,
            "{key}: raig {a} vs pandas {b} ({diff:e} relative)"
        );
    }
    ensure!(
        number(&all, "rows") == number(&peer, "rows"),
        "row counts differ"
    );
    ensure!(
        number(&peer_one, "sum_rates") == number(&peer, "sum_rates"),
        "pandas on one core read other values"
    );
    let (pandas_one_s, pandas_s, one_s, all_s) = (
        number(&peer_one, "seconds"),
        number(&peer, "seconds"),
        number(&one, "seconds"),
        number(&all, "seconds"),
    );
    let pandas = peer["peer"].as_str().unwrap_or("pandas");
    println!("\n## Reading a CSV: raig vs pandas (`cargo xtask bench csv`)\n");
    println!(
        "| rows | MB | {pandas} s (1 core) | raig s (1 thread) | ratio (1 core) | {pandas} s ({} cores) | raig s ({} threads) | ratio |",
        peer["cores"], all["threads"]
    );
    println!("|---|---|---|---|---|---|---|---|");
    println!(
        "| {} | {:.0} | {pandas_one_s:.3} | {one_s:.3} | {:.2}x | {pandas_s:.3} | {all_s:.3} | {:.2}x |",
        number(&peer, "rows"),
        number(&peer, "bytes") / 1e6,
        pandas_one_s / one_s,
        pandas_s / all_s
    );
    let (allan_s, worst, compared) = allan_job(&raig, &file, &peer)?;
    let peer_allan_s = number(&peer, "allan_seconds");
    println!(
        "\n| whole Allan job (octave taus) | {} s | raig allan s | ratio | taus compared | max rel. diff |",
        peer["allan_peer"].as_str().unwrap_or("pandas + allantools")
    );
    println!("|---|---|---|---|---|---|");
    println!(
        "| {} rows | {peer_allan_s:.3} | {allan_s:.3} | {:.2}x | {compared} | {worst:.1e} |",
        number(&peer, "rows"),
        peer_allan_s / allan_s
    );
    Ok(())
}

/// `raig allan FILE --deviations oadev --json`, best of three wall times, and its agreement with
/// the peer's octave curve: (seconds, largest relative difference, taus compared).
fn allan_job(raig: &Path, file: &Path, peer: &Value) -> anyhow::Result<(f64, f64, usize)> {
    let mut best = f64::INFINITY;
    let mut out = String::new();
    for _ in 0..3 {
        let start = std::time::Instant::now();
        out = run(Command::new(raig).arg("allan").arg(file).args([
            "--deviations",
            "oadev",
            "--taus",
            "octave",
            "--json",
        ]))?;
        best = best.min(start.elapsed().as_secs_f64());
    }
    let ours: Value = serde_json::from_str(&out)?;
    let points = ours[0]["curves"][0]["points"]
        .as_array()
        .context("raig allan --json: no points")?;
    let ours: std::collections::HashMap<u64, f64> = points
        .iter()
        .filter_map(|p| Some((p["m"].as_u64()?, p["dev_dps"].as_f64()?)))
        .collect();
    let (theirs_m, theirs) = (floats(peer, "allan_m")?, floats(peer, "allan_oadev")?);
    let mut worst = 0.0f64;
    let mut compared = 0;
    for (m, theirs) in theirs_m.iter().zip(&theirs) {
        if let Some(ours) = ours.get(&(*m as u64)) {
            worst = worst.max((ours - theirs).abs() / theirs.abs());
            compared += 1;
        }
    }
    ensure!(
        compared >= 10 && worst <= 1e-6,
        "raig allan and allantools differ: {compared} taus compared, {worst:e} relative"
    );
    Ok((best, worst, compared))
}

/// How two CSV files of equal shape differ.
struct CsvComparison {
    rows: usize,
    differing: usize,
    /// Per column, the largest absolute difference.
    worst: Vec<(String, f64)>,
}

/// The largest difference per column of two CSV files of equal shape, and how many rows
/// differ at all.
fn compare_csv(a: &Path, b: &Path) -> anyhow::Result<CsvComparison> {
    use std::io::BufRead;
    let (fa, fb) = (
        std::io::BufReader::new(std::fs::File::open(a)?),
        std::io::BufReader::new(std::fs::File::open(b)?),
    );
    let (mut la, mut lb) = (fa.lines(), fb.lines());
    let header = la.next().transpose()?.unwrap_or_default();
    ensure!(
        lb.next().transpose()?.as_deref() == Some(header.as_str()),
        "headers differ"
    );
    let names: Vec<String> = header.split(',').map(str::to_string).collect();
    let mut worst = vec![0.0f64; names.len()];
    let (mut rows, mut differing) = (0, 0);
    for (x, y) in la.zip(lb) {
        let (x, y) = (x?, y?);
        rows += 1;
        if x == y {
            continue;
        }
        differing += 1;
        for ((w, p), q) in worst.iter_mut().zip(x.split(',')).zip(y.split(',')) {
            let d = (p.parse::<f64>()? - q.parse::<f64>()?).abs();
            *w = w.max(d);
        }
    }
    Ok(CsvComparison {
        rows,
        differing,
        worst: names.into_iter().zip(worst).collect(),
    })
}

/// `cargo xtask bench stream`: `raig filter --filter hmm` on a 6-hour, 72-gyro, 100 Hz
/// simulated servo CSV (written once into `target/xtask-bench/`), streamed and in memory
/// side by side: wall time, peak resident memory, and how the two outputs compare.
pub fn stream() -> anyhow::Result<()> {
    let raig = build_release_bin("raig")?;
    let dir = root().join("target/xtask-bench");
    std::fs::create_dir_all(&dir)?;
    let file = dir.join("servo-6h-72.csv");
    if !file.exists() {
        eprintln!(
            "xtask: simulating 6 h of 72 gyros at 100 Hz into {} ...",
            file.display()
        );
        run(Command::new(&raig)
            .args([
                "simulate",
                "--preset",
                "paper-servo",
                "--duration",
                "6h",
                "--gyros",
                "72",
                "--seed",
                "1",
                "-o",
            ])
            .arg(&file))?;
    }
    let bytes = std::fs::metadata(&file)?.len();
    let mut rows = Vec::new();
    for (label, extra) in [("--stream", true), ("in memory", false)] {
        let out = dir.join(format!(
            "servo-6h-72-hmm{}.csv",
            if extra { "-stream" } else { "" }
        ));
        let mut cmd = Command::new(&raig);
        cmd.arg("filter")
            .arg(&file)
            .args([
                "--gyros",
                "g*",
                "--filter",
                "hmm",
                "--sampling",
                "interval-mean",
                "--full-scale",
                "2000",
                "-o",
            ])
            .arg(&out);
        if extra {
            cmd.arg("--stream");
        }
        eprintln!("xtask: raig filter {label} ...");
        let (seconds, peak_mb, _) = run_measured(&mut cmd)?;
        rows.push((label, seconds, peak_mb, out));
    }
    let CsvComparison {
        rows: frames,
        differing,
        worst,
    } = compare_csv(&rows[0].3, &rows[1].3)?;
    println!("\n## raig filter on a 6-hour, 72-gyro, 100 Hz CSV (`cargo xtask bench stream`)\n");
    println!(
        "{} ({:.2} GB, {frames} frames), `--filter hmm --sampling interval-mean --full-scale 2000`\n",
        file.display(),
        bytes as f64 / 1e9
    );
    println!("| path | wall s | peak RSS MB |");
    println!("|---|---:|---:|");
    for (label, seconds, peak_mb, _) in &rows {
        println!("| {label} | {seconds:.1} | {peak_mb:.1} |");
    }
    println!(
        "\nOutputs: {differing} of {frames} rows differ; largest differences: {}",
        worst
            .iter()
            .map(|(n, w)| format!("{n} {w:.3e}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    if differing > 0 {
        println!(
            "(the streamed run's nominal sample period is the calibration segment's median spacing, the in-memory run's the whole file's)"
        );
    }
    Ok(())
}

/// `cargo xtask bench online`: the robot loop of `raig-fuse/examples/online.rs` at
/// n = 72, one axis and three, printing each run's per-frame latency (arrival to estimate).
pub fn online() -> anyhow::Result<()> {
    let example = build_release_target("raig-fuse", "--example", "online")?;
    println!("\n## The online loop (`cargo xtask bench online`)\n");
    for axes in ["z", "xyz"] {
        let out = run(Command::new(&example).args(["72", axes]))?;
        for line in out.lines() {
            println!("    {line}");
        }
    }
    Ok(())
}
