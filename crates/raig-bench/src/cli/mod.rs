//! Command-line parsing (clap) and dispatch for `raig`; errors are reported once, here.

mod columns;
mod filter;
mod info;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// raig: fuse an array of MEMS gyroscopes into one better virtual gyro.
///
/// Rates are in deg/s, times in s, headings in deg throughout. Input CSV files need a header
/// row; choose columns with --time/--gyros and scale raw units into deg/s with --scale.
#[derive(Debug, Parser)]
#[command(name = "raig", version, about, long_about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Describe a recording: rows, sample rate, duration, per-gyro mean and std (deg/s).
    Info(info::InfoArgs),
    /// Fuse the gyros of a recording into one rate (deg/s) and heading (deg).
    Filter(filter::FilterArgs),
}

pub fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Info(args) => info::run(&args),
        Command::Filter(args) => filter::run(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("error: {error:#}");
            ExitCode::FAILURE
        }
    }
}
