//! `raig simulate`: the simulated 72-gyro testbed to CSV or NumPy, streamed in chunks with a
//! progress bar.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use raig_core::Seconds;
use raig_core::config::from_toml_str;
use raig_io::RecordingWriter;
use raig_sim::{Chunk, PRESETS, SimConfig, Simulator};

use super::columns::{ensure_parent, parse_seconds};
use raig_bench::plot::{Figure, Series, Style};

/// Arguments of `raig simulate`.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// A built-in preset: paper-static (72 gyros, 25 h, still) or paper-servo (72 gyros, servo).
    #[arg(long, default_value = "paper-servo", value_name = "NAME")]
    preset: String,
    /// A full simulator config in TOML (every key of the preset; see README); overrides --preset.
    #[arg(long, value_name = "SIM.toml")]
    config: Option<PathBuf>,
    /// Length of the recording, e.g. 2h, 90min.
    #[arg(long, value_parser = parse_seconds, value_name = "DURATION")]
    duration: Option<Seconds>,
    /// Seed of every random stream.
    #[arg(long)]
    seed: Option<u64>,
    /// Keep the first N gyros (gyro i is the same whatever N).
    #[arg(long, value_name = "N")]
    gyros: Option<usize>,
    /// Print the resulting config as TOML and exit.
    #[arg(long)]
    print_config: bool,
    /// Run even when the output's size estimate exceeds the 10 GB disk cap.
    #[arg(long)]
    allow_large: bool,
    /// PNG of each gyro's zero-rate bias change (1-min means minus the first minute) over the
    /// run, as in the paper's Fig. 2.
    #[arg(long, value_name = "biases.png")]
    bias_plot: Option<PathBuf>,
    /// A 3-axis array instead of z gyros: IMUs of three gyros each (the sensor of --preset or
    /// --config) on a body that moves as `ground-robot` (drives, turns, stops, roll and pitch
    /// vibration) or `servo` (the config's servo, about z). Writes OUT.csv (t_s,
    /// imu{i}_g{x,y,z}, truth_rate_{x,y,z}_dps, truth_q_{w,x,y,z}) and the array file beside
    /// it (OUT.array.toml) for `raig filter --array`.
    #[arg(long, value_name = "PROFILE", value_parser = ["ground-robot", "servo"])]
    body: Option<String>,
    /// With --body: the number of IMUs (default 8).
    #[arg(long, value_name = "N", requires = "body")]
    imus: Option<usize>,
    /// With --body: identity, paper-block (gyros 9-16 of every 24 turned 90 deg about z) or
    /// mixed (upright, underside, turned about z, random rotations in turn).
    #[arg(long, value_name = "SET", requires = "body", value_parser = ["identity", "paper-block", "mixed"])]
    mountings: Option<String>,
    /// With --body ground-robot: the standard deviation of the yaw rate's wander while it
    /// drives, deg/s (a heading controller's corrections on a real floor; default 0: straight
    /// drives), with a correlation time of 1 s.
    #[arg(long, value_name = "DPS", requires = "body")]
    drive_wander_dps: Option<f64>,
    /// Output: .csv (t_s, g00.., truth_rate_dps, truth_heading_deg) or .npy (+ .npy.json sidecar).
    #[arg(
        short,
        long,
        value_name = "OUT.csv|OUT.npy",
        required_unless_present = "print_config"
    )]
    output: Option<PathBuf>,
}

pub fn run(args: &SimulateArgs) -> anyhow::Result<()> {
    let config = match &args.config {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("cannot read {}", path.display()))?;
            from_toml_str::<SimConfig>(&text, &path.display().to_string())?
        }
        None => SimConfig::preset(&args.preset)
            .with_context(|| format!("--preset: choose one of {}", PRESETS.join(", ")))?,
    };
    let config = config.with_overrides(args.duration, args.seed, args.gyros);
    if args.print_config {
        print!("{}", toml::to_string_pretty(&config)?);
        return Ok(());
    }
    let output = args.output.as_ref().context("-o OUT is required")?;
    if let Some(profile) = &args.body {
        return run_body(args, config, profile, output);
    }
    let npy = output
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("npy"));
    raig_core::budget::check(
        format!("raig simulate: {}", config.size_description()),
        config.disk_estimate_bytes(npy),
        raig_core::budget::Resource::Disk,
        args.allow_large,
        "shorten --duration, reduce --gyros, or pass --allow-large",
    )?;
    let mut sim = Simulator::new(config)?;
    ensure_parent(output)?;
    let frames = sim.remaining();
    let names = sim.gyro_names();
    let truth = sim.has_truth();
    let mut writer =
        RecordingWriter::create(output, &names, truth, frames as u64, &sim.metadata())?;
    let bar = ProgressBar::new(frames as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} simulating [{bar:40}] {percent}% {pos}/{len} frames, eta {eta}",
        )
        .expect("valid template"),
    );
    let n = names.len();
    let block = (60.0 * sim.config().log_rate_hz).round() as usize;
    let mut sums = vec![0.0; n];
    let mut in_block = 0usize;
    let mut block_means: Vec<Vec<f64>> = vec![Vec::new(); n];
    let mut chunk = Chunk::default();
    // At most about 2 million values (16 MB) per chunk, whatever the gyro count.
    let chunk_frames = (2_000_000 / n.max(1)).clamp(1, 20_000);
    while sim.next_chunk(chunk_frames, &mut chunk) > 0 {
        for (k, &t) in chunk.time_s.iter().enumerate() {
            let rates = &chunk.rates_dps[k * n..(k + 1) * n];
            let tr = truth.then(|| (chunk.truth_rate_dps[k], chunk.truth_heading_deg[k]));
            writer.push(t, rates, tr)?;
            if args.bias_plot.is_some() {
                let truth_rate = if truth { chunk.truth_rate_dps[k] } else { 0.0 };
                for (s, r) in sums.iter_mut().zip(rates) {
                    *s += r - truth_rate;
                }
                in_block += 1;
                if in_block == block {
                    for (m, s) in block_means.iter_mut().zip(&mut sums) {
                        m.push(*s / block as f64);
                        *s = 0.0;
                    }
                    in_block = 0;
                }
            }
        }
        bar.inc(chunk.time_s.len() as u64);
    }
    writer.finish()?;
    bar.finish_and_clear();
    eprintln!("wrote {} ({frames} frames of {n} gyros)", output.display());
    if let Some(path) = &args.bias_plot {
        bias_figure(&block_means)
            .save_png(path, 1000, 650)
            .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        eprintln!("wrote {}", path.display());
    }
    Ok(())
}

