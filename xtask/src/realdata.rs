//! `cargo xtask realdata`: every registered filter that fuses a real array, and the orientation
//! peers, on the real recordings in `../shared/data/real/`, scored by `raig score`: the MIMU4444
//! board by gravity consistency across its rests, BROAD's trials against their optical truth.
//! One table per measure with 95% intervals (Student's t over moves or trials), written as
//! REALDATA.md, realdata.json and one CSV per measure; `--check` fails when a figure that holds
//! today regresses; `--update-docs` rewrites the tables in `docs/realdata.md` from the report.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{Context, bail, ensure};
use serde_json::{Value, json};
use statrs::distribution::{ContinuousCDF, StudentsT};

use crate::util::{build_release_bin, root, run, venv_python};

/// The filters on the MIMU4444 board (3 axes, the board's array file).
const MIMU_FILTERS: &[&str] = &["mean", "zupt-mean", "kalman", "hmm-paper", "hmm-still"];
/// The filters of the README's worked example (MIMU4444 exp1, the z gyros by their columns).
const WORKED_FILTERS: &[&str] = &["mean", "kalman", "olc", "hmm", "zupt-mean", "hmm-still"];
/// The filters on BROAD (3 axes, the one-IMU array file).
const BROAD_FILTERS: &[&str] = &["mean", "zupt-mean", "hmm-paper", "hmm-still"];
/// raig's attitude filter on BROAD: (label, rate filter, attitude filter); it knows gravity,
/// so it is aligned in heading only, as the peers are. The rate filter under it was chosen on
/// the trials with breaks alone ([`QUICK_TRIALS`]) among `mean`, `hmm` and `hmm-still`, by the
/// mean heading RMSE (8.852, 8.854 and 8.927 deg): the default RAIG filter.
const BROAD_ATTITUDE: (&str, &str, &str) = ("hmm+6d", "hmm", "6d");
/// The peers on BROAD (`xtask/peers/orientation.py`), which know gravity: aligned in heading only.
const BROAD_PEERS: &[&str] = &["vqf", "fusion"];
/// The rate filter under the 6D filter on the MIMU4444 board (the same as on BROAD), and the
/// gyro-only filter its yaw drift is compared with.
const MIMU_ATTITUDE: (&str, &str) = ("hmm", "hmm");
/// BROAD's trials with breaks (rests between motions), the quick form's.
const QUICK_TRIALS: &[&str] = &["04", "08", "14"];

/// Where `raig` comes from, what to run and where to write.
pub struct Options {
    /// A `raig` binary to use instead of building one in release.
    pub raig: Option<PathBuf>,
    /// BROAD's three trials with breaks instead of all twelve.
    pub quick: bool,
    /// The report folder.
    pub out: PathBuf,
    /// Fail when a figure that holds today regresses.
    pub check: bool,
    /// Rewrite the tables of `docs/realdata.md` from this report.
    pub update_docs: bool,
}

/// A mean with its 95% interval (Student's t over `n` values).
#[derive(Clone, Copy, Debug)]
struct Interval {
    n: usize,
    mean: f64,
    low: f64,
    high: f64,
}

fn interval(values: &[f64]) -> Interval {
    let n = values.len();
    let mean = values.iter().sum::<f64>() / n as f64;
    if n < 2 {
        return Interval {
            n,
            mean,
            low: f64::NAN,
            high: f64::NAN,
        };
    }
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    let t = StudentsT::new(0.0, 1.0, (n - 1) as f64)
        .expect("n > 1")
        .inverse_cdf(0.975);
    let half = t * (var / n as f64).sqrt();
    Interval {
        n,
        mean,
        low: mean - half,
        high: mean + half,
    }
}

fn shown(i: &Interval) -> String {
    format!("{:.3} [{:.3}, {:.3}]", i.mean, i.low, i.high)
}

/// The real recordings' folder beside the repository.
fn data() -> PathBuf {
    root().join("../shared/data/real")
}

/// `raig score ... --json` and its `result.score`.
fn score(raig: &Path, args: &[&str], json_path: &Path) -> anyhow::Result<Value> {
    run(Command::new(raig)
        .arg("score")
        .args(args)
        .arg("--json")
        .arg(json_path))?;
    let text =
        std::fs::read_to_string(json_path).with_context(|| format!("{}", json_path.display()))?;
    let v: Value = serde_json::from_str(&text)?;
    Ok(v["result"]["score"].clone())
}

/// `raig filter INPUT --array arrays/ARRAY.toml --axes xyz --calibration 20s --filter FILTER
/// -o OUT`: how every recording here is fused.
fn fuse(raig: &Path, input: &Path, array: &str, filter: &str, out: &Path) -> anyhow::Result<()> {
    fuse_with(raig, input, array, &["--filter", filter], out)
}

/// [`fuse`] with the filter chosen by `filter_args` (`--filter NAME` or `--config FILE`).
fn fuse_with(
    raig: &Path,
    input: &Path,
    array: &str,
    filter_args: &[&str],
    out: &Path,
) -> anyhow::Result<()> {
    run(Command::new(raig)
        .arg("filter")
        .arg(input)
        .arg("--array")
        .arg(root().join(format!("arrays/{array}.toml")))
        .args(["--axes", "xyz", "--calibration", "20s"])
        .args(filter_args)
        .arg("-o")
        .arg(out))?;
    Ok(())
}

