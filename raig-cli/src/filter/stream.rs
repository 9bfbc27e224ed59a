//! `raig filter --stream`: frames read and fused as they arrive (a file, a pipe or stdin),
//! every row written and flushed as it is made, interrupts and gaps reported.

use std::path::{Path, PathBuf};

use anyhow::Context;
use raig_core::RateSampling;
use raig_core::attitude::Axis;
use raig_fuse::fault_summary;
use raig_io::Prefetched;
use raig_io::array::BodyAxisFrames;

use super::{FilterArgs, axis_configs, is_dash};
use crate::columns::{ensure_output, ensure_parent};
use crate::interrupt;

/// `raig filter --stream`: frames one at a time, each estimate written as it is made.
pub(super) fn run_stream(
    args: &FilterArgs,
    config: &dyn raig_core::FilterConfig,
    attitude: Option<&dyn raig_core::config::AttitudeConfig>,
    sampling: RateSampling,
) -> anyhow::Result<()> {
    if args.smooth.is_some() || config.smoothing().is_some() {
        anyhow::bail!(
            "--stream: an offline pass (--smooth) needs the whole log; run without --stream"
        );
    }
    if args.rerun.is_some() {
        anyhow::bail!("--stream: --rerun logs the in-memory run; run without --stream");
    }
    let input = &args.columns.input;
    let origin = if is_dash(input) {
        "<stdin>".to_string()
    } else {
        input.display().to_string()
    };
    if !is_dash(input) && !is_dash(&args.output) {
        ensure_output(input, &args.output)?;
    } else if !is_dash(&args.output) {
        ensure_parent(&args.output)?;
    }
    // CsvFrames buffers its input; a file is read ahead on its own thread (`Prefetched`,
    // `BodyAxisFrames::read_ahead`), stdin frame by frame, so that each estimate follows its
    // frame at once.
    let prefetch = !is_dash(input);
    let body_axes = |reader: StreamInput, array_path: &PathBuf, axes: &[Axis], force: bool| {
        open_body_axes(reader, array_path, axes, &origin, prefetch, force)
    };
    let reader: StreamInput = if is_dash(input) {
        Box::new(std::io::stdin())
    } else {
        raig_io::open_input(input)
            .with_context(|| format!("cannot read {origin}"))?
            .reader
    };
    let frames = args.frames();
    let mut out = StreamOutput::open(&args.output, input)?;
    // From here a SIGINT or SIGTERM stops the run after the row being written, and what was
    // written is put in place (a second signal stops at once).
    interrupt::finish_gracefully();
    if let (Some(array_path), Some(axes)) = (&args.columns.array, &args.columns.axes)
        && axes.0.len() > 1
    {
        let source = body_axes(reader, array_path, &axes.0, attitude.is_some())?;
        return stream_axes(
            args, config, attitude, sampling, source, &axes.0, &origin, out,
        );
    }
    let run = |source: &mut dyn raig_fuse::FrameSource, out: &mut StreamOutput| {
        raig_fuse::fuse_stream(
            config,
            source,
            args.calibration,
            sampling,
            args.full_scale,
            frames,
            |t, e, h| out.write(t, e, h),
        )
    };
    let streamed = match &args.columns.array {
        Some(array_path) => {
            let axis = args.columns.axes.as_ref().map_or(Axis::Z, |a| a.0[0]);
            run(
                &mut body_axes(reader, array_path, &[axis], false)?,
                &mut out,
            )
        }
        None => {
            let source = raig_io::CsvFrames::new(reader, &origin, &args.columns.selection(), None)?;
            if prefetch {
                run(&mut Prefetched::new(source), &mut out)
            } else {
                let mut source = source;
                run(&mut source, &mut out)
            }
        }
    };
    let streamed = match streamed {
        Err(e) if is_interrupted(&e) => return out.finish_interrupted(&args.output),
        other => other.with_context(|| origin.clone())?,
    };
    out.finish()?;
    report_streamed(&origin, "", &streamed);
    eprintln!(
        "{origin}: {} frames read, {} fused through `{}` (calibration {} s, {} frames); final heading {:.4} deg -> {}",
        streamed.frames_read,
        streamed.frames_fused,
        streamed.filter_name,
        streamed.calibration.period_s,
        streamed.calibration.frames,
        streamed.final_heading_deg,
        output_name(&args.output)
    );
    Ok(())
}

