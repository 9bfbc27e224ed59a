//! `raig train-motion`: learn the transition histogram of the true rate from a training
//! recording's ground truth (paper Fig. 7) and save it for `[motion] type = "learned"`.

use std::path::PathBuf;

use anyhow::{Context, bail};
use clap::Args;
use raig_core::RateGrid;
use raig_models::LearnedMotion;

use super::columns::{ColumnArgs, ensure_output};
use raig_bench::plot::learned_motion_map;

/// Arguments of `raig train-motion`.
#[derive(Debug, Args)]
pub struct TrainArgs {
    #[command(flatten)]
    columns: ColumnArgs,
    /// Width of the histogram's rate bins, deg/s.
    #[arg(long, default_value_t = 1.0, value_name = "DPS")]
    bin: f64,
    /// Standard deviation of the regularising Gaussian kernel, deg/s.
    #[arg(long, default_value_t = 2.0, value_name = "DPS")]
    kernel: f64,
    /// No exact-zero component: transitions to an exactly zero rate go into the histogram like
    /// every other sample (the model as the paper describes it: a histogram regularised with a
    /// Gaussian kernel, nothing else).
    #[arg(long)]
    no_exact_zero: bool,
    /// The trained model (JSON).
    #[arg(short, long, value_name = "motion.json")]
    output: PathBuf,
    /// PNG of log P(x_t | x_t-1) (the paper's Fig. 7).
    #[arg(long, value_name = "motion.png")]
    plot: Option<PathBuf>,
}

pub fn run(args: &TrainArgs) -> anyhow::Result<()> {
    let (recording, _) = args.columns.read()?;
    let Some(truth) = recording.truth_rate_dps() else {
        bail!(
            "{}: no truth rate: the model is learned from ground truth; name its column with --truth-rate COL (a column named truth_rate_dps is taken without it)",
            args.columns.input.display()
        );
    };
    let period_s = recording.sample_period_s().with_context(|| {
        format!(
            "{}: fewer than two frames: no sample period to train at",
            args.columns.input.display()
        )
    })?;
    let model = LearnedMotion::train_with(
        truth,
        period_s,
        RateGrid::default(),
        args.bin,
        args.kernel,
        !args.no_exact_zero,
        &args.columns.input.display().to_string(),
    )?;
    ensure_output(&args.columns.input, &args.output)?;
    raig_io::write_atomic(&args.output, model.to_json()?.as_bytes())
        .with_context(|| args.output.display().to_string())?;
    eprintln!(
        "trained on {} transitions of {}: {} bins of {} deg/s, P(stay at 0) = {:.4}; wrote {}",
        model.samples,
        args.columns.input.display(),
        model.bins,
        model.bin_dps,
        model.stay_zero,
        args.output.display()
    );
    if let Some(path) = &args.plot {
        learned_motion_map(path, &model).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        eprintln!("wrote {}", path.display());
    }
    Ok(())
}
