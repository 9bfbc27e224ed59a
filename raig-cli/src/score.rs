//! `raig score`: an output of `raig filter` (or any estimate with the same columns) against
//! the truth in the recording it was made from: orientation (BROAD's measure), gravity
//! consistency across rests (accelerometers, no truth needed) or heading. Prints the numbers
//! and, with `--json`, writes them.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use clap::{Args, ValueEnum};
use raig_core::attitude::Axis;
use raig_core::attitude::Quaternion;
use raig_fuse::score::{
    Align, GravityColumns, GravityReference, HoldThresholds, join_times, score_heading,
    score_orientation,
};
use raig_io::ArrayDescription;
use raig_io::{NumericTable, read_numeric_columns};
use serde_json::json;

use super::columns::{ensure_output, ensure_parent};

/// The measure `raig score` computes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Measure {
    /// The estimate's `q_w..q_z` against the recording's `truth_qw..truth_qz` (BROAD's
    /// measure, over the samples whose `moving` is 1 when the recording has that column).
    Orientation,
    /// The estimate's `q_w..q_z` across the recording's rests, from its accelerometers.
    Gravity,
    /// The estimate's heading column through the recording's rests (found as for gravity),
    /// where the true heading does not change.
    RestDrift,
    /// The estimate's `q_w..q_z` through the recording's rests (found as for gravity): the
    /// angle between its up and the rest's gravity direction, for an attitude in an earth
    /// frame (`raig filter --attitude`).
    RestTilt,
    /// The estimate's heading column against the recording's `truth_heading_deg`.
    Heading,
}

/// `raig score ESTIMATE.csv --recording REC.csv --measure ...`.
#[derive(Debug, Args)]
pub struct ScoreArgs {
    /// The estimate: a `raig filter` output (`t_s` and its columns; `.csv` or `.csv.gz`).
    pub estimate: PathBuf,
    /// The recording the estimate was made from (its truth, motion flag or accelerometers).
    #[arg(long)]
    pub recording: PathBuf,
    /// What to score.
    #[arg(long, value_enum)]
    pub measure: Measure,
    /// How the estimated orientation is aligned to the truth at the first sample in motion
    /// (orientation): `full` for raig's gyro-only attitude, `heading` for an estimate that
    /// knows gravity, `none` for one in the truth's earth frame.
    #[arg(long, value_enum, default_value = "full")]
    pub align: AlignArg,
    #[command(flatten)]
    pub gravity: GravityArgs,
    /// Read the rests (gravity, rest-drift) through an array file instead of --accel and
    /// --gyro: the recording's body axes x, y and z and the accelerometers its IMUs declare
    /// (`accel` and `accel_scale` in each [[imu]]), as `raig filter --array` reads them.
    #[arg(long, value_name = "ARRAY.toml")]
    pub array: Option<PathBuf>,
    /// The gyros' full scale, deg/s (gravity): a move during which any gyro reads within 1% of
    /// it is reported as saturated and left out of the mean (the MIMU4444's 2000); absent,
    /// every move counts.
    #[arg(long, value_name = "DPS")]
    pub full_scale: Option<f64>,
    /// The estimate's heading column (heading).
    #[arg(long, default_value = "heading_deg")]
    pub heading_column: String,
    /// Write the score as JSON here as well.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

/// Where the gravity reference is read from (`raig score --measure gravity`, `raig tune`'s
/// gravity objective): the recording's accelerometer and gyro columns and the rest thresholds.
#[derive(Debug, Args)]
pub struct GravityArgs {
    /// The recording's accelerometer columns (gravity), `{axis}` standing for x, y and z; a
    /// glob averages several IMUs (`imu*_a{axis}` for the MIMU4444 board).
    #[arg(long, default_value = "a{axis}_mps2")]
    pub accel: String,
    /// Factor from the accelerometer's units to g (gravity; 1/9.80665 for m/s^2, 1/2048 for
    /// the MIMU4444's counts).
    #[arg(long, default_value_t = 1.0 / 9.80665)]
    pub accel_scale: f64,
    /// The recording's gyro columns (gravity, to find the rests), `{axis}` as for `--accel`.
    #[arg(long, default_value = "g{axis}_dps")]
    pub gyro: String,
    /// Factor from the gyro's units to deg/s (gravity; 1/16.4 for the MIMU4444's counts).
    #[arg(long, default_value_t = 1.0)]
    pub gyro_scale: f64,
    /// Largest spread of the mean gyro in a 1-s block of a rest, deg/s (gravity).
    #[arg(long, default_value_t = HoldThresholds::default().gyro_spread_dps)]
    pub rest_gyro_dps: f64,
    /// Largest spread of the mean accelerometer in a 1-s block of a rest, g (gravity).
    #[arg(long, default_value_t = HoldThresholds::default().accel_spread_g)]
    pub rest_accel_g: f64,
}

impl GravityArgs {
    /// The columns as [`GravityColumns`], every number checked (the error names the flag),
    /// with the gyros' full scale.
    pub fn columns(&self, full_scale_dps: Option<f64>) -> anyhow::Result<GravityColumns> {
        for (flag, value) in [
            ("--accel-scale", self.accel_scale),
            ("--gyro-scale", self.gyro_scale),
            ("--rest-gyro-dps", self.rest_gyro_dps),
            ("--rest-accel-g", self.rest_accel_g),
            ("--full-scale", full_scale_dps.unwrap_or(1.0)),
        ] {
            if !(value.is_finite() && value > 0.0) {
                bail!("{flag}: expected a positive finite number, found {value}");
            }
        }
        Ok(GravityColumns {
            accel: self.accel.clone(),
            accel_scale: self.accel_scale,
            gyro: self.gyro.clone(),
            gyro_scale: self.gyro_scale,
            thresholds: HoldThresholds {
                gyro_spread_dps: self.rest_gyro_dps,
                accel_spread_g: self.rest_accel_g,
                ..HoldThresholds::default()
            },
            full_scale_dps,
        })
    }
}

/// [`Align`] as a flag.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum AlignArg {
    /// Wholly.
    Full,
    /// About the vertical.
    Heading,
    /// Not at all.
    None,
}

