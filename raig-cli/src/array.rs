//! `raig array check`: what each body axis of an array file is made of, and whether each
//! IMU's rotated readings agree with the others' (a flipped axis shows as a negative
//! correlation, swapped axes as none), and its accelerometers' specific force too.

use std::path::PathBuf;

use clap::{Args, Subcommand};
use raig_core::attitude::Axis;
use raig_io::ArrayDescription;

use super::columns::ColumnArgs;

/// `raig array ...`.
#[derive(Debug, Subcommand)]
pub enum ArrayCommand {
    /// Print what each body axis is made of (IMU, signed columns, scale), read the recording
    /// through it and compare each IMU's body rates with the mean of the others.
    Check(CheckArgs),
}

/// Arguments of `raig array check`.
#[derive(Debug, Args)]
pub struct CheckArgs {
    /// The array file (TOML).
    array: PathBuf,
    /// A recording to read through it (CSV, or a ROS 2 bag when the IMUs name topics).
    input: PathBuf,
}

pub fn run(command: &ArrayCommand) -> anyhow::Result<()> {
    match command {
        ArrayCommand::Check(args) => check(args),
    }
}

fn check(args: &CheckArgs) -> anyhow::Result<()> {
    let description = ArrayDescription::load(&args.array)?;
    println!(
        "{}: {} IMUs ({} enabled){}",
        args.array.display(),
        description.imus.len(),
        description.imus.iter().filter(|i| i.enabled).count(),
        description
            .name
            .as_deref()
            .map_or(String::new(), |n| format!(", `{n}`"))
    );
    let plans: Vec<_> = Axis::ALL.map(|a| description.plan(a)).into();
    let axes: Vec<Axis> = plans
        .iter()
        .filter(|p| !p.sources.is_empty())
        .map(|p| p.axis)
        .collect();
    for plan in &plans {
        print!("{}", description.describe(plan));
    }
    let columns = ColumnArgs::for_array(args.input.clone(), args.array.clone(), axes.clone());
    // The accelerometers, when the array has them, in the same read as the gyros.
    let (recordings, report, force) = if description.has_accelerometers() {
        let (recordings, report, force) = columns.read_axes_with_force()?;
        (recordings, report, Some(force))
    } else {
        let (recordings, report) = columns.read_axes()?;
        (recordings, report, None)
    };
    println!(
        "{}: {} frames, {} columns read",
        args.input.display(),
        report.rows,
        report.gyro_columns.len()
    );
    for (axis, recording) in &recordings {
        let n = recording.n_gyros();
        if n < 2 {
            println!("body {axis}: one IMU, nothing to compare");
            continue;
        }
        println!("body {axis}: correlation of each IMU with the mean of the others");
        for (i, name) in recording.gyro_names().iter().enumerate() {
            let r = correlation_with_others(recording.rates_dps(), n, i);
            let flag = if r < FOLLOWS {
                "  <- does not follow the others: check this IMU's mounting and columns"
            } else {
                ""
            };
            println!("  {name}: {r:+.4}{flag}");
        }
    }
    if let Some(force) = force {
        println!(
            "accelerometers: {} IMUs; mean angle of each IMU's specific force to the mean of all (samples with the mean above {ACCEL_FLOOR_G} g)",
            force.imus.len()
        );
        for (name, per_sample) in force.imus.iter().zip(&force.per_imu_mps2) {
            let angle = mean_angle_deg(per_sample, &force.mean_mps2);
            let flag = if angle > ACCEL_AGREES_DEG {
                "  <- does not follow the others: check this IMU's mounting and accel columns"
            } else {
                ""
            };
            println!("  {name}: {angle:.2} deg{flag}");
        }
    }
    Ok(())
}

/// Above this mean angle to the array's mean specific force, an IMU's accelerometer is
/// flagged (a flipped axis gives tens of degrees; lever arms and noise a degree or two).
const ACCEL_AGREES_DEG: f64 = 20.0;
/// Samples whose mean specific force is below this, in g, are left out of the angle (free
/// fall, or gravity cancelled by motion: no direction to compare).
const ACCEL_FLOOR_G: f64 = 0.5;

/// The mean over samples of the angle between `a` and `b`, deg, over the samples where `b`
/// exceeds [`ACCEL_FLOOR_G`] (0 when none does).
fn mean_angle_deg(a: &[[f64; 3]], b: &[[f64; 3]]) -> f64 {
    let floor = ACCEL_FLOOR_G * raig_io::STANDARD_GRAVITY_MPS2;
    let norm = |v: &[f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    let (mut sum, mut count) = (0.0, 0usize);
    for (u, v) in a.iter().zip(b) {
        let (nu, nv) = (norm(u), norm(v));
        if nv < floor || nu == 0.0 {
            continue;
        }
        let cross = [
            u[1] * v[2] - u[2] * v[1],
            u[2] * v[0] - u[0] * v[2],
            u[0] * v[1] - u[1] * v[0],
        ];
        let dot = u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
        sum += norm(&cross).atan2(dot).to_degrees();
        count += 1;
    }
    if count == 0 { 0.0 } else { sum / count as f64 }
}

/// Below this correlation with the others' mean, an IMU's body axis is flagged: a flipped
/// axis gives about -1, swapped axes about 0 (on any recording that turns about the axes).
const FOLLOWS: f64 = 0.5;

/// Pearson correlation of gyro `i` with the mean of the other gyros, over every frame of a
/// frame-major buffer of `n` gyros (0 when either does not vary).
fn correlation_with_others(rates: &[f64], n: usize, i: usize) -> f64 {
    let (mut sa, mut sb, mut saa, mut sbb, mut sab) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let mut frames = 0.0;
    for frame in rates.chunks_exact(n) {
        let a = frame[i];
        let b = (frame.iter().sum::<f64>() - a) / (n - 1) as f64;
        sa += a;
        sb += b;
        saa += a * a;
        sbb += b * b;
        sab += a * b;
        frames += 1.0;
    }
    let cov = sab - sa * sb / frames;
    let va = saa - sa * sa / frames;
    let vb = sbb - sb * sb / frames;
    if va > 0.0 && vb > 0.0 {
        cov / (va * vb).sqrt()
    } else {
        0.0
    }
}
