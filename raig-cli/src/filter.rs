//! `raig filter`: calibrate, run a filter over a recording, write rate and heading as CSV.

use std::path::PathBuf;

use anyhow::Context;
use clap::{Args, ValueEnum};
use raig_core::attitude::Axis;
use raig_core::config::{AttitudeConfig, apply_overrides, from_toml_str};
use raig_core::{RateSampling, Seconds, Smoothing};

use super::columns::{ColumnArgs, ensure_output, ensure_parent, parse_seconds};

mod stream;

use raig_fuse::registry;
use raig_fuse::{FilterChoice, FuseFrames, fault_summary, fuse_observed, output_columns};
use stream::{full_scale_line, run_stream};

/// How logged values relate to the motion (sets the heading integration rule).
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum SamplingArg {
    /// Values are instantaneous rates: trapezoid rule.
    Instantaneous,
    /// Values are mean rates over the interval ending at their time stamp (integrating
    /// loggers such as the paper's): rectangle sums.
    IntervalMean,
}

/// Arguments of `raig filter`.
#[derive(Debug, Args)]
pub struct FilterArgs {
    #[command(flatten)]
    columns: ColumnArgs,
    /// The filter, by name (see --help for the list).
    #[arg(long, default_value = "mean", value_name = "NAME", long_help = filter_help(), conflicts_with = "config")]
    filter: String,
    /// Motion model of the hmm filter: zero-velocity, still-or-moving, uninformative, or
    /// learned:PATH (a file from `raig train-motion`).
    #[arg(long, value_name = "MODEL", conflicts_with = "config")]
    motion: Option<String>,
    /// A filter config file (TOML, `type = "mean"` and its keys), instead of --filter and
    /// --motion.
    #[arg(long, value_name = "FILTER.toml")]
    config: Option<PathBuf>,
    /// Override one config key, e.g. `--set rho=-0.01`, `--set q_bias=1e-8`,
    /// `--set noise.sigma_dps=0.05`, `--set gain=steady-state` (repeatable; see
    /// `raig config NAME` for the keys).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Length of the stationary segment at the start used to calibrate biases and noise
    /// (e.g. 30s, 1min). It must end before the platform first moves.
    #[arg(long, default_value = "30s", value_parser = parse_seconds, value_name = "DURATION")]
    calibration: Seconds,
    /// Fuse only the frames after the calibration segment (heading 0 where it ends), as an
    /// experiment's run does; default: every frame, the calibration segment included.
    #[arg(long)]
    after_calibration: bool,
    /// The gyros' full scale, deg/s: a reading within 1% of it is saturated and carries no
    /// information beyond "at least this fast". Default: the data's clipping level when the
    /// readings are obviously clipped (held at their extreme), else none.
    #[arg(long, value_name = "DPS")]
    full_scale: Option<f64>,
    /// How to integrate the heading (and the attitude). Default: the array file's `sampling`
    /// with --array, else instantaneous.
    #[arg(long, value_enum)]
    sampling: Option<SamplingArg>,
    /// An offline pass of the hmm filter over the whole log: `fixed-interval` (each frame's
    /// posterior given every frame), `lag:DURATION` (given the frames up to DURATION later,
    /// e.g. `lag:2s`) or `viterbi` (the most probable rate path; no rate_std_dps column).
    /// The biases are the forward pass's.
    #[arg(long, value_name = "MODE")]
    smooth: Option<Smoothing>,
    /// Log every step (the RAIG filter's window posterior, the estimate, the prefilter, the
    /// truth) to a rerun .rrd file; needs a raig built with `--features rerun`.
    #[arg(long, value_name = "OUT.rrd")]
    rerun: Option<PathBuf>,
    /// Stream: read frames one at a time in bounded memory (only the calibration segment is
    /// held) and write each estimate as soon as its frame is read. INPUT `-` reads stdin
    /// (and implies --stream); `-o -` writes stdout, flushed after every estimate. The full
    /// scale is --full-scale (a stream is not searched for clipping ahead of time) and the
    /// nominal period the calibration segment's median spacing; --smooth and --rerun need the
    /// whole log.
    #[arg(long)]
    stream: bool,
    /// With --array and several --axes: a filter config file for one body axis,
    /// `AXIS=FILTER.toml` (repeatable); the other axes run --filter/--config.
    #[arg(
        long = "axis-config",
        value_name = "AXIS=FILTER.toml",
        requires = "array"
    )]
    axis_config: Vec<String>,
    /// With --array (its accelerometers) and --axes xyz: an attitude filter on the fused body
    /// rates and the array's specific force, by name (see --help); its estimate replaces the
    /// integrated attitude, followed by its residual biases and rests.
    #[arg(long, value_name = "NAME", long_help = attitude_help(), requires = "array")]
    attitude: Option<String>,
    /// An attitude filter config file (TOML, `type = "6d"` and its keys; `raig config 6d`
    /// prints them), instead of --attitude NAME.
    #[arg(
        long = "attitude-config",
        value_name = "ATTITUDE.toml",
        requires = "array",
        conflicts_with = "attitude"
    )]
    attitude_config: Option<PathBuf>,
    /// Override one attitude filter key, e.g. `--attitude-set tau_acc_s=2` (repeatable).
    #[arg(long = "attitude-set", value_name = "KEY=VALUE")]
    attitude_set: Vec<String>,
    /// Output CSV: t_s, rate_dps, heading_deg, and rate_std_dps where the filter has one.
    /// With several --axes: t_s, then per axis rate_{a}_dps, rate_std_{a}_dps and angle_{a}_deg
    /// (its rate integrated alone), and with xyz the attitude q_w, q_x, q_y, q_z (Hamilton,
    /// body to world, identity at the first fused frame) and roll_deg, pitch_deg, yaw_deg
    /// (Z-Y-X); with --attitude the attitude filter's (body to earth, z up, heading 0 at the
    /// start) and bias_x_dps, bias_y_dps, bias_z_dps, rest.
    #[arg(short, long, value_name = "OUT.csv")]
    output: PathBuf,
}

