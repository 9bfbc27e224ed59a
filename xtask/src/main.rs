//! `cargo xtask`: project automation (rust-analyzer's pattern). `reproduce` re-creates the
//! paper's results; `identify` checks the simulator's sensor preset against the paper's sensor
//! figures; `bench` compares raig with its Python peers side by side; `fuzz` runs the
//! stable-Rust fuzz harness for longer than CI does; `snapshot` runs a fixed set of `raig`
//! commands into a folder and compares two such folders byte for byte; `realdata` scores the
//! filters and the orientation peers on the shared real recordings.

mod bench;
mod paper;
mod realdata;
mod snapshot;
mod util;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[derive(Debug, Parser)]
#[command(name = "cargo xtask", about = "raig's project tasks")]
struct Xtask {
    #[command(subcommand)]
    task: Task,
}

#[derive(Debug, Subcommand)]
enum Task {
    /// Time raig beside its Python peers on the same data (installs them into a local venv)
    /// and check that the values agree.
    Bench {
        /// Which comparison: allan, kalman, hmm, python, csv, stream (raig filter streamed and
        /// in memory on a 6-hour, 72-gyro CSV: time, peak memory), online (the robot loop's
        /// per-frame latency at n = 72, one axis and three), or all.
        #[arg(default_value = "all")]
        what: String,
        /// Rewrite the golden files the Rust tests compare against (kalman).
        #[arg(long)]
        update_golden: bool,
    },
    /// Reproduce every published result of the RAIG paper on the built-in simulator and write
    /// one report that sets raig's numbers beside the paper's.
    Reproduce {
        /// The same pipeline on fewer hours and runs (minutes instead of tens of minutes).
        #[arg(long)]
        quick: bool,
        /// Folder for the report, figures and tables.
        #[arg(long, default_value = "out/reproduce")]
        out: std::path::PathBuf,
        /// Afterwards, regenerate the README's claims table from the report (full runs only).
        #[arg(long, conflicts_with = "quick")]
        update_readme: bool,
    },
    /// Check the simulator's sensor preset against every sensor figure of the paper (Figs. 2,
    /// 4, 5, 6 and the mean filter's flattening in Figs. 8 and 9): each target beside the
    /// paper's value; fails when one is out of tolerance. CI runs it in full.
    Identify {
        /// The files' [quick] settings: only a failing target fails the task.
        #[arg(long)]
        quick: bool,
        /// Folder for IDENTIFY.md, identify.json and the figures.
        #[arg(long, default_value = "out/identify")]
        out: std::path::PathBuf,
    },
    /// Run a fixed set of raig commands (every filter, the tools, every experiment, the quick
    /// reproduction) into a folder; with --compare, check two such folders are byte-identical.
    Snapshot {
        /// The folder to write (or, with --compare, the first to compare).
        out: std::path::PathBuf,
        /// Compare OUT with this folder instead of taking a snapshot.
        #[arg(long)]
        compare: Option<std::path::PathBuf>,
        /// Only the steps whose label starts with this.
        #[arg(long)]
        only: Option<String>,
    },
    /// Score the filters (and VQF 6D and Fusion on BROAD, from a local venv) on the real
    /// recordings in ../shared/data/real: REALDATA.md, realdata.json and a CSV per measure,
    /// with 95% intervals.
    Realdata {
        /// BROAD's three trials with breaks (04, 08, 14) instead of all twelve.
        #[arg(long)]
        quick: bool,
        /// Folder for the report and the runs.
        #[arg(long, default_value = "out/realdata")]
        out: std::path::PathBuf,
        /// Use this raig binary instead of building one in release (CI: target/debug/raig).
        #[arg(long, value_name = "PATH")]
        raig: Option<std::path::PathBuf>,
        /// Fail when a figure that holds today regresses (hmm-still on the MIMU4444 board).
        #[arg(long)]
        check: bool,
        /// Rewrite the tables of docs/realdata.md from this report.
        #[arg(long)]
        update_docs: bool,
    },
    /// Fuzz the CSV and TOML readers and the filters (`raig_fuzz`) for a while; CI runs
    /// the same harness for 20 s.
    Fuzz {
        /// How long, in minutes.
        #[arg(long, default_value_t = 10.0)]
        minutes: f64,
        /// Seed of the input stream.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
}

fn main() -> ExitCode {
    let args = Xtask::parse();
    match args.task {
        Task::Bench {
            what,
            update_golden,
        } => {
            let result = match what.as_str() {
                "allan" => bench::allan(),
                "kalman" => bench::kalman(update_golden),
                "hmm" => bench::hmm(),
                "python" => bench::python(),
                "csv" => bench::csv(),
                "stream" => bench::stream(),
                "online" => bench::online(),
                "all" => bench::allan()
                    .and_then(|()| bench::kalman(update_golden))
                    .and_then(|()| bench::hmm())
                    .and_then(|()| bench::python())
                    .and_then(|()| bench::csv())
                    .and_then(|()| bench::stream())
                    .and_then(|()| bench::online()),
                other => Err(anyhow::anyhow!(
                    "unknown comparison `{other}`; expected allan, kalman, hmm, python, csv, stream, online or all"
                )),
            };
            match result {
                Ok(()) => ExitCode::SUCCESS,
                Err(e) => {
                    eprintln!("error: {e:#}");
                    ExitCode::FAILURE
                }
            }
        }
        Task::Snapshot { out, compare, only } => {
            let result = match compare {
                Some(other) => snapshot::compare(&out, &other),
                None => snapshot::take(&out, only.as_deref()),
            };
            match result {
                Ok(()) => ExitCode::SUCCESS,
                Err(e) => {
                    eprintln!("error: {e:#}");
                    ExitCode::FAILURE
                }
            }
        }
        Task::Realdata {
            quick,
            out,
            raig,
            check,
            update_docs,
        } => match realdata::realdata(&realdata::Options {
            raig,
            quick,
            out,
            check,
            update_docs,
        }) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("error: {e:#}");
                ExitCode::FAILURE
            }
        },
        Task::Fuzz { minutes, seed } => match paper::fuzz(minutes, seed) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("error: {e:#}");
                ExitCode::FAILURE
            }
        },
        Task::Identify { quick, out } => match paper::identify(quick, &out) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("error: {e:#}");
                ExitCode::FAILURE
            }
        },
        Task::Reproduce {
            quick,
            out,
            update_readme,
        } => match paper::reproduce(quick, &out, update_readme) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("error: {e:#}");
                ExitCode::FAILURE
            }
        },
    }
}