/// The body axes `axes` of the array `array_path`, streamed from `reader` (named `origin`),
/// with the accelerometers when `force`, read ahead on a thread of their own when `prefetch`.
fn open_body_axes(
    reader: StreamInput,
    array_path: &Path,
    axes: &[Axis],
    origin: &str,
    prefetch: bool,
    force: bool,
) -> anyhow::Result<BodyAxisFrames<StreamInput>> {
    let description = raig_io::ArrayDescription::load(array_path)?;
    let array = array_path.display().to_string();
    let source = if force {
        description
            .stream_body_axes_with_force(reader, origin, axes, &array)
            .context("--attitude")?
    } else {
        description.stream_body_axes(reader, origin, axes, &array)?
    };
    Ok(if prefetch {
        source.read_ahead()
    } else {
        source
    })
}

/// `raig filter --stream` on several body axes of an array: each axis its filter (its
/// `--axis-config`, else `config`), one row a frame with every axis (and with `attitude`,
/// the attitude filter's estimate on the frame's specific force).
#[allow(clippy::too_many_arguments)]
fn stream_axes(
    args: &FilterArgs,
    config: &dyn raig_core::FilterConfig,
    attitude: Option<&dyn raig_core::config::AttitudeConfig>,
    sampling: RateSampling,
    mut source: BodyAxisFrames<StreamInput>,
    axes: &[Axis],
    origin: &str,
    mut out: StreamOutput,
) -> anyhow::Result<()> {
    let frames = args.frames();
    let per_axis = axis_configs(args)?;
    let configs: Vec<&dyn raig_core::FilterConfig> = axes
        .iter()
        .map(|axis| {
            per_axis
                .iter()
                .find(|(a, _)| a == axis)
                .map_or(config, |(_, c)| c.as_ref())
        })
        .collect();
    let streamed = raig_fuse::fuse_stream_axes(
        &configs,
        &mut source,
        args.calibration,
        sampling,
        args.full_scale,
        frames,
        attitude,
        |names, row| out.write_row(names, row),
    );
    let streamed = match streamed {
        Err(e) if is_interrupted(&e) => return out.finish_interrupted(&args.output),
        other => other.with_context(|| origin.to_string())?,
    };
    out.finish()?;
    let (streamed, attitude) = streamed;
    for (axis, s) in axes.iter().zip(&streamed) {
        report_streamed(origin, &format!("body {axis}: "), s);
    }
    if let Some(a) = attitude {
        eprintln!("{}", super::attitude_line(&a.name, &a.imus, &a.counts));
    }
    eprintln!(
        "{origin}: {} frames read, {} fused, body axes {} -> {}",
        streamed[0].frames_read,
        streamed[0].frames_fused,
        axes.iter().map(|a| a.name()).collect::<String>(),
        output_name(&args.output)
    );
    Ok(())
}

/// What `raig filter --stream` reads: stdin or a file.
type StreamInput = Box<dyn std::io::Read + Send>;

pub(super) fn output_name(path: &Path) -> String {
    if is_dash(path) {
        "stdout".to_string()
    } else {
        path.display().to_string()
    }
}

