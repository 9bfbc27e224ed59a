//! raig-cli: the `raig` command as a library. `raig_cli::run()` parses the arguments, runs the
//! command and reports any error once; the `raig` binary is `fn main() { raig_cli::run() }`. A
//! robot's own binary that links extra typetag-registered models (a `MotionModel` config, say)
//! and calls `run()` gets every `raig` command with those models available by `type` name.

mod analysis;
mod array;
mod bag;
mod columns;
mod experiment;
mod filter;
mod info;
mod inspect;
mod interrupt;
mod score;
mod simulate;
mod train;
mod tune;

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
    /// ROS 2 bags (MCAP): `raig bag from-csv` writes a recording as one sensor_msgs/msg/Imu
    /// topic per IMU, `raig bag info` lists a bag's topics.
    #[command(subcommand)]
    Bag(bag::BagCommand),
    /// Array files (IMUs, columns, mountings): `raig array check ARRAY.toml INPUT.csv`.
    #[command(subcommand)]
    Array(array::ArrayCommand),
    /// Print a filter's config with all its defaults as TOML (the keys `--set` takes).
    Config(filter::ConfigArgs),
    /// Run a declarative experiment (TOML): filters x gyro counts x runs, with a report.
    Experiment(experiment::ExperimentArgs),
    /// Reproduce the paper's figures and claims (what `cargo xtask reproduce` runs).
    Reproduce(experiment::ReproduceArgs),
    /// Check the simulator's sensor preset against every sensor figure of the paper (what
    /// `cargo xtask identify` runs); non-zero exit when a target is out of tolerance.
    Identify(experiment::IdentifyArgs),
    /// Simulate the paper's 72-gyro testbed (static or servo) to CSV or .npy.
    Simulate(simulate::SimulateArgs),
    /// Learn a motion model (transition histogram, Fig. 7) from a recording's ground truth.
    TrainMotion(train::TrainArgs),
    /// Choose a filter's parameters from a recording (likelihood, or heading error with truth).
    Tune(tune::TuneArgs),
    /// Allan-family deviations (deg/s) per gyro and for the all-gyro mean.
    Allan(analysis::AllanArgs),
    /// IEEE Std 952 noise terms (ARW deg/sqrt(h), bias instability deg/h, RRW deg/h/sqrt(h)...).
    Noise(analysis::NoiseArgs),
    /// Correlation between gyros of their low-passed zero-rate signal (Fig. 4).
    Correlate(analysis::CorrelateArgs),
    /// ARW and bias stability of the mean of n random gyros against 1/sqrt(n) (Fig. 6).
    Scaling(analysis::ScalingArgs),
    /// Score an output against the truth of its recording: orientation (BROAD's measure),
    /// gravity consistency across rests (accelerometers), or heading.
    Score(score::ScoreArgs),
}

/// Run the `raig` command on this process's arguments: parse, dispatch, report an error on
/// stderr; the exit code to return from `main`.
pub fn run() -> ExitCode {
    run_from(std::env::args_os())
}

/// [`run`] on the given arguments (the first is the program's name). `--help`, `--version`
/// and malformed arguments print and exit as the command does; SIGINT and SIGTERM are
/// handled (see the README's "Outputs and interruption").
pub fn run_from<I, T>(args: I) -> ExitCode
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    let cli = Cli::parse_from(args);
    interrupt::install();
    match dispatch(cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("error: {}", error_text(&error));
            ExitCode::FAILURE
        }
    }
}

/// The command on the given arguments, its error returned instead of printed (malformed
/// arguments too): for a program that embeds `raig` and for tests. Installs no signal
/// handler.
pub fn try_run_from<I, T>(args: I) -> anyhow::Result<()>
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    let cli = Cli::try_parse_from(args)?;
    dispatch(cli.command)
}

fn dispatch(command: Command) -> anyhow::Result<()> {
    match command {
        Command::Info(args) => info::run(&args),
        Command::Bag(command) => bag::run(&command),
        Command::Filter(args) => filter::run(&args),
        Command::Array(command) => array::run(&command),
        Command::Config(args) => filter::run_config(&args),
        Command::Experiment(args) => experiment::run(&args),
        Command::Reproduce(args) => experiment::run_reproduce(&args),
        Command::Identify(args) => experiment::run_identify(&args),
        Command::Simulate(args) => simulate::run(&args),
        Command::TrainMotion(args) => train::run(&args),
        Command::Tune(args) => tune::run(&args),
        Command::Allan(args) => analysis::run_allan(&args),
        Command::Noise(args) => analysis::run_noise(&args),
        Command::Correlate(args) => analysis::run_correlate(&args),
        Command::Scaling(args) => analysis::run_scaling(&args),
        Command::Score(args) => score::run(&args),
    }
}

/// An error and its causes, `outer: cause: ...`, leaving out a cause whose text the message
/// before it already ends with (errors that print their source as part of their own message,
/// as `{path}: {source}` does, would otherwise repeat it), and naming a file once when the
/// cause starts with the name the context ends with (`x.toml: x.toml, line 3: ...` is
/// `x.toml, line 3: ...`). Control characters are escaped and each line is cut to
/// [`MAX_ERROR_LINE`] characters: an error never floods the terminal with its input.
pub fn error_text(error: &anyhow::Error) -> String {
    let mut text = error.to_string();
    for cause in error.chain().skip(1) {
        let cause = cause.to_string();
        if text.ends_with(&cause) {
            continue;
        }
        let last = text.rsplit(": ").next().unwrap_or(&text).to_string();
        if !last.is_empty() && cause.starts_with(&last) {
            text.truncate(text.len() - last.len());
            text.push_str(&cause);
        } else {
            text.push_str(": ");
            text.push_str(&cause);
        }
    }
    printable(&text)
}

/// The longest line of an error message, in characters.
pub const MAX_ERROR_LINE: usize = 400;

/// `text` with control characters (but line breaks) escaped and each line cut to
/// [`MAX_ERROR_LINE`] characters ([`raig_core::excerpt_within`] line by line).
fn printable(text: &str) -> String {
    text.split('\n')
        .map(|line| raig_core::excerpt_within(line, MAX_ERROR_LINE))
        .collect::<Vec<_>>()
        .join("\n")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_error_names_its_file_once_and_quotes_no_flood() {
        let inner = anyhow::anyhow!("malformed.toml, line 3: TOML parse error");
        let e = inner.context("malformed.toml");
        assert_eq!(error_text(&e), "malformed.toml, line 3: TOML parse error");
        let e = anyhow::anyhow!("<stdin>, line 9: 3 fields, but the header has 4 columns")
            .context("<stdin>");
        assert_eq!(
            error_text(&e),
            "<stdin>, line 9: 3 fields, but the header has 4 columns"
        );
        let huge = format!("x.csv: `{}` and \u{1b}[31m", "9".repeat(1_000_000));
        let text = error_text(&anyhow::anyhow!(huge));
        assert!(text.len() < MAX_ERROR_LINE + 100, "{} bytes", text.len());
        assert!(text.contains("characters in all"), "{text}");
        let text = error_text(&anyhow::anyhow!("bad \u{1b}[31m header"));
        assert_eq!(text, "bad \\u{1b}[31m header");
    }
}