/// The MIMU4444 board's gravity flags of `raig score` (and of `raig tune`'s gravity
/// objective): its accelerometers and gyros by glob, their count scales, the gyros' full scale.
const MIMU_GRAVITY: &[&str] = &[
    "--accel",
    "imu*_a{axis}",
    "--accel-scale",
    "0.00048828125",
    "--gyro",
    "imu*_g{axis}",
    "--gyro-scale",
    "0.06097560975609756",
    "--full-scale",
    "2000",
];

/// One MIMU4444 file through one filter: the gravity errors of its unsaturated moves, deg.
fn mimu_moves(raig: &Path, exp: &str, filter: &str, work: &Path) -> anyhow::Result<Vec<f64>> {
    mimu_moves_with(raig, exp, filter, &["--filter", filter], work)
}

/// [`mimu_moves`] with the filter chosen by `filter_args`, its files named after `label`.
fn mimu_moves_with(
    raig: &Path,
    exp: &str,
    label: &str,
    filter_args: &[&str],
    work: &Path,
) -> anyhow::Result<Vec<f64>> {
    let input = data().join(format!("mimu4444-array/{exp}.csv"));
    let out = work.join(format!("{exp}-{label}.csv"));
    fuse_with(raig, &input, "mimu4444-board", filter_args, &out)?;
    let mut args = vec![
        out.to_str().context("path")?,
        "--recording",
        input.to_str().context("path")?,
        "--measure",
        "gravity",
    ];
    args.extend(MIMU_GRAVITY);
    let s = score(raig, &args, &work.join(format!("{exp}-{label}.json")))?;
    let moves = s["moves"].as_array().context("score without moves")?;
    Ok(moves
        .iter()
        .filter(|m| m["saturated"].as_bool() == Some(false))
        .filter_map(|m| m["error_deg"].as_f64())
        .collect())
}

/// The truth-free objectives `cargo xtask realdata` tunes by (`experiments/tune/mimu4444-*.toml`),
/// with the body axes each reads.
const TUNE_OBJECTIVES: &[(&str, &str)] = &[("gravity", "xyz"), ("likelihood", "z")];

/// One tuning: on file `train` by `objective`, applied to `test`.
struct Tuned {
    train: &'static str,
    test: &'static str,
    objective: &'static str,
    /// The tuner's report (`report` of `raig tune --report`).
    report: Value,
    /// The gravity errors on `test` with the tuned config, deg.
    moves: Vec<f64>,
}

/// `raig tune` on MIMU4444 file `train` by `objective` (with `--force`: a config worse held
/// out is written too, and reported as such), then the tuned config on `test`.
fn mimu_tuned(
    raig: &Path,
    train: &'static str,
    test: &'static str,
    (objective, axes): (&'static str, &str),
    work: &Path,
) -> anyhow::Result<Tuned> {
    let input = data().join(format!("mimu4444-array/{train}.csv"));
    let config = work.join(format!("tuned-{objective}-{train}.toml"));
    let report = work.join(format!("tuned-{objective}-{train}.json"));
    let mut command = Command::new(raig);
    command
        .arg("tune")
        .arg(&input)
        .arg("--array")
        .arg(root().join("arrays/mimu4444-board.toml"))
        .args(["--axes", axes, "--spec"])
        .arg(root().join(format!("experiments/tune/mimu4444-{objective}.toml")))
        .args(MIMU_GRAVITY)
        .arg("--force")
        .arg("--report")
        .arg(&report)
        .arg("-o")
        .arg(&config);
    run(&mut command)?;
    let text = std::fs::read_to_string(&report).with_context(|| report.display().to_string())?;
    let report: Value = serde_json::from_str(&text)?;
    let label = format!("tuned-{objective}-on-{train}");
    let moves = mimu_moves_with(
        raig,
        test,
        &label,
        &["--config", config.to_str().context("path")?],
        work,
    )?;
    Ok(Tuned {
        train,
        test,
        objective,
        report: report["report"].clone(),
        moves,
    })
}

/// The README's worked example through `filter`: exp1's z gyros by their columns (`--gyros
/// 'imu*_gz' --scale 0.06097561 --calibration 20s`), scored by `raig score --measure
/// rest-drift`: its final heading and its heading drift through the rests, deg.
fn worked_example(raig: &Path, filter: &str, work: &Path) -> anyhow::Result<[f64; 2]> {
    let input = data().join("mimu4444-array/exp1.csv");
    let out = work.join(format!("worked-{filter}.csv"));
    run(Command::new(raig)
        .arg("filter")
        .arg(&input)
        .args([
            "--gyros",
            "imu*_gz",
            "--scale",
            "0.06097561",
            "--filter",
            filter,
            "--calibration",
            "20s",
            "-o",
        ])
        .arg(&out))?;
    let mut args = vec![
        out.to_str().context("path")?,
        "--recording",
        input.to_str().context("path")?,
        "--measure",
        "rest-drift",
    ];
    args.extend(MIMU_GRAVITY);
    let s = score(raig, &args, &work.join(format!("worked-{filter}.json")))?;
    Ok([
        s["final_heading_deg"]
            .as_f64()
            .context("final_heading_deg")?,
        s["drift_deg"].as_f64().context("drift_deg")?,
    ])
}

/// The BROAD trial file whose name starts with `trial`.
fn broad_trial(trial: &str) -> anyhow::Result<PathBuf> {
    let folder = data().join("broad");
    let mut found = std::fs::read_dir(&folder)
        .with_context(|| folder.display().to_string())?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with(&format!("{trial}_")) && n.ends_with(".csv.gz"))
        })
        .collect::<Vec<_>>();
    found.sort();
    found
        .pop()
        .with_context(|| format!("no BROAD trial {trial} in {}", folder.display()))
}