/// The stderr line on the full scale `f` (found `how`), with the saturation margin the filter
/// used (its `faults.saturation_margin` diagnostic; absent when fault handling is off: the
/// readings are then used as they are, saturated ones only counted).
pub(super) fn full_scale_line(
    axis: &str,
    f: f64,
    how: &str,
    diagnostics: &raig_core::FilterDiagnostics,
) -> String {
    match diagnostics.get("faults.saturation_margin") {
        Some(m) => format!(
            "{axis}full scale {f} deg/s ({how}): readings within {}% of it are treated as saturated",
            100.0 * m
        ),
        None => format!(
            "{axis}full scale {f} deg/s ({how}): fault handling is off, saturated readings are used as they are"
        ),
    }
}

/// What a streamed run (one axis's, named by `axis`) says on stderr: calibration warnings,
/// gaps, the full scale, faults.
pub(super) fn report_streamed(origin: &str, axis: &str, streamed: &raig_fuse::Streamed) {
    for warning in &streamed.calibration.warnings {
        eprintln!("warning: {origin}: {axis}{warning}");
    }
    if axis.is_empty() || axis.starts_with("body x") || !axis.starts_with("body") {
        for gap in &streamed.gaps.0 {
            eprintln!(
                "warning: {origin}, line {}: time jumps from {} s to {} s",
                gap.line, gap.from_s, gap.to_s
            );
        }
        if streamed.gaps.1 > streamed.gaps.0.len() {
            eprintln!(
                "warning: {origin}: {} more gaps in time",
                streamed.gaps.1 - streamed.gaps.0.len()
            );
        }
    }
    match streamed.full_scale_dps {
        Some(f) => eprintln!(
            "{}",
            full_scale_line(axis, f, "--full-scale", &streamed.diagnostics)
        ),
        None => eprintln!(
            "note: {axis}--stream does not search the data for clipping; give --full-scale DPS if the gyros saturate"
        ),
    }
    for line in fault_summary(&streamed.diagnostics, &streamed.gyro_names) {
        eprintln!("faults: {axis}{line}");
    }
}

/// The output of a streamed run: stdout, flushed every row, or a file (a regular one written
/// beside its target and renamed into place at the end or on SIGINT/SIGTERM; a device or FIFO
/// written directly), flushed every row when the input is live (stdin, a FIFO) and at least
/// every [`FLUSH_EVERY`] otherwise. The header waits for the first estimate, which says
/// whether the filter gives `rate_std_dps`.
enum StreamOutput {
    Pending {
        path: PathBuf,
        live: bool,
    },
    Stdout(raig_io::ColumnsWriter<std::io::StdoutLock<'static>>),
    File {
        writer: raig_io::ColumnsWriter<std::io::BufWriter<raig_io::AtomicFile>>,
        last_flush: std::time::Instant,
        rows: u64,
    },
}

/// How long a streamed file output may hold estimates unwritten when its input is not live.
const FLUSH_EVERY: std::time::Duration = std::time::Duration::from_millis(5);

/// Whether `input` is read live (stdin, a FIFO, a device): its frames come as they are made,
/// so each estimate is flushed as it is made.
fn is_live(input: &Path) -> bool {
    is_dash(input) || std::fs::metadata(input).is_ok_and(|m| !m.is_file())
}

/// The error a streamed run's writer returns once a SIGINT or SIGTERM asked it to stop.
fn interrupted() -> raig_fuse::StreamError {
    raig_fuse::StreamError::Write(std::io::Error::new(
        std::io::ErrorKind::Interrupted,
        "interrupted by a signal",
    ))
}

fn is_interrupted(error: &raig_fuse::StreamError) -> bool {
    matches!(error, raig_fuse::StreamError::Write(e) if e.kind() == std::io::ErrorKind::Interrupted)
}

impl StreamOutput {
    fn open(path: &Path, input: &Path) -> anyhow::Result<Self> {
        Ok(StreamOutput::Pending {
            path: path.to_path_buf(),
            live: is_live(input),
        })
    }