impl FilterArgs {
    /// The frames to fuse (--after-calibration).
    fn frames(&self) -> FuseFrames {
        if self.after_calibration {
            FuseFrames::AfterCalibration
        } else {
            FuseFrames::All
        }
    }
}

fn filter_help() -> String {
    registry::help_text()
}

fn attitude_help() -> String {
    registry::attitude_help_text()
}

/// The attitude filter config the flags ask for (--attitude NAME or --attitude-config FILE,
/// then --attitude-set), or `None`.
fn attitude_choice(args: &FilterArgs) -> anyhow::Result<Option<Box<dyn AttitudeConfig>>> {
    let config: Box<dyn AttitudeConfig> = match (&args.attitude, &args.attitude_config) {
        (Some(name), _) => registry::attitude_config(name).map_err(anyhow::Error::msg)?,
        (None, Some(path)) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("cannot read {}", path.display()))?;
            if !is_dash(&args.output) {
                ensure_output(path, &args.output)?;
            }
            from_toml_str(&text, &path.display().to_string())?
        }
        (None, None) => {
            if !args.attitude_set.is_empty() {
                anyhow::bail!("--attitude-set: needs --attitude NAME or --attitude-config FILE");
            }
            return Ok(None);
        }
    };
    Ok(Some(apply_overrides(&config, &args.attitude_set)?))
}