const QUATERNION: [&str; 4] = ["q_w", "q_x", "q_y", "q_z"];
const TRUTH_QUATERNION: [&str; 4] = ["truth_qw", "truth_qx", "truth_qy", "truth_qz"];

pub fn run(args: &ScoreArgs) -> anyhow::Result<()> {
    if let Some(json) = &args.json {
        ensure_output(&args.estimate, json)?;
        ensure_output(&args.recording, json)?;
    }
    let gravity = args.gravity.columns(args.full_scale)?;
    let heading = args.heading_column.as_str();
    let estimate = read_numeric_columns(&args.estimate, |name| {
        name == "t_s" || QUATERNION.contains(&name) || name == heading
    })?;
    let est_t = estimate.require("t_s", "time")?;
    let recording_path = args.recording.display().to_string();
    let recording = read_numeric_columns(&args.recording, |name| {
        name == "t_s"
            || name == "moving"
            || name == "truth_heading_deg"
            || TRUTH_QUATERNION.contains(&name)
            || (matches!(
                args.measure,
                Measure::Gravity | Measure::RestDrift | Measure::RestTilt
            ) && gravity.wants(name))
    })?;
    let rec_t = recording.require("t_s", "time")?;
    let rows = join_times(est_t, rec_t)
        .with_context(|| format!("{} against {recording_path}", args.estimate.display()))?;
    let inputs = Inputs {
        args,
        estimate: &estimate,
        recording: &recording,
        rows: &rows,
        recording_path: &recording_path,
    };
    let rests = || match &args.array {
        Some(array) => array_reference(array, &args.recording, gravity.thresholds, args.full_scale),
        None => Ok(gravity.reference(&recording)?),
    };
    let value = match args.measure {
        Measure::Orientation => orientation(&inputs)?,
        Measure::Gravity => gravity_measure(&inputs, &rests()?)?,
        Measure::RestDrift => rest_drift_measure(&inputs, &rests()?)?,
        Measure::RestTilt => rest_tilt_measure(&inputs, &rests()?)?,
        Measure::Heading => heading_measure(&inputs)?,
    };
    if let Some(path) = &args.json {
        write_json(
            path,
            &json!({
                "estimate": args.estimate.display().to_string(),
                "recording": recording_path,
                "result": value,
            }),
        )?;
    }
    Ok(())
}

