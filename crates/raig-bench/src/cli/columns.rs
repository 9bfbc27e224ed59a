//! The column flags shared by every subcommand that reads a recording.

use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::Args;
use raig_core::Recording;
use raig_io::{ColumnSelection, ReadReport};

/// Which columns of the input CSV to use.
#[derive(Debug, Args, Clone)]
pub struct ColumnArgs {
    /// Input recording: CSV with a header row, or .npy with its .npy.json sidecar.
    pub input: PathBuf,
    /// Name of the time column (seconds).
    #[arg(long, default_value = "t_s", value_name = "COL")]
    pub time: String,
    /// Gyro columns by name or glob, e.g. 'imu*_gz' (repeat or separate with commas).
    /// Default: every column except time and truth.
    #[arg(long, value_name = "PATTERN", value_delimiter = ',')]
    pub gyros: Vec<String>,
    /// Factor that turns the file's gyro readings into deg/s: 0.06097561 for 16.4 counts per
    /// deg/s, 57.29578 for rad/s. Also applied to --truth-rate.
    #[arg(long, default_value_t = 1.0, value_name = "K")]
    pub scale: f64,
    /// Ground-truth rate column (file units, scaled by --scale into deg/s).
    #[arg(long, value_name = "COL")]
    pub truth_rate: Option<String>,
    /// Ground-truth heading column, deg.
    #[arg(long, value_name = "COL")]
    pub truth_heading: Option<String>,
}

impl ColumnArgs {
    fn selection(&self) -> ColumnSelection {
        ColumnSelection {
            time: self.time.clone(),
            gyros: self.gyros.clone(),
            scale: self.scale,
            truth_rate: self.truth_rate.clone(),
            truth_heading: self.truth_heading.clone(),
        }
    }

    /// Read the recording, printing any gaps in time to stderr (they stay in the data).
    pub fn read(&self) -> anyhow::Result<(Recording, ReadReport)> {
        let (recording, report) = raig_io::read_recording(&self.input, &self.selection())?;
        report_gaps(&self.input, &report);
        Ok((recording, report))
    }
}

fn report_gaps(path: &Path, report: &ReadReport) {
    const SHOWN: usize = 5;
    for gap in report.gaps.iter().take(SHOWN) {
        eprintln!("warning: {}, {gap}", path.display());
    }
    if report.gaps.len() > SHOWN {
        eprintln!(
            "warning: {}: {} more gaps in time",
            path.display(),
            report.gaps.len() - SHOWN
        );
    }
    for (line, name, value) in &report.implausible {
        eprintln!(
            "warning: {}, line {line}, column `{name}`: {value:e} deg/s is beyond any gyro's range ({} deg/s); check --scale and the units",
            path.display(),
            raig_io::csv_io::PLAUSIBLE_RATE_DPS
        );
    }
    if report.implausible_count > report.implausible.len() {
        eprintln!(
            "warning: {}: {} more readings beyond any gyro's range",
            path.display(),
            report.implausible_count - report.implausible.len()
        );
    }
}

/// Parse a duration flag (`30s`, `10min`, `1h`).
pub fn parse_seconds(text: &str) -> Result<raig_core::Seconds, String> {
    text.parse()
}

/// Make sure an output path's folder exists.
/// Refuse an output that is the run's input (through symlinks too), then make its folder.
pub fn ensure_output(input: &Path, output: &Path) -> anyhow::Result<()> {
    raig_io::refuse_same_file(input, output)?;
    ensure_parent(output)
}

pub fn ensure_parent(path: &Path) -> anyhow::Result<()> {
    if let Some(parent) = path.parent()
        && !parent.as_os_str().is_empty()
    {
        std::fs::create_dir_all(parent)
            .with_context(|| format!("cannot create folder {}", parent.display()))?;
    }
    Ok(())
}