pub fn run(args: &FilterArgs) -> anyhow::Result<()> {
    let text = match &args.config {
        Some(path) => Some((
            std::fs::read_to_string(path)
                .with_context(|| format!("cannot read {}", path.display()))?,
            path.display().to_string(),
        )),
        None => None,
    };
    let choice = FilterChoice {
        name: &args.filter,
        motion: args.motion.as_deref(),
        toml: text.as_ref().map(|(t, o)| (t.as_str(), o.as_str())),
        overrides: &args.set,
    };
    let config = choice.config()?;
    let attitude = attitude_choice(args)?;
    if attitude.is_some() {
        let all = args
            .columns
            .axes
            .as_ref()
            .is_some_and(|a| Axis::ALL.iter().all(|x| a.0.contains(x)));
        if !all {
            anyhow::bail!("--attitude: needs the three body axes (--axes xyz)");
        }
    }
    let sampling = match args.sampling {
        Some(SamplingArg::Instantaneous) => RateSampling::Instantaneous,
        Some(SamplingArg::IntervalMean) => RateSampling::IntervalMean,
        None => match &args.columns.array {
            Some(path) => raig_io::array::ArrayDescription::load(path)?
                .sampling
                .unwrap_or_default(),
            None => RateSampling::default(),
        },
    };
    if (args.stream || is_dash(&args.columns.input)) && super::columns::is_bag(&args.columns.input)
    {
        anyhow::bail!(
            "--stream: reads CSV frame by frame; a bag ({}) is read whole (drop --stream)",
            args.columns.input.display()
        );
    }
    if args.stream || is_dash(&args.columns.input) {
        if let Some(path) = &args.config
            && !is_dash(&args.output)
        {
            ensure_output(path, &args.output)?;
        }
        return run_stream(args, config.as_ref(), attitude.as_deref(), sampling);
    }
    if is_dash(&args.output) {
        anyhow::bail!("-o -: stdout is written by --stream (add it)");
    }
    ensure_output(&args.columns.input, &args.output)?;
    if let Some(path) = &args.config {
        ensure_output(path, &args.output)?;
    }

    if args.columns.axes.as_ref().is_some_and(|a| a.0.len() > 1) {
        return run_axes(args, config.as_ref(), attitude.as_deref(), sampling);
    }
    if !args.axis_config.is_empty() {
        anyhow::bail!("--axis-config: needs several --axes (one axis runs --filter/--config)");
    }
    if super::columns::is_bag(&args.output) {
        anyhow::bail!(
            "-o {}: a sensor_msgs/msg/Imu carries the three body axes; fuse them with --array A.toml --axes xyz",
            args.output.display()
        );
    }
    let (recording, _) = args.columns.read()?;
    let rerun_log = match &args.rerun {
        Some(path) => {
            ensure_parent(path)?;
            Some(crate::inspect::RerunLog::create(path).map_err(anyhow::Error::msg)?)
        }
        None => None,
    };
    let mut log_error = None;
    let fused = fuse_observed(
        config.as_ref(),
        &recording,
        args.calibration,
        sampling,
        args.full_scale,
        args.frames(),
        args.smooth,
        |k, frame, estimate, filter| {
            if let Some(log) = &rerun_log
                && log_error.is_none()
                && let Err(e) = log.log_step(k, frame, estimate, filter.posterior_view())
            {
                log_error = Some(e);
            }
        },
    )
    .with_context(|| args.columns.input.display().to_string())?;
    for warning in &fused.calibration.warnings {
        eprintln!("warning: {}: {warning}", args.columns.input.display());
    }
    if let Some(f) = fused.full_scale_dps {
        let how = if args.full_scale.is_some() {
            "--full-scale"
        } else {
            "detected: the readings are held at their extreme"
        };
        eprintln!("{}", full_scale_line("", f, how, &fused.output.diagnostics));
    }
    for line in fault_summary(&fused.output.diagnostics, recording.gyro_names()) {
        eprintln!("faults: {line}");
    }
    if let Some(line) = raig_fuse::kalman_algorithm_line(&fused.output.diagnostics) {
        eprintln!("kalman: {line}");
    }
    if let Some(e) = log_error {
        anyhow::bail!(e);
    }
    if let (Some(log), Some(path)) = (rerun_log, &args.rerun) {
        log.finish().map_err(anyhow::Error::msg)?;
        eprintln!("wrote {}", path.display());
    }

    let (names, columns) = output_columns(&fused.output);
    raig_io::write_columns_csv(&args.output, &names, &columns)?;
    let against_truth = raig_fuse::final_heading_error(&recording, &fused.output)
        .map(|(truth, error)| format!(" (truth {truth:.4} deg, error {error:+.4} deg)"))
        .unwrap_or_default();
    eprintln!(
        "{}: {} frames of {} gyros through `{}` (calibration {} s, {} frames); final heading {:.4} deg{against_truth} -> {}",
        args.columns.input.display(),
        recording.len(),
        recording.n_gyros(),
        fused.filter_name,
        fused.calibration.period_s,
        fused.calibration.frames,
        fused.output.heading_deg.last().copied().unwrap_or(0.0),
        args.output.display()
    );
    Ok(())
}

fn is_dash(path: &std::path::Path) -> bool {
    path.as_os_str() == "-"
}

/// The `--axis-config AXIS=FILTER.toml` configs, each checked and parsed.
fn axis_configs(
    args: &FilterArgs,
) -> anyhow::Result<Vec<(Axis, Box<dyn raig_core::FilterConfig>)>> {
    let mut per_axis: Vec<(Axis, Box<dyn raig_core::FilterConfig>)> = Vec::new();
    for item in &args.axis_config {
        let (axis, path) = item
            .split_once('=')
            .and_then(|(a, p)| Some((Axis::parse(a)?, PathBuf::from(p))))
            .ok_or_else(|| {
                anyhow::anyhow!(
                    "--axis-config `{item}`: expected AXIS=FILTER.toml, e.g. z=hmm.toml"
                )
            })?;
        if per_axis.iter().any(|(a, _)| *a == axis) {
            anyhow::bail!("--axis-config: axis {axis} is given twice");
        }
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("cannot read {}", path.display()))?;
        let origin = path.display().to_string();
        let choice = FilterChoice {
            name: &args.filter,
            motion: None,
            toml: Some((&text, &origin)),
            overrides: &args.set,
        };
        if !is_dash(&args.output) {
            ensure_output(&path, &args.output)?;
        }
        per_axis.push((axis, choice.config()?));
    }
    Ok(per_axis)
}