/// Every BROAD trial in shared, by number.
fn broad_trials() -> anyhow::Result<Vec<String>> {
    let folder = data().join("broad");
    let mut trials: Vec<String> = std::fs::read_dir(&folder)
        .with_context(|| folder.display().to_string())?
        .filter_map(|e| e.ok()?.file_name().to_str().map(str::to_owned))
        .filter(|n| n.ends_with(".csv.gz"))
        .filter_map(|n| n.split('_').next().map(str::to_owned))
        .collect();
    trials.sort();
    ensure!(
        !trials.is_empty(),
        "no BROAD trials in {}",
        folder.display()
    );
    Ok(trials)
}

/// One BROAD score: mean |heading error|, RMSE total, RMSE heading, RMSE inclination, deg.
fn broad_score(raig: &Path, est: &Path, trial: &Path, align: &str) -> anyhow::Result<[f64; 4]> {
    let s = score(
        raig,
        &[
            est.to_str().context("path")?,
            "--recording",
            trial.to_str().context("path")?,
            "--measure",
            "orientation",
            "--align",
            align,
        ],
        &est.with_extension("json"),
    )?;
    Ok([
        s["mean_abs_heading_deg"]
            .as_f64()
            .context("mean_abs_heading_deg")?,
        s["rmse_total_deg"].as_f64().context("rmse_total_deg")?,
        s["rmse_heading_deg"].as_f64().context("rmse_heading_deg")?,
        s["rmse_inclination_deg"]
            .as_f64()
            .context("rmse_inclination_deg")?,
    ])
}

/// The 6D filter on MIMU4444 file `exp` and the gyro-only filter beside it: per rest the 6D
/// tilt against gravity (mean over the rest, deg) and whether a saturated move led into it,
/// and the yaw drift through the rests summed in absolute value, 6D and gyro-only (deg).
struct MimuAttitude {
    exp: &'static str,
    /// (rest start s, mean tilt deg, after a saturated move).
    tilt: Vec<(f64, f64, bool)>,
    /// Largest tilt at any sample of any rest, deg.
    worst_tilt_deg: f64,
    /// Per rest (start s, 6D yaw change, gyro-only yaw change), deg.
    drift: Vec<(f64, f64, f64)>,
}

fn mimu_attitude(raig: &Path, exp: &'static str, work: &Path) -> anyhow::Result<MimuAttitude> {
    let input = data().join(format!("mimu4444-array/{exp}.csv"));
    let array = root().join("arrays/mimu4444-board.toml");
    let (rate, gyro_only) = MIMU_ATTITUDE;
    let six = work.join(format!("{exp}-{rate}+6d.csv"));
    fuse_with(
        raig,
        &input,
        "mimu4444-board",
        &["--filter", rate, "--attitude", "6d"],
        &six,
    )?;
    let gyro = work.join(format!("{exp}-{gyro_only}.csv"));
    fuse(raig, &input, "mimu4444-board", gyro_only, &gyro)?;
    let measure = |est: &Path, measure: &str| {
        score(
            raig,
            &[
                est.to_str().context("path")?,
                "--recording",
                input.to_str().context("path")?,
                "--array",
                array.to_str().context("path")?,
                "--full-scale",
                "2000",
                "--measure",
                measure,
                "--heading-column",
                "yaw_deg",
            ],
            &est.with_extension(format!("{measure}.json")),
        )
    };
    let after: Vec<f64> = measure(&six, "gravity")?["moves"]
        .as_array()
        .context("moves")?
        .iter()
        .filter(|m| m["saturated"].as_bool() == Some(true))
        .filter_map(|m| m["to_s"].as_f64())
        .collect();
    let tilt_score = measure(&six, "rest-tilt")?;
    let rests = tilt_score["per_rest"].as_array().context("per_rest")?;
    let tilt = rests
        .iter()
        .map(|r| {
            let start = r[0].as_f64().unwrap_or(f64::NAN);
            let mean = r[2].as_f64().unwrap_or(f64::NAN);
            (start, mean, after.iter().any(|t| (t - start).abs() < 1e-9))
        })
        .collect();
    let drift_of = |est: &Path| -> anyhow::Result<Vec<(f64, f64)>> {
        Ok(measure(est, "rest-drift")?["per_rest"]
            .as_array()
            .context("per_rest")?
            .iter()
            .map(|r| {
                (
                    r[0].as_f64().unwrap_or(f64::NAN),
                    r[2].as_f64().unwrap_or(f64::NAN),
                )
            })
            .collect())
    };
    let (d6, dg) = (drift_of(&six)?, drift_of(&gyro)?);
    ensure!(
        d6.len() == dg.len(),
        "{exp}: the two runs cover different rests"
    );
    Ok(MimuAttitude {
        exp,
        tilt,
        worst_tilt_deg: tilt_score["worst_deg"].as_f64().context("worst_deg")?,
        drift: d6.iter().zip(&dg).map(|(a, b)| (a.0, a.1, b.1)).collect(),
    })
}