/// What every measure reads: the flags, both tables, and for each estimate row its row of
/// the recording.
struct Inputs<'a> {
    args: &'a ScoreArgs,
    estimate: &'a NumericTable,
    recording: &'a NumericTable,
    rows: &'a [usize],
    recording_path: &'a str,
}

/// `--measure orientation`.
fn orientation(inputs: &Inputs<'_>) -> anyhow::Result<serde_json::Value> {
    let Inputs {
        args,
        estimate,
        recording,
        rows,
        ..
    } = *inputs;
    let est_t = estimate.require("t_s", "time")?;
    let est_q = quaternions(estimate, &QUATERNION, "estimate quaternion")?;
    let truth_all = quaternions(recording, &TRUTH_QUATERNION, "truth quaternion")?;
    let truth: Vec<Quaternion> = rows.iter().map(|&r| truth_all[r]).collect();
    let moving = recording
        .get("moving")
        .map(|m| rows.iter().map(|&r| m[r] != 0.0).collect::<Vec<bool>>());
    let align = match args.align {
        AlignArg::Full => Align::Full,
        AlignArg::Heading => Align::Heading,
        AlignArg::None => Align::None,
    };
    let s = score_orientation(&est_q, &truth, moving.as_deref(), align, est_t)?;
    println!(
        "{}: orientation over {} samples{} (aligned at {} s): RMSE total {:.3} deg, heading {:.3} deg, inclination {:.3} deg; mean |heading error| {:.3} deg",
        args.estimate.display(),
        s.samples,
        if moving.is_some() { " in motion" } else { "" },
        s.aligned_at_s,
        s.rmse_total_deg,
        s.rmse_heading_deg,
        s.rmse_inclination_deg,
        s.mean_abs_heading_deg
    );
    Ok(json!({"measure": "orientation", "score": s}))
}

/// The rests of the recording at `input` read through the array file at `array` (its body axes
/// x, y and z and its accelerometers).
pub(crate) fn array_reference(
    array: &Path,
    input: &Path,
    thresholds: HoldThresholds,
    full_scale_dps: Option<f64>,
) -> anyhow::Result<GravityReference> {
    let description = ArrayDescription::load(array)?;
    let origin = array.display().to_string();
    let (axes, force) =
        super::columns::body_axes_with_force(&description, input, &Axis::ALL, &origin)?;
    let axes: Vec<(Axis, raig_core::Recording)> = Axis::ALL.into_iter().zip(axes).collect();
    array_reference_of(&origin, input, &axes, &force, thresholds, full_scale_dps)
}

/// [`array_reference`] with the body axes and the specific force already read (`axes` and
/// `force`, of `input` through the array file `origin`).
pub(crate) fn array_reference_of(
    origin: &str,
    input: &Path,
    axes: &[(Axis, raig_core::Recording)],
    force: &raig_io::SpecificForce,
    thresholds: HoldThresholds,
    full_scale_dps: Option<f64>,
) -> anyhow::Result<GravityReference> {
    GravityReference::from_array(axes, force, thresholds, full_scale_dps)
        .with_context(|| format!("{} through {origin}", input.display()))
}

/// `--measure gravity` across the rests `reference`.
fn gravity_measure(
    inputs: &Inputs<'_>,
    reference: &GravityReference,
) -> anyhow::Result<serde_json::Value> {
    let Inputs {
        args,
        estimate,
        recording_path,
        ..
    } = *inputs;
    let est_t = estimate.require("t_s", "time")?;
    let est_q = quaternions(estimate, &QUATERNION, "estimate quaternion")?;
    let s = reference
        .score(est_t, &est_q)
        .with_context(|| format!("{recording_path}: rests"))?;
    println!(
        "{}: gravity consistency over {} moves between {} rests: mean error {:.3} deg per move{}",
        args.estimate.display(),
        s.moves.len() - s.saturated_moves,
        s.holds,
        s.mean_error_deg,
        if s.saturated_moves > 0 {
            format!(
                " ({} more with a gyro at full scale, left out)",
                s.saturated_moves
            )
        } else {
            String::new()
        }
    );
    Ok(json!({"measure": "gravity", "score": s}))
}