/// `raig filter --array A --axes xyz`: one filter per body axis, the attitude from the three.
fn run_axes(
    args: &FilterArgs,
    config: &dyn raig_core::FilterConfig,
    attitude: Option<&dyn AttitudeConfig>,
    sampling: RateSampling,
) -> anyhow::Result<()> {
    if args.rerun.is_some() {
        anyhow::bail!("--rerun: logs one filter; use one axis (--axes z) with it");
    }
    let per_axis = axis_configs(args)?;
    // With an attitude filter, the accelerometers are read in the same pass as the gyros.
    let (axes, force) = match attitude {
        Some(_) => {
            if args.columns.array.is_none() {
                anyhow::bail!("--attitude: needs --array");
            }
            let (axes, _, force) = args
                .columns
                .read_axes_with_force()
                .with_context(|| format!("--attitude: {}", args.columns.input.display()))?;
            (axes, Some(force))
        }
        None => (args.columns.read_axes()?.0, None),
    };
    if let Some((axis, _)) = per_axis
        .iter()
        .find(|(a, _)| !axes.iter().any(|(b, _)| a == b))
    {
        anyhow::bail!("--axis-config: axis {axis} is not among --axes");
    }
    let input = args.columns.input.display().to_string();
    let mut outputs = Vec::with_capacity(axes.len());
    let mut full_scale_dps = [None; 3];
    let mut calibration = None;
    for (axis, recording) in &axes {
        let config = per_axis
            .iter()
            .find(|(a, _)| a == axis)
            .map_or(config, |(_, c)| c.as_ref());
        let fused = fuse_observed(
            config,
            recording,
            args.calibration,
            sampling,
            args.full_scale,
            args.frames(),
            args.smooth,
            |_, _, _, _| {},
        )
        .with_context(|| format!("{input}, body axis {axis}"))?;
        for warning in &fused.calibration.warnings {
            eprintln!("warning: {input}: body {axis}: {warning}");
        }
        for line in fault_summary(&fused.output.diagnostics, recording.gyro_names()) {
            eprintln!("faults: body {axis}: {line}");
        }
        eprintln!(
            "body {axis}: {} gyros through `{}`, final angle {:.4} deg",
            recording.n_gyros(),
            fused.filter_name,
            fused.output.heading_deg.last().copied().unwrap_or(0.0)
        );
        calibration.get_or_insert((
            fused.calibration.frames,
            fused.calibration.initial.sample_period_s,
        ));
        full_scale_dps[axis.index()] = fused.full_scale_dps;
        outputs.push((*axis, fused.output));
    }
    let attitude_run = match (attitude, calibration, force) {
        (Some(attitude), Some((frames, period_s)), Some(force)) => Some(run_attitude_filter(
            args,
            attitude,
            &outputs,
            &force,
            (frames, period_s),
            sampling,
            full_scale_dps,
        )?),
        _ => None,
    };
    if super::columns::is_bag(&args.output) {
        let start_stamp_ns = axes[0]
            .1
            .metadata()
            .extra
            .get("start_stamp_ns")
            .and_then(|s| s.parse().ok())
            .unwrap_or(0);
        return write_fused_bag(args, &outputs, attitude_run.as_ref(), start_stamp_ns);
    }
    let estimates = attitude_run.map(|(e, _)| e);
    let table = raig_fuse::axes_columns(&outputs, sampling, estimates.as_deref())?;
    let names: Vec<&str> = table.iter().map(|(n, _)| n.as_str()).collect();
    let columns: Vec<&[f64]> = table.iter().map(|(_, c)| c.as_slice()).collect();
    raig_io::write_columns_csv(&args.output, &names, &columns)?;
    eprintln!(
        "{input}: {} frames, body axes {} -> {}",
        axes[0].1.len(),
        axes.iter().map(|(a, _)| a.name()).collect::<String>(),
        args.output.display()
    );
    Ok(())
}