    /// Write one row; the first row's `names` make the header (later rows' are not read).
    /// After a SIGINT or SIGTERM ([`super::interrupt`]) the row is written and the run told
    /// to stop.
    fn write_row<S: AsRef<str>>(
        &mut self,
        names: &[S],
        row: &[f64],
    ) -> Result<(), raig_fuse::StreamError> {
        use raig_fuse::StreamError;
        if let StreamOutput::Pending { path, live } = self {
            let names: Vec<&str> = names.iter().map(AsRef::as_ref).collect();
            let names = names.as_slice();
            *self = if is_dash(path) {
                StreamOutput::Stdout(
                    raig_io::ColumnsWriter::new(std::io::stdout().lock(), names)
                        .map_err(StreamError::Write)?
                        .flush_each_row(true),
                )
            } else {
                let file = raig_io::AtomicFile::create(path).map_err(StreamError::Write)?;
                StreamOutput::File {
                    writer: raig_io::ColumnsWriter::new(
                        std::io::BufWriter::with_capacity(1 << 20, file),
                        names,
                    )
                    .map_err(StreamError::Write)?
                    .flush_each_row(*live),
                    last_flush: std::time::Instant::now(),
                    rows: 0,
                }
            };
        }
        match self {
            StreamOutput::Stdout(w) => w.write_row(row),
            StreamOutput::File {
                writer,
                last_flush,
                rows,
            } => {
                *rows += 1;
                writer.write_row(row).and_then(|()| {
                    if last_flush.elapsed() >= FLUSH_EVERY {
                        *last_flush = std::time::Instant::now();
                        writer.flush()
                    } else {
                        Ok(())
                    }
                })
            }
            StreamOutput::Pending { .. } => Ok(()),
        }
        .map_err(StreamError::Write)?;
        if interrupt::requested() {
            return Err(interrupted());
        }
        Ok(())
    }

    /// Write one estimate of a one-axis run (`raig filter`'s columns).
    fn write(
        &mut self,
        time_s: f64,
        estimate: &raig_core::RateEstimate,
        heading_deg: f64,
    ) -> Result<(), raig_fuse::StreamError> {
        let row = [
            time_s,
            estimate.rate_dps,
            heading_deg,
            estimate.rate_std_dps.unwrap_or(0.0),
        ];
        let columns = 3 + usize::from(estimate.rate_std_dps.is_some());
        if let StreamOutput::Pending { .. } = self {
            let names = raig_fuse::output_column_names(estimate.rate_std_dps.is_some());
            return self.write_row(&names, &row[..columns]);
        }
        // The header is written: no names needed (no allocation per frame).
        self.write_row::<&str>(&[], &row[..columns])
    }

    fn finish(self) -> anyhow::Result<()> {
        match self {
            StreamOutput::Pending { .. } => anyhow::bail!("no frame was fused: nothing to write"),
            StreamOutput::Stdout(mut w) => Ok(w.flush()?),
            StreamOutput::File { writer, .. } => {
                let file = writer
                    .into_inner()
                    .into_inner()
                    .map_err(|e| e.into_error())?;
                Ok(file.commit()?)
            }
        }
    }

    /// Finish the output of a run stopped by a signal: what was written (whole lines) is put in
    /// place, said on stderr, and the run exits with 128 + the signal's number.
    fn finish_interrupted(self, output: &Path) -> anyhow::Result<()> {
        let rows = match &self {
            StreamOutput::File { rows, .. } => Some(*rows),
            _ => None,
        };
        let name = output_name(output);
        if matches!(self, StreamOutput::Pending { .. }) {
            eprintln!("raig: interrupted before the first estimate; {name} was not written");
        } else {
            self.finish()?;
            match rows {
                Some(rows) => eprintln!(
                    "raig: interrupted; the {rows} estimates made so far are in {name} (whole lines)"
                ),
                None => eprintln!("raig: interrupted; the estimates made so far are on {name}"),
            }
        }
        std::process::exit(interrupt::exit_code());
    }
}