/// `--measure rest-tilt` through the rests `reference`.
fn rest_tilt_measure(
    inputs: &Inputs<'_>,
    reference: &GravityReference,
) -> anyhow::Result<serde_json::Value> {
    let Inputs {
        args,
        estimate,
        recording_path,
        ..
    } = *inputs;
    let est_t = estimate.require("t_s", "time")?;
    let est_q = quaternions(estimate, &QUATERNION, "estimate quaternion")?;
    let s = reference
        .rest_tilt(est_t, &est_q)
        .with_context(|| format!("{recording_path}: rests"))?;
    println!(
        "{}: tilt against gravity through {} rests: mean {:.3} deg, worst {:.3} deg",
        args.estimate.display(),
        s.rests,
        s.mean_deg,
        s.worst_deg
    );
    Ok(json!({"measure": "rest-tilt", "score": s}))
}

/// `--measure rest-drift` through the rests `reference`.
fn rest_drift_measure(
    inputs: &Inputs<'_>,
    reference: &GravityReference,
) -> anyhow::Result<serde_json::Value> {
    let Inputs {
        args,
        estimate,
        recording_path,
        ..
    } = *inputs;
    let est_t = estimate.require("t_s", "time")?;
    let heading = estimate.require(&args.heading_column, "estimate heading")?;
    let s = reference
        .rest_drift(est_t, heading)
        .with_context(|| format!("{recording_path}: rests"))?;
    println!(
        "{}: heading drift through {} rests: {:+.3} deg ({:.3} deg in absolute value), final heading {:.3} deg",
        args.estimate.display(),
        s.rests,
        s.drift_deg,
        s.abs_drift_deg,
        s.final_heading_deg
    );
    Ok(json!({"measure": "rest-drift", "score": s}))
}

/// `--measure heading`.
fn heading_measure(inputs: &Inputs<'_>) -> anyhow::Result<serde_json::Value> {
    let Inputs {
        args,
        estimate,
        recording,
        rows,
        ..
    } = *inputs;
    let pick = |column: &[f64]| rows.iter().map(|&r| column[r]).collect::<Vec<f64>>();
    let heading = args.heading_column.as_str();
    let est = estimate.require(heading, "estimate heading")?;
    let truth = pick(recording.require("truth_heading_deg", "truth heading")?);
    let s = score_heading(est, &truth)?;
    println!(
        "{}: heading over {} samples: mean |error| {:.4} deg, RMSE {:.4} deg, final {:+.4} deg",
        args.estimate.display(),
        s.samples,
        s.mean_abs_deg,
        s.rmse_deg,
        s.final_deg
    );
    Ok(json!({"measure": "heading", "score": s}))
}

/// The four columns `names` of `table` as unit quaternions (scalar first).
fn quaternions(
    table: &NumericTable,
    names: &[&str; 4],
    role: &'static str,
) -> anyhow::Result<Vec<Quaternion>> {
    let columns = names
        .iter()
        .map(|n| table.require(n, role))
        .collect::<Result<Vec<_>, _>>()?;
    Ok((0..table.rows())
        .map(|k| [columns[0][k], columns[1][k], columns[2][k], columns[3][k]])
        .collect())
}

fn write_json(path: &Path, value: &serde_json::Value) -> anyhow::Result<()> {
    ensure_parent(path)?;
    let text = serde_json::to_string_pretty(value)? + "\n";
    raig_io::write_atomic(path, text.as_bytes())
        .with_context(|| format!("cannot write {}", path.display()))?;
    eprintln!("wrote {}", path.display());
    Ok(())
}