fn bias_figure(block_means: &[Vec<f64>]) -> Figure {
    let series = block_means
        .iter()
        .enumerate()
        .filter(|(_, m)| !m.is_empty())
        .map(|(g, m)| Series {
            label: String::new(),
            points: m
                .iter()
                .enumerate()
                .map(|(k, v)| ((k as f64 + 0.5) / 60.0, v - m[0]))
                .collect(),
            style: Style::Line,
            color: Some(g),
        })
        .collect();
    Figure {
        title: "Zero-rate bias change of each gyro (1-min means)".into(),
        x_label: "time (h)".into(),
        y_label: "bias change since the first minute (deg/s)".into(),
        log_x: false,
        log_y: false,
        series,
        marks: Vec::new(),
    }
}

/// `raig simulate --body`: a 3-axis array, its CSV and its array file.
fn run_body(
    args: &SimulateArgs,
    config: SimConfig,
    profile: &str,
    output: &std::path::Path,
) -> anyhow::Result<()> {
    use raig_sim::body::{BodyProfile, BodySimConfig, MountingSet, simulate_body};
    if output
        .extension()
        .is_none_or(|e| !e.eq_ignore_ascii_case("csv"))
    {
        anyhow::bail!("-o: --body writes CSV (OUT.csv), not {}", output.display());
    }
    let imus = args.imus.unwrap_or(8);
    let body = BodySimConfig {
        // The servo preset's 2 h unless --duration; for the ground robot 10 min by default.
        base: if profile == "ground-robot" && args.duration.is_none() && args.config.is_none() {
            SimConfig {
                duration: Seconds(600.0),
                ..config
            }
        } else {
            config
        },
        imus,
        profile: if profile == "servo" {
            BodyProfile::Servo
        } else {
            BodyProfile::GroundRobot
        },
        mountings: match args.mountings.as_deref() {
            Some("paper-block") => MountingSet::PaperBlock,
            Some("mixed") => MountingSet::Mixed,
            _ => MountingSet::Identity,
        },
        still_start_s: 30.0,
        accel: Default::default(),
        signals: Default::default(),
        wander: raig_sim::body::DriveWanderSim {
            sd_dps: args.drive_wander_dps.unwrap_or(0.0),
            ..Default::default()
        },
    };
    if args.drive_wander_dps.is_some() && profile != "ground-robot" {
        anyhow::bail!(
            "--drive-wander-dps: the ground robot's (--body ground-robot), not the servo's"
        );
    }
    if let Some(w) = args.drive_wander_dps
        && !(w.is_finite() && w >= 0.0)
    {
        anyhow::bail!("--drive-wander-dps: expected a finite value >= 0 (deg/s), found {w}");
    }
    let sized = body.sized();
    raig_core::budget::check(
        format!("raig simulate --body: {}", body.size_description()),
        sized.disk_estimate_bytes(false),
        raig_core::budget::Resource::Disk,
        args.allow_large,
        "shorten --duration, reduce --imus, or pass --allow-large",
    )?;
    ensure_parent(output)?;
    let sim = simulate_body(&body)?;
    let array_path = output.with_extension("array.toml");
    // The pair appears together: the old array file goes first, the new one last.
    raig_io::atomic::remove_companion(&array_path)
        .with_context(|| format!("cannot replace {}", array_path.display()))?;
    sim.write_csv(output)?;
    let text = format!(
        "# The simulated array of {}: {imus} IMUs, {} mountings ({profile} profile).\n{}",
        output.display(),
        args.mountings.as_deref().unwrap_or("identity"),
        toml::to_string(&sim.array_file())?
    );
    raig_io::write_atomic(&array_path, text.as_bytes())
        .with_context(|| format!("cannot write {}", array_path.display()))?;
    eprintln!(
        "wrote {} ({} frames of {imus} IMUs, 3 axes each) and {}",
        output.display(),
        sim.time_s.len(),
        array_path.display()
    );
    Ok(())
}