/// The attitude filter over the fused body rates of `outputs` (x, y, z) and the array's
/// specific force `force` (read from the input with the gyros), started on the calibration
/// segment's mean force (`calibration`: its frames, and the sample period), for gyros of full
/// scale `full_scale_dps` on body x, y and z.
fn run_attitude_filter(
    args: &FilterArgs,
    attitude: &dyn AttitudeConfig,
    outputs: &[(Axis, raig_filters::FilterOutput)],
    force: &raig_io::SpecificForce,
    (calibration_frames, sample_period_s): (usize, f64),
    sampling: RateSampling,
    full_scale_dps: [Option<f64>; 3],
) -> anyhow::Result<(Vec<raig_core::AttitudeEstimate>, Vec<[f64; 3]>)> {
    let rate = |axis: Axis| {
        outputs
            .iter()
            .find(|(a, _)| *a == axis)
            .map(|(_, o)| o.rate_dps.as_slice())
            .unwrap_or(&[])
    };
    let time_s = &outputs[0].1.time_s;
    let (name, estimates) = raig_fuse::run_attitude(
        attitude,
        time_s,
        [rate(Axis::X), rate(Axis::Y), rate(Axis::Z)],
        force,
        calibration_frames,
        sample_period_s,
        sampling,
        full_scale_dps,
    )
    .with_context(|| args.columns.input.display().to_string())?;
    let counts = raig_fuse::AttitudeCounts::of(&estimates);
    eprintln!("{}", attitude_line(&name, &force.imus, &counts));
    // The force of the fused frames (the last ones, when --after-calibration dropped some).
    let skip = force.mean_mps2.len().saturating_sub(estimates.len());
    Ok((estimates, force.mean_mps2[skip..].to_vec()))
}

/// The stderr line on an attitude filter's run (whole-file and streamed alike).
fn attitude_line(name: &str, imus: &[String], counts: &raig_fuse::AttitudeCounts) -> String {
    let raig_fuse::AttitudeCounts {
        frames,
        accel_used,
        rest,
        recovering,
    } = counts;
    let recovery = if *recovering > 0 {
        format!(
            "; re-acquiring the tilt from gravity after rates at full scale at {recovering} frames"
        )
    } else {
        String::new()
    };
    format!(
        "attitude `{name}`: the mean specific force of {} accelerometers ({}; no lever-arm terms), used at {accel_used} of {frames} frames, at rest at {rest}{recovery}",
        imus.len(),
        imus.join(", "),
    )
}

/// `-o fused.mcap`: the fused estimate as `sensor_msgs/msg/Imu` on [`raig_fuse::bag::FUSED_TOPIC`].
fn write_fused_bag(
    args: &FilterArgs,
    outputs: &[(Axis, raig_filters::FilterOutput)],
    attitude: Option<&(Vec<raig_core::AttitudeEstimate>, Vec<[f64; 3]>)>,
    start_stamp_ns: i64,
) -> anyhow::Result<()> {
    use raig_fuse::bag::{FUSED_TOPIC, for_each_fused_message};
    let frames = outputs.first().map_or(0, |(_, o)| o.time_s.len());
    raig_io::bag::write_imu_bag(
        &args.output,
        &[FUSED_TOPIC],
        raig_io::bag::BagCompression::default(),
        |writer| {
            for_each_fused_message(
                outputs,
                attitude.map(|(e, _)| e.as_slice()),
                attitude.map(|(_, f)| f.as_slice()),
                start_stamp_ns,
                |m| writer.write(0, m).map_err(anyhow::Error::from),
            )
            .map_err(|e: anyhow::Error| raig_io::bag::BagError::Write {
                path: args.output.display().to_string(),
                what: format!("{e:#}"),
            })
        },
    )?;
    eprintln!(
        "{}: {frames} frames, sensor_msgs/msg/Imu on {FUSED_TOPIC} (frame id {}{}) -> {}",
        args.columns.input.display(),
        raig_fuse::bag::FUSED_FRAME_ID,
        if attitude.is_some() {
            ", with orientation and specific force"
        } else {
            "; no orientation: orientation_covariance[0] = -1"
        },
        args.output.display()
    );
    Ok(())
}

/// Arguments of `raig config`.
#[derive(Debug, Args)]
pub struct ConfigArgs {
    /// The filter, by name (as for `raig filter --filter`).
    #[arg(default_value = "mean", value_name = "NAME", long_help = filter_help())]
    filter: String,
    /// Override keys as for `raig filter --set`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
}

/// Print a filter's full config, with every default, as TOML (a starting point for
/// `--config` files and experiment files).
pub fn run_config(args: &ConfigArgs) -> anyhow::Result<()> {
    if let Ok(attitude) = registry::attitude_config(&args.filter) {
        let attitude = apply_overrides(&attitude, &args.set)?;
        print!("{}", raig_core::config::to_toml_string(&attitude)?);
        return Ok(());
    }
    let config = registry::filter_config(&args.filter).map_err(anyhow::Error::msg)?;
    let config = apply_overrides(&config, &args.set)?;
    print!("{}", raig_core::config::to_toml_string(&config)?);
    Ok(())
}
