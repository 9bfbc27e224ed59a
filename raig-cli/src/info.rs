//! `raig info`: what a recording holds.

use clap::Args;
use serde::Serialize;

use super::columns::ColumnArgs;

/// Arguments of `raig info`.
#[derive(Debug, Args)]
pub struct InfoArgs {
    #[command(flatten)]
    columns: ColumnArgs,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
}

#[derive(Debug, Serialize)]
struct GyroSummary {
    name: String,
    mean_dps: f64,
    std_dps: f64,
}

#[derive(Debug, Serialize)]
struct Summary {
    file: String,
    rows: usize,
    sample_rate_hz: f64,
    duration_s: f64,
    gaps: usize,
    has_truth_rate: bool,
    has_truth_heading: bool,
    gyros: Vec<GyroSummary>,
}

pub fn run(args: &InfoArgs) -> anyhow::Result<()> {
    if super::columns::is_bag(&args.columns.input) && args.columns.array.is_none() {
        return super::bag::info(&args.columns.input, args.json);
    }
    let (recording, report) = args.columns.read()?;
    let frames = recording.len() as f64;
    let gyros = recording
        .gyro_names()
        .iter()
        .enumerate()
        .map(|(i, name)| {
            let mean = recording.gyro_rates_dps(i).sum::<f64>() / frames;
            let var = if recording.len() > 1 {
                recording
                    .gyro_rates_dps(i)
                    .map(|r| (r - mean) * (r - mean))
                    .sum::<f64>()
                    / (frames - 1.0)
            } else {
                0.0
            };
            GyroSummary {
                name: name.clone(),
                mean_dps: mean,
                std_dps: var.sqrt(),
            }
        })
        .collect();
    let summary = Summary {
        file: args.columns.input.display().to_string(),
        rows: recording.len(),
        sample_rate_hz: recording.sample_rate_hz().unwrap_or(0.0),
        duration_s: recording.duration_s(),
        gaps: report.gaps.len(),
        has_truth_rate: recording.truth_rate_dps().is_some(),
        has_truth_heading: recording.truth_heading_deg().is_some(),
        gyros,
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
        return Ok(());
    }
    println!("file         {}", summary.file);
    println!("rows         {}", summary.rows);
    println!("sample rate  {:.4} Hz", summary.sample_rate_hz);
    println!(
        "duration     {:.3} s ({:.3} h)",
        summary.duration_s,
        summary.duration_s / 3600.0
    );
    println!("time gaps    {}", summary.gaps);
    println!(
        "truth        rate: {}, heading: {}",
        if summary.has_truth_rate { "yes" } else { "no" },
        if summary.has_truth_heading {
            "yes"
        } else {
            "no"
        }
    );
    println!("gyros        {}", summary.gyros.len());
    println!("{:<16} {:>14} {:>14}", "gyro", "mean_dps", "std_dps");
    for g in &summary.gyros {
        println!("{:<16} {:>14.6} {:>14.6}", g.name, g.mean_dps, g.std_dps);
    }
    Ok(())
}