/// `cargo xtask realdata`.
pub fn realdata(options: &Options) -> anyhow::Result<()> {
    let raig = match &options.raig {
        Some(path) => path.clone(),
        None => build_release_bin("raig")?,
    };
    let python = venv_python(
        "target/realdata-venv",
        "xtask/peers/realdata-requirements.txt",
    )?;
    let out = if options.out.is_absolute() {
        options.out.clone()
    } else {
        root().join(&options.out)
    };
    let work = out.join("runs");
    std::fs::create_dir_all(&work).with_context(|| work.display().to_string())?;

    // The MIMU4444 board.
    let mut mimu = Vec::new();
    for exp in ["exp1", "exp2"] {
        for filter in MIMU_FILTERS {
            eprintln!("xtask realdata: {exp} {filter}");
            let moves = mimu_moves(&raig, exp, filter, &work)?;
            mimu.push((exp, *filter, interval(&moves), moves));
        }
    }

    // The README's worked example.
    let mut worked = Vec::new();
    for filter in WORKED_FILTERS {
        eprintln!("xtask realdata: worked example {filter}");
        worked.push(worked_example(&raig, filter, &work)?);
    }

    // Tuned without truth on one file, applied to the other.
    let mut tuned = Vec::new();
    for (train, test) in [("exp1", "exp2"), ("exp2", "exp1")] {
        for objective in TUNE_OBJECTIVES {
            eprintln!("xtask realdata: tune on {train} by {}", objective.0);
            tuned.push(mimu_tuned(&raig, train, test, *objective, &work)?);
        }
    }

    // The 6D filter on the MIMU4444 board.
    let mut attitude = Vec::new();
    for exp in ["exp1", "exp2"] {
        eprintln!("xtask realdata: {exp} 6d");
        attitude.push(mimu_attitude(&raig, exp, &work)?);
    }

    // BROAD.
    let trials: Vec<String> = if options.quick {
        QUICK_TRIALS.iter().map(|t| t.to_string()).collect()
    } else {
        broad_trials()?
    };
    let methods: Vec<&str> = BROAD_FILTERS
        .iter()
        .chain(&[BROAD_ATTITUDE.0])
        .chain(BROAD_PEERS)
        .copied()
        .collect();
    // broad[trial][method] = [mean |heading|, RMSE total, RMSE heading, RMSE inclination]
    let mut broad: Vec<Vec<[f64; 4]>> = Vec::new();
    for trial in &trials {
        let path = broad_trial(trial)?;
        eprintln!("xtask realdata: BROAD {trial}");
        let mut row = Vec::new();
        for filter in BROAD_FILTERS {
            let est = work.join(format!("broad{trial}-{filter}.csv"));
            fuse(&raig, &path, "broad", filter, &est)?;
            row.push(broad_score(&raig, &est, &path, "full")?);
        }
        let (label, rate, attitude) = BROAD_ATTITUDE;
        let est = work.join(format!("broad{trial}-{label}.csv"));
        fuse_with(
            &raig,
            &path,
            "broad",
            &["--filter", rate, "--attitude", attitude],
            &est,
        )?;
        row.push(broad_score(&raig, &est, &path, "heading")?);
        let prefix = work.join(format!("broad{trial}"));
        run(Command::new(&python)
            .arg(root().join("xtask/peers/orientation.py"))
            .arg(&path)
            .arg(&prefix))?;
        for peer in BROAD_PEERS {
            let est = work.join(format!("broad{trial}-{peer}.csv"));
            row.push(broad_score(&raig, &est, &path, "heading")?);
        }
        broad.push(row);
    }

    let report = write_report(
        &out,
        &worked,
        &mimu,
        &tuned,
        &attitude,
        &trials,
        &methods,
        &broad,
        options.quick,
    )?;
    eprintln!("wrote {}", out.join("REALDATA.md").display());
    if options.update_docs {
        if options.quick {
            bail!("--update-docs writes the full report's tables; run it without --quick");
        }
        update_between(&root().join("docs/realdata.md"), BEGIN, END, &report.all)?;
        update_between(
            &root().join("README.md"),
            README_BEGIN,
            README_END,
            &report.readme,
        )?;
        update_between(
            &root().join("README.md"),
            WORKED_BEGIN,
            WORKED_END,
            &report.worked,
        )?;
        update_between(
            &root().join("README.md"),
            ATTITUDE_BEGIN,
            ATTITUDE_END,
            &report.attitude,
        )?;
    }
    if options.check {
        check(&mimu, &tuned, &attitude)?;
    }
    Ok(())
}

