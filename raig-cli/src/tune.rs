//! `raig tune`: choose a filter's free parameters from a recording (Nelder-Mead over the
//! predictive log-likelihood, over the gravity consistency across rests of an array with
//! accelerometers, or over the heading error when the recording has truth), with a held-out
//! split; writes a ready filter TOML and a report.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;

use super::columns::{ColumnArgs, ensure_output};
use super::score::{GravityArgs, array_reference_of};
use raig_bench::tune::{Objective, TuneSpec, Tuning, load_spec, progress_bar};

/// Arguments of `raig tune`.
#[derive(Debug, Args)]
pub struct TuneArgs {
    #[command(flatten)]
    columns: ColumnArgs,
    /// The tuning spec (TOML: `[filter]`, `objective`, `calibration`, `segment`, `warmup`,
    /// `max_iterations`, `[parameters]` key = [low, high]); default: the RAIG filter's peak,
    /// sigma_b, bias smoothing and noise scale against the likelihood.
    #[arg(long, value_name = "TUNE.toml")]
    spec: Option<PathBuf>,
    /// The gyros' full scale, deg/s (as for `raig filter`; with the gravity objective, moves
    /// with a reading at it are also left out of the objective, as `raig score` leaves them).
    #[arg(long, value_name = "DPS")]
    full_scale: Option<f64>,
    /// The gravity objective's rests (`objective = "gravity"` in the spec, with --array and
    /// --axes xyz): the array file's accelerometers and body axes when it declares
    /// accelerometers (`accel` in its [[imu]]), else these accelerometer and gyro columns, as
    /// for `raig score`.
    #[command(flatten)]
    gravity: GravityArgs,
    /// JSON report: each parameter's bounds, start and tuned value, the objective before and
    /// after on the training and held-out segments.
    #[arg(long, value_name = "REPORT.json")]
    report: Option<PathBuf>,
    /// Also map the training objective over a grid of two tuned parameters,
    /// e.g. `--surface motion.peak,bias.smoothing_s` (the others at the given values).
    #[arg(long, value_name = "KEY_X,KEY_Y", value_delimiter = ',')]
    surface: Vec<String>,
    /// Points a side of the --surface grid.
    #[arg(long, default_value_t = 9, value_name = "N")]
    surface_points: usize,
    /// The --surface map as a PNG (its values go into the report).
    #[arg(long, value_name = "SURFACE.png", requires = "surface")]
    surface_png: Option<PathBuf>,
    /// Write the tuned config even when it scores worse than the given one on the held-out
    /// segments (without it, that is an error and nothing is written but the report).
    #[arg(long)]
    force: bool,
    /// The tuned filter config (TOML), ready for `raig filter --config`.
    #[arg(short, long, value_name = "TUNED.toml")]
    output: PathBuf,
}

pub fn run(args: &TuneArgs) -> anyhow::Result<()> {
    let (spec, origin) = match &args.spec {
        Some(path) => {
            ensure_output(path, &args.output)?;
            (load_spec(path)?, path.display().to_string())
        }
        None => {
            let spec = TuneSpec::default();
            spec.validate("the default spec")?;
            (spec, "the default spec".to_string())
        }
    };
    ensure_output(&args.columns.input, &args.output)?;
    if let Some(report) = &args.report {
        ensure_output(&args.columns.input, report)?;
    }
    let input = args.columns.input.display().to_string();
    let axes;
    let reference;
    let recording;
    let tuning = if spec.objective == Objective::Gravity {
        let Some(array) = args.columns.array.as_deref() else {
            anyhow::bail!(
                "{origin}: objective = \"gravity\" scores the attitude of an array's three body axes: give --array ARRAY.toml --axes xyz, with accelerometers in the array file (`accel` in its [[imu]]) or their columns (--accel, --accel-scale)"
            );
        };
        let columns = args.gravity.columns(args.full_scale)?;
        let description = raig_io::ArrayDescription::load(array)?;
        reference = if description.has_accelerometers() {
            // The array's own accelerometers and body axes give the rests (one read).
            let force;
            (axes, _, force) = args.columns.read_axes_with_force()?;
            array_reference_of(
                &array.display().to_string(),
                &args.columns.input,
                &axes,
                &force,
                columns.thresholds,
                args.full_scale,
            )?
        } else {
            axes = args.columns.read_axes()?.0;
            let table = raig_io::read_numeric_columns(&args.columns.input, |name| {
                name == "t_s" || columns.wants(name)
            })?;
            columns.reference(&table)?
        };
        Tuning::for_gravity(&axes, &reference, &spec, &origin, args.full_scale)
    } else {
        recording = args.columns.read()?.0;
        Tuning::new(&recording, &spec, &origin, args.full_scale)
    };
    let tuning = tuning
        .with_context(|| input.clone())?
        .with_progress(progress_bar(&spec, "tune"));
    let (report, tuned) = tuning.run()?;
    let surface = match args.surface.as_slice() {
        [x, y] => {
            let surface = tuning.surface(x, y, args.surface_points)?;
            if let Some(png) = &args.surface_png {
                ensure_output(&args.columns.input, png)?;
                raig_bench::plot::surface_map(
                    png,
                    &format!(
                        "raig tune: {} on the training segments of {}",
                        report.unit,
                        args.columns.input.display()
                    ),
                    &surface,
                )
                .map_err(|e| anyhow::anyhow!("{}: {e}", png.display()))?;
                eprintln!("wrote {}", png.display());
            }
            Some(surface)
        }
        [] => None,
        other => {
            anyhow::bail!("--surface: expected two parameter keys KEY_X,KEY_Y, found {other:?}")
        }
    };
    let worse = report.held_out_worse();
    if worse.is_none() || args.force {
        let text = toml::to_string(&tuned).context("the tuned config")?;
        raig_io::write_atomic(&args.output, text.as_bytes())
            .with_context(|| args.output.display().to_string())?;
    }
    if let Some(path) = &args.report {
        let json = serde_json::to_string_pretty(&serde_json::json!({
            "report": report,
            "surface": surface,
        }))?;
        raig_io::write_atomic(path, json.as_bytes()).with_context(|| path.display().to_string())?;
    }
    println!("parameter  low  high  given  tuned");
    for p in &report.parameters {
        println!(
            "{}  {}  {}  {}  {:.6}",
            p.key, p.low, p.high, p.start, p.tuned
        );
    }
    println!(
        "objective ({}): training {:.6} -> {:.6}, held out {:.6} -> {:.6} ({} + {} {}, {} evaluations, {} iterations, {})",
        report.unit,
        report.train_before,
        report.train_after,
        report.held_out_before,
        report.held_out_after,
        report.segments[0],
        report.segments[1],
        if report.objective == Objective::Gravity {
            "moves"
        } else {
            "segments"
        },
        report.evaluations,
        report.iterations,
        report.termination
    );
    for warning in report.parameters.iter().filter_map(|p| p.bound_warning()) {
        eprintln!("warning: {warning}");
    }
    match worse {
        Some(worse) if !args.force => anyhow::bail!(
            "{worse}; {} not written (--force writes it anyway)",
            args.output.display()
        ),
        Some(worse) => eprintln!("WARNING: {worse}; written anyway (--force)"),
        None => {}
    }
    eprintln!("wrote {}", args.output.display());
    Ok(())
}