type MimuRow<'a> = (&'a str, &'a str, Interval, Vec<f64>);

/// The tables (markdown), realdata.json and the CSVs; returns the markdown tables.
#[allow(clippy::too_many_arguments)]
fn write_report(
    out: &Path,
    worked: &[[f64; 2]],
    mimu: &[MimuRow<'_>],
    tuned: &[Tuned],
    attitude: &[MimuAttitude],
    trials: &[String],
    methods: &[&str],
    broad: &[Vec<[f64; 4]>],
    quick: bool,
) -> anyhow::Result<Tables> {
    let mut worked_table = String::from(
        "| filter | final heading (deg) | drift over the static holds (deg) |\n| --- | ---: | ---: |\n",
    );
    for (filter, [last, drift]) in WORKED_FILTERS.iter().zip(worked) {
        writeln!(worked_table, "| `{filter}` | {last:.2} | {drift:+.2} |")?;
    }
    let mut tables = String::new();
    writeln!(
        tables,
        "MIMU4444 exp1, the z gyros alone (the README's worked example: `--gyros 'imu*_gz' \
         --scale 0.06097561 --calibration 20s`), final heading and heading drift through the \
         rests (`raig score --measure rest-drift`), where the true heading does not change:\n"
    )?;
    writeln!(tables, "{worked_table}")?;
    let worked_len = tables.len();
    writeln!(
        tables,
        "MIMU4444 (8 IMUs, 3 axes), gravity consistency: mean error per move between rests, deg, \
         with its 95% interval over the moves (moves with a gyro at full scale left out).\n"
    )?;
    writeln!(tables, "| file | moves | {} |", MIMU_FILTERS.join(" | "))?;
    writeln!(
        tables,
        "| --- | ---: |{}",
        " ---: |".repeat(MIMU_FILTERS.len())
    )?;
    let mut csv = String::from("file,filter,moves,mean_error_deg,ci95_low_deg,ci95_high_deg\n");
    for exp in ["exp1", "exp2"] {
        let rows: Vec<&MimuRow<'_>> = mimu.iter().filter(|r| r.0 == exp).collect();
        let cells: Vec<String> = rows.iter().map(|r| shown(&r.2)).collect();
        writeln!(
            tables,
            "| {exp} | {} | {} |",
            rows[0].2.n,
            cells.join(" | ")
        )?;
        for r in rows {
            writeln!(
                csv,
                "{exp},{},{},{},{},{}",
                r.1, r.2.n, r.2.mean, r.2.low, r.2.high
            )?;
        }
    }
    std::fs::write(out.join("realdata-mimu4444.csv"), csv)?;
    writeln!(
        tables,
        "\nThe same moves, paired: each filter's error minus `zupt-mean`'s on the same move, mean \
         and 95% interval over the moves, deg (an interval across 0: the two are not told apart \
         on this file).\n"
    )?;
    writeln!(tables, "| file | {} |", MIMU_FILTERS.join(" | "))?;
    writeln!(tables, "| --- |{}", " ---: |".repeat(MIMU_FILTERS.len()))?;
    for exp in ["exp1", "exp2"] {
        let rows: Vec<&MimuRow<'_>> = mimu.iter().filter(|r| r.0 == exp).collect();
        let zupt = rows
            .iter()
            .find(|r| r.1 == "zupt-mean")
            .context("zupt-mean row")?;
        let cells: Vec<String> = rows
            .iter()
            .map(|r| {
                let d: Vec<f64> = r.3.iter().zip(&zupt.3).map(|(a, b)| a - b).collect();
                shown(&interval(&d))
            })
            .collect();
        writeln!(tables, "| {exp} | {} |", cells.join(" | "))?;
    }

    writeln!(
        tables,
        "\nMIMU4444, tuned without truth (`raig tune`, the four default parameters of `hmm`, \
         `experiments/tune/mimu4444-*.toml`) on one file and applied to the other: gravity error \
         per move on the other file, deg, with its 95% interval; the tuner's own objective on the \
         held-out half of the file it tuned on, given config -> tuned (`gravity`: deg per move, all \
         three axes; `likelihood`: nats per frame, the z axis).\n"
    )?;
    writeln!(
        tables,
        "| tuned on | applied to | objective | default `hmm` | tuned | held out on the tuning file |"
    )?;
    writeln!(tables, "| --- | --- | --- | ---: | ---: | ---: |")?;
    let mut csv = String::from(
        "tuned_on,applied_to,objective,moves,mean_error_deg,ci95_low_deg,ci95_high_deg,held_out_before,held_out_after\n",
    );
    for t in tuned {
        let default = mimu
            .iter()
            .find(|r| r.0 == t.test && r.1 == "hmm-paper")
            .context("hmm-paper row")?;
        let i = interval(&t.moves);
        let (before, after) = (
            t.report["held_out_before"].as_f64().unwrap_or(f64::NAN),
            t.report["held_out_after"].as_f64().unwrap_or(f64::NAN),
        );
        writeln!(
            tables,
            "| {} | {} | {} | {} | {} | {before:.3} -> {after:.3} |",
            t.train,
            t.test,
            t.objective,
            shown(&default.2),
            shown(&i)
        )?;
        writeln!(
            csv,
            "{},{},{},{},{},{},{},{before},{after}",
            t.train, t.test, t.objective, i.n, i.mean, i.low, i.high
        )?;
    }
    std::fs::write(out.join("realdata-tuned.csv"), csv)?;
    let mimu_tables = tables.len();

    let attitude_start = tables.len();
    writeln!(
        tables,
        "\nMIMU4444, the 6D attitude filter (`--filter {} --attitude 6d`, the eight \
         accelerometers through the board's array file): its tilt against the accelerometers' \
         gravity through the rests (`raig score --measure rest-tilt`, each rest's mean angle; \
         the rests after a move with a gyro at full scale apart), and the yaw drift through \
         the rests (`--measure rest-drift --heading-column yaw_deg`, summed in absolute value) \
         beside the gyro-only `{}`'s:\n",
        MIMU_ATTITUDE.0, MIMU_ATTITUDE.1
    )?;
    writeln!(
        tables,
        "| file | rests | largest rest mean tilt (deg) | after a saturated move (deg) | largest tilt at any sample (deg) | 6D yaw drift (deg) | gyro-only yaw drift (deg) | the same without the rests after a saturated move: 6D, gyro-only (deg) |\n| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"
    )?;
    let mut csv = String::from(
        "file,rest_start_s,tilt_mean_deg,after_saturated_move,yaw_drift_6d_deg,yaw_drift_gyro_only_deg\n",
    );
    for a in attitude {
        let normal = a
            .tilt
            .iter()
            .filter(|t| !t.2)
            .fold(0.0f64, |m, t| m.max(t.1));
        let after: Vec<String> = a
            .tilt
            .iter()
            .filter(|t| t.2)
            .map(|t| format!("{:.3}", t.1))
            .collect();
        let sum = |f: &dyn Fn(&(f64, f64, f64)) -> f64, skip: bool| {
            a.drift
                .iter()
                .filter(|d| !skip || !a.tilt.iter().any(|t| t.2 && (t.0 - d.0).abs() < 1e-9))
                .map(|d| f(d).abs())
                .sum::<f64>()
        };
        writeln!(
            tables,
            "| {} | {} | {normal:.3} | {} | {:.3} | {:.2} | {:.2} | {:.2}, {:.2} |",
            a.exp,
            a.tilt.len(),
            if after.is_empty() {
                "none".to_string()
            } else {
                after.join(", ")
            },
            a.worst_tilt_deg,
            sum(&|d| d.1, false),
            sum(&|d| d.2, false),
            sum(&|d| d.1, true),
            sum(&|d| d.2, true),
        )?;
        for (t, d) in a.tilt.iter().zip(&a.drift) {
            writeln!(csv, "{},{},{},{},{},{}", a.exp, t.0, t.1, t.2, d.1, d.2)?;
        }
    }
    std::fs::write(out.join("realdata-attitude.csv"), csv)?;
    let mut attitude_tables = tables[attitude_start..].to_string();

    writeln!(
        tables,
        "\nBROAD ({} trials, one IMU, 3 axes), mean absolute heading error over the motion, deg \
         (raig's gyro-only attitude aligned at the start of motion; the peers, which know \
         gravity, aligned in heading only):\n",
        trials.len()
    )?;
    writeln!(tables, "| trial | {} |", methods.join(" | "))?;
    writeln!(tables, "| --- |{}", " ---: |".repeat(methods.len()))?;
    let mut csv = String::from(
        "trial,method,mean_abs_heading_deg,rmse_total_deg,rmse_heading_deg,rmse_inclination_deg\n",
    );
    for (trial, row) in trials.iter().zip(broad) {
        let cells: Vec<String> = row.iter().map(|s| format!("{:.3}", s[0])).collect();
        writeln!(tables, "| {trial} | {} |", cells.join(" | "))?;
        for (method, s) in methods.iter().zip(row) {
            writeln!(csv, "{trial},{method},{},{},{},{}", s[0], s[1], s[2], s[3])?;
        }
    }
    std::fs::write(out.join("realdata-broad.csv"), csv)?;
    let summary = |m: usize, k: usize| interval(&broad.iter().map(|r| r[m][k]).collect::<Vec<_>>());
    let cells: Vec<String> = (0..methods.len()).map(|m| shown(&summary(m, 0))).collect();
    writeln!(tables, "| mean [95%] | {} |", cells.join(" | "))?;
    let cells: Vec<String> = (0..methods.len()).map(|m| shown(&summary(m, 1))).collect();
    writeln!(tables, "| RMSE total, mean [95%] | {} |", cells.join(" | "))?;
    let wins: Vec<String> = (0..methods.len())
        .map(|m| {
            let below = broad.iter().filter(|r| r[m][0] <= r[0][0] * 1.02).count();
            format!("{below}/{}", broad.len())
        })
        .collect();
    writeln!(
        tables,
        "| trials within 2% of `mean` or below | {} |",
        wins.join(" | ")
    )?;
    let broad_attitude = tables.len();
    broad_attitude_tables(&mut tables, trials, methods, broad)?;
    attitude_tables.push_str(&tables[broad_attitude..]);

    let json = json!({
        "quick": quick,
        "mimu4444": mimu.iter().map(|r| json!({
            "file": r.0, "filter": r.1, "moves": r.2.n, "mean_error_deg": r.2.mean,
            "ci95_deg": [r.2.low, r.2.high], "errors_deg": r.3,
        })).collect::<Vec<_>>(),
        "worked_example": WORKED_FILTERS.iter().zip(worked).map(|(f, [last, drift])| json!({
            "filter": f, "final_heading_deg": last, "rest_drift_deg": drift,
        })).collect::<Vec<_>>(),
        "tuned": tuned.iter().map(|t| json!({
            "tuned_on": t.train, "applied_to": t.test, "objective": t.objective,
            "mean_error_deg": interval(&t.moves).mean, "errors_deg": t.moves, "tune_report": t.report,
        })).collect::<Vec<_>>(),
        "mimu4444_attitude": attitude.iter().map(|a| json!({
            "file": a.exp, "worst_tilt_deg": a.worst_tilt_deg,
            "rests": a.tilt.iter().zip(&a.drift).map(|(t, d)| json!({
                "start_s": t.0, "tilt_mean_deg": t.1, "after_saturated_move": t.2,
                "yaw_drift_6d_deg": d.1, "yaw_drift_gyro_only_deg": d.2,
            })).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
        "broad": trials.iter().zip(broad).map(|(t, row)| json!({
            "trial": t,
            "methods": methods.iter().zip(row).map(|(m, s)| json!({
                "method": m, "mean_abs_heading_deg": s[0], "rmse_total_deg": s[1],
                "rmse_heading_deg": s[2], "rmse_inclination_deg": s[3],
            })).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
    });
    std::fs::write(
        out.join("realdata.json"),
        serde_json::to_string_pretty(&json)?,
    )?;
    let md = format!(
        "# raig on real recordings\n\nWritten by `cargo xtask realdata{}`; every figure is a \
         `raig score` of a `raig filter` run (or of a peer's output) on the shared recordings, \
         nothing fitted to them.\n\n{tables}",
        if quick { " --quick" } else { "" }
    );
    std::fs::write(out.join("REALDATA.md"), md)?;
    print!("{tables}");
    let readme = tables[worked_len..mimu_tables].to_string();
    Ok(Tables {
        all: tables,
        readme,
        worked: worked_table,
        attitude: attitude_tables,
    })
}

/// BROAD's measures (RMSE total, heading, inclination over the motion, heading aligned at
/// its start) for the estimates that know gravity: raig's 6D filter and the peers, per trial
/// and as means with 95% intervals over the trials, over all of them and over those the
/// BROAD array's `sampling` was not decided on (all but [`QUICK_TRIALS`]), and the trials
/// where the 6D heading is below VQF's.
fn broad_attitude_tables(
    tables: &mut String,
    trials: &[String],
    methods: &[&str],
    broad: &[Vec<[f64; 4]>],
) -> anyhow::Result<()> {
    let with_gravity: Vec<usize> = methods
        .iter()
        .enumerate()
        .filter(|(_, m)| **m == BROAD_ATTITUDE.0 || BROAD_PEERS.contains(m))
        .map(|(i, _)| i)
        .collect();
    let names: Vec<&str> = with_gravity.iter().map(|&i| methods[i]).collect();
    writeln!(
        tables,
        "\nBROAD, the estimates that know gravity (raig's `{}`: `--filter {} --attitude {}`, and \
         the peers with their published defaults), BROAD's RMSE over the motion, deg, heading \
         aligned at its start; total / heading / inclination:\n",
        BROAD_ATTITUDE.0, BROAD_ATTITUDE.1, BROAD_ATTITUDE.2
    )?;
    writeln!(tables, "| trial | {} |", names.join(" | "))?;
    writeln!(tables, "| --- |{}", " ---: |".repeat(names.len()))?;
    for (trial, row) in trials.iter().zip(broad) {
        let cells: Vec<String> = with_gravity
            .iter()
            .map(|&i| format!("{:.3} / {:.3} / {:.3}", row[i][1], row[i][2], row[i][3]))
            .collect();
        writeln!(tables, "| {trial} | {} |", cells.join(" | "))?;
    }
    let subsets: [(&str, Vec<usize>); 2] = [
        ("all", (0..trials.len()).collect()),
        (
            "not the sampling subset",
            (0..trials.len())
                .filter(|&t| !QUICK_TRIALS.contains(&trials[t].as_str()))
                .collect(),
        ),
    ];
    for (label, rows) in &subsets {
        if rows.is_empty() {
            continue;
        }
        for (k, measure) in [(1, "total"), (2, "heading"), (3, "inclination")] {
            let cells: Vec<String> = with_gravity
                .iter()
                .map(|&i| {
                    shown(&interval(
                        &rows.iter().map(|&t| broad[t][i][k]).collect::<Vec<_>>(),
                    ))
                })
                .collect();
            writeln!(
                tables,
                "| {measure}, mean [95%], {label} ({}) | {} |",
                rows.len(),
                cells.join(" | ")
            )?;
        }
    }
    let six = methods.iter().position(|m| *m == BROAD_ATTITUDE.0);
    let vqf = methods.iter().position(|m| *m == "vqf");
    if let (Some(six), Some(vqf)) = (six, vqf) {
        let below = broad.iter().filter(|r| r[six][2] < r[vqf][2]).count();
        writeln!(
            tables,
            "\nThe 6D heading RMSE is below VQF's on {below} of {} trials.",
            broad.len()
        )?;
    }
    Ok(())
}

/// The report's markdown tables: all of them (REALDATA.md, `docs/realdata.md`), the MIMU4444
/// ones the README shows in its arrays section, and its worked example's.
struct Tables {
    all: String,
    readme: String,
    worked: String,
    /// The 6D filter's tables (MIMU4444 and BROAD), for the README's attitude section.
    attitude: String,
}

/// The markers in `docs/realdata.md` between which `--update-docs` writes the tables.
const BEGIN: &str = "<!-- realdata tables: written by `cargo xtask realdata --update-docs` -->";
const END: &str = "<!-- end of realdata tables -->";

/// The markers in the README's worked example between which `--update-docs` writes its table.
const WORKED_BEGIN: &str = "<!-- realdata:worked-example (cargo xtask realdata --update-docs) -->";
const WORKED_END: &str = "<!-- /realdata:worked-example -->";
/// The markers in the README between which `--update-docs` writes the 6D filter's tables.
const ATTITUDE_BEGIN: &str = "<!-- realdata:attitude (cargo xtask realdata --update-docs) -->";
const ATTITUDE_END: &str = "<!-- /realdata:attitude -->";
/// The markers in the README between which `--update-docs` writes the MIMU4444 tables.
const README_BEGIN: &str = "<!-- realdata:mimu4444 (cargo xtask realdata --update-docs) -->";
const README_END: &str = "<!-- /realdata:mimu4444 -->";

/// Replace what lies between the markers `begin` and `end` of the file at `path` by `tables`.
fn update_between(path: &Path, begin: &str, end: &str, tables: &str) -> anyhow::Result<()> {
    let text = std::fs::read_to_string(path).with_context(|| path.display().to_string())?;
    let (Some(a), Some(b)) = (text.find(begin), text.find(end)) else {
        bail!("{}: no `{begin}` ... `{end}` markers", path.display());
    };
    let updated = format!("{}{begin}\n\n{tables}\n{}", &text[..a], &text[b..]);
    std::fs::write(path, updated)?;
    eprintln!("updated {}", path.display());
    Ok(())
}

/// The figures that hold today and must not regress: on each MIMU4444 file `hmm-still` has at
/// most half the mean filter's gravity error and less than the paper's filter's, and `hmm`
/// tuned by gravity on the other file is not worse than `hmm`'s defaults; the 6D filter's mean
/// tilt at every rest (those after clipped moves too) is within 0.5 deg of gravity, and its
/// yaw drift through the rests at most the gyro-only filter's.
fn check(mimu: &[MimuRow<'_>], tuned: &[Tuned], attitude: &[MimuAttitude]) -> anyhow::Result<()> {
    let find = |exp: &str, filter: &str| {
        mimu.iter()
            .find(|r| r.0 == exp && r.1 == filter)
            .map(|r| r.2.mean)
            .context("missing row")
    };
    let mut failures = Vec::new();
    for exp in ["exp1", "exp2"] {
        let (mean, paper, still) = (
            find(exp, "mean")?,
            find(exp, "hmm-paper")?,
            find(exp, "hmm-still")?,
        );
        if still > 0.5 * mean {
            failures.push(format!(
                "{exp}: hmm-still {still:.3} deg > half of mean's {mean:.3}"
            ));
        }
        if still >= paper {
            failures.push(format!(
                "{exp}: hmm-still {still:.3} deg >= hmm-paper's {paper:.3}"
            ));
        }
    }
    for t in tuned.iter().filter(|t| t.objective == "gravity") {
        let (default, got) = (find(t.test, "hmm-paper")?, interval(&t.moves).mean);
        if got > default {
            failures.push(format!(
                "{}: hmm tuned by gravity on {} {got:.3} deg > the defaults' {default:.3}",
                t.test, t.train
            ));
        }
    }
    for a in attitude {
        if let Some((start, tilt, _)) = a
            .tilt
            .iter()
            .find(|(_, tilt, _)| tilt.is_nan() || *tilt > 0.5)
        {
            failures.push(format!(
                "{}: the 6D tilt {tilt:.3} deg from gravity at the rest from {start:.1} s > 0.5",
                a.exp
            ));
        }
        let six: f64 = a.drift.iter().map(|d| d.1.abs()).sum();
        let gyro: f64 = a.drift.iter().map(|d| d.2.abs()).sum();
        if six.is_nan() || six > gyro {
            failures.push(format!(
                "{}: the 6D yaw drift {six:.2} deg through the rests > the gyro-only {gyro:.2}",
                a.exp
            ));
        }
    }
    if !failures.is_empty() {
        bail!("realdata check failed:\n  {}", failures.join("\n  "));
    }
    eprintln!("realdata check: every figure holds");
    Ok(())
}
