//! The column flags shared by every subcommand that reads a recording.

use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::Args;
use raig_core::Recording;
use raig_core::attitude::Axis;
use raig_io::{ArrayDescription, ColumnSelection, ReadReport};

/// Which columns of the input CSV to use.
#[derive(Debug, Args, Clone)]
pub struct ColumnArgs {
    /// Input recording: CSV with a header row, .npy with its .npy.json sidecar, or a ROS 2
    /// bag (.mcap, read through --array, whose IMUs name their sensor_msgs/msg/Imu topics).
    pub input: PathBuf,
    /// Name of the time column (seconds).
    #[arg(long, default_value = "t_s", value_name = "COL")]
    pub time: String,
    /// Gyro columns by name or glob, e.g. 'imu*_gz' (repeat or separate with commas).
    /// Default: every column except time and truth (any column named `truth_*`).
    #[arg(long, value_name = "PATTERN", value_delimiter = ',')]
    pub gyros: Vec<String>,
    /// Factor that turns the file's gyro readings into deg/s: 0.06097561 for 16.4 counts per
    /// deg/s, 57.29578 for rad/s. Also applied to --truth-rate.
    #[arg(long, default_value_t = 1.0, value_name = "K")]
    pub scale: f64,
    /// Ground-truth rate column (file units, scaled by --scale into deg/s). Default:
    /// `truth_rate_dps` when the file has it (as `raig simulate` writes).
    #[arg(long, value_name = "COL")]
    pub truth_rate: Option<String>,
    /// Ground-truth heading column, deg. Default: `truth_heading_deg` when the file has it.
    #[arg(long, value_name = "COL")]
    pub truth_heading: Option<String>,
    /// Input columns by name or glob, e.g. 'motors_on,cmd_*' (repeat or separate with
    /// commas): signals other than gyros and truth (a motors-on flag, a commanded velocity, a
    /// wheel-odometry rate), read as plain numbers and handed to the models every step by
    /// name (`input = "motors_on"` in a model's config). Never gyros.
    #[arg(long, value_name = "PATTERN", value_delimiter = ',')]
    pub inputs: Vec<String>,
    /// An array file (TOML: per IMU its gyro columns, scale and mounting; see
    /// `arrays/*.toml`) instead of --gyros/--scale/--truth-*: the gyros are the IMUs' readings
    /// rotated into the body frame.
    #[arg(long, value_name = "ARRAY.toml", conflicts_with_all = ["gyros", "scale", "truth_rate", "truth_heading", "time"])]
    pub array: Option<PathBuf>,
    /// The body axes to read through --array: `z` (default), or `xyz` for `raig filter`'s
    /// three axes and attitude.
    #[arg(long, value_name = "AXES", requires = "array", value_parser = parse_axes)]
    pub axes: Option<AxisList>,
}

/// The body axes of `--axes`, in the order given.
#[derive(Debug, Clone, PartialEq)]
pub struct AxisList(pub Vec<Axis>);

fn parse_axes(text: &str) -> Result<AxisList, String> {
    Axis::parse_list(text).map(AxisList)
}

impl ColumnArgs {
    pub fn selection(&self) -> ColumnSelection {
        ColumnSelection {
            time: self.time.clone(),
            gyros: self.gyros.clone(),
            scale: self.scale,
            truth_rate: self.truth_rate.clone(),
            truth_heading: self.truth_heading.clone(),
            inputs: self.inputs.clone(),
        }
    }

    /// Read the recording, printing any gaps in time to stderr (they stay in the data). With
    /// --array, the one body axis --axes names.
    pub fn read(&self) -> anyhow::Result<(Recording, ReadReport)> {
        if self.array.is_none() {
            if is_bag(&self.input) {
                anyhow::bail!(
                    "{}: a ROS 2 bag is read through an array file whose IMUs name their topics (--array A.toml, topic = \"/imu0/data_raw\" in each [[imu]])",
                    self.input.display()
                );
            }
            let (recording, report) = raig_io::read_recording(&self.input, &self.selection())?;
            report_gaps(&self.input, &report);
            return Ok((recording, report));
        }
        let (mut axes, report) = self.read_axes()?;
        if axes.len() != 1 {
            anyhow::bail!(
                "--axes: this command reads one body axis (e.g. --axes z); `raig filter` takes several"
            );
        }
        Ok((axes.remove(0).1, report))
    }

    /// The columns of an array file's body `axes` in `input`, as --array and --axes give.
    pub fn for_array(input: PathBuf, array: PathBuf, axes: Vec<Axis>) -> ColumnArgs {
        ColumnArgs {
            input,
            time: raig_io::csv_io::DEFAULT_TIME_COLUMN.into(),
            gyros: Vec::new(),
            scale: 1.0,
            truth_rate: None,
            truth_heading: None,
            inputs: Vec::new(),
            array: Some(array),
            axes: Some(AxisList(axes)),
        }
    }

    /// The body axes --axes names (z by default), each its own recording; without --array,
    /// the columns' recording as axis z.
    pub fn read_axes(&self) -> anyhow::Result<(Vec<(Axis, Recording)>, ReadReport)> {
        let (axes, report, _) = self.read_axes_and_force(false)?;
        Ok((axes, report))
    }

    /// [`ColumnArgs::read_axes`] and the array's specific force (a bag's IMU topics' or a CSV's
    /// accelerometer columns) in one read of the input.
    pub fn read_axes_with_force(
        &self,
    ) -> anyhow::Result<(BodyAxes, ReadReport, raig_io::SpecificForce)> {
        let (axes, report, force) = self.read_axes_and_force(true)?;
        let force = force.context("--array: the specific force needs an array file")?;
        Ok((axes, report, force))
    }

    fn read_axes_and_force(
        &self,
        with_force: bool,
    ) -> anyhow::Result<(BodyAxes, ReadReport, Option<raig_io::SpecificForce>)> {
        let Some(array_path) = &self.array else {
            let (recording, report) = self.read()?;
            return Ok((vec![(Axis::Z, recording)], report, None));
        };
        let origin = array_path.display().to_string();
        if is_bag(&self.input) {
            if !self.inputs.is_empty() {
                anyhow::bail!(
                    "--inputs: a bag's IMU topics carry no input columns; read the inputs from a CSV recording"
                );
            }
            let axes = self.axes.clone().map_or_else(|| vec![Axis::Z], |a| a.0);
            let (description, raw, report) = read_bag(&self.input, array_path)?;
            if !description.inputs.is_empty() {
                anyhow::bail!(
                    "{}: `inputs`: a bag's IMU topics carry no input columns ({} declared); read the inputs from a CSV recording",
                    array_path.display(),
                    description.inputs.join(", ")
                );
            }
            note_absent(&description, &axes, array_path);
            let recordings = description.body_axes_of(&raw, &axes, &origin)?;
            let force = match with_force {
                true => Some(bag_force(
                    &description,
                    &raw,
                    &report,
                    &self.input,
                    &origin,
                )?),
                false => None,
            };
            let report = ReadReport {
                rows: report.frames,
                gaps: raig_io::checks::find_gaps(
                    raw.time_s(),
                    raig_core::recording::median_step_s(raw.time_s()),
                    |row| row as u64 + 1,
                ),
                gyro_columns: raw.gyro_names().to_vec(),
                implausible: Default::default(),
            };
            return Ok((axes.into_iter().zip(recordings).collect(), report, force));
        }
        if self
            .input
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("npy"))
        {
            anyhow::bail!(
                "--array: reads CSV recordings; {} is .npy (write it as CSV, or use --gyros)",
                self.input.display()
            );
        }
        let axes = self.axes.clone().map_or_else(|| vec![Axis::Z], |a| a.0);
        let mut description = ArrayDescription::load(array_path)?;
        // --inputs adds to the inputs the array file declares.
        description.inputs.extend(self.inputs.iter().cloned());
        note_absent(&description, &axes, array_path);
        let (recordings, force, report) = if with_force {
            let (recordings, force, report) =
                description.read_body_axes_with_force(&self.input, &axes, &origin)?;
            (recordings, Some(force), report)
        } else {
            let (recordings, report) = description.read_body_axes(&self.input, &axes, &origin)?;
            (recordings, None, report)
        };
        report_gaps(&self.input, &report);
        Ok((axes.into_iter().zip(recordings).collect(), report, force))
    }
}

/// Body axes, each with its recording.
pub type BodyAxes = Vec<(Axis, Recording)>;

/// Whether `path` is a ROS 2 bag (`.mcap`).
pub fn is_bag(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("mcap"))
}

/// Read the IMU topics of the array file `array_path` from the bag `input` (raw columns, as
/// [`raig_io::bag::read_bag`] gives them), printing how the frames were formed and every
/// topic's gaps and drops to stderr.
pub fn read_bag(
    input: &Path,
    array_path: &Path,
) -> anyhow::Result<(ArrayDescription, Recording, raig_io::bag::BagReport)> {
    let description = ArrayDescription::load(array_path)?;
    let (raw, report) =
        raig_io::bag::read_bag(input, &description, &array_path.display().to_string())?;
    eprintln!("{}: {}", input.display(), report.method_line());
    for line in report.warnings() {
        eprintln!("warning: {}: {line}", input.display());
    }
    Ok((description, raw, report))
}

/// The specific force of a bag's IMU topics already read (`raw`, as `report` says): refused
/// when a topic says its messages carry none.
fn bag_force(
    description: &ArrayDescription,
    raw: &Recording,
    report: &raig_io::bag::BagReport,
    input: &Path,
    origin: &str,
) -> anyhow::Result<raig_io::SpecificForce> {
    if let Some(t) = report.topics.iter().find(|t| t.no_acceleration > 0) {
        anyhow::bail!(
            "{}: topic `{}` says {} of its messages carry no linear acceleration (linear_acceleration_covariance[0] = -1)",
            input.display(),
            t.topic,
            t.no_acceleration
        );
    }
    Ok(description.specific_force_of(raw, origin)?)
}

/// Body axes `axes` of the array `description` (its file `origin`) in `input`, a bag or a CSV,
/// and its accelerometers' specific force, in one read.
pub fn body_axes_with_force(
    description: &ArrayDescription,
    input: &Path,
    axes: &[Axis],
    origin: &str,
) -> anyhow::Result<(Vec<Recording>, raig_io::SpecificForce)> {
    if !is_bag(input) {
        let (recordings, force, _) = description.read_body_axes_with_force(input, axes, origin)?;
        return Ok((recordings, force));
    }
    let (raw, report) = raig_io::bag::read_bag(input, description, origin)?;
    let force = bag_force(description, &raw, &report, input, origin)?;
    Ok((description.body_axes_of(&raw, axes, origin)?, force))
}

/// A note per IMU of `description` that gives none of body `axes`' readings, and why.
fn note_absent(description: &ArrayDescription, axes: &[Axis], array_path: &Path) {
    for &axis in axes {
        for (imu, why) in description.plan(axis).absent {
            eprintln!(
                "note: {}: body {axis}: {} not used, {why}",
                array_path.display(),
                description.imus[imu].name
            );
        }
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
    for (line, name, value) in &report.implausible.listed {
        eprintln!(
            "warning: {}, line {line}, column `{name}`: {value:e} deg/s is beyond any gyro's range ({} deg/s); check --scale and the units",
            path.display(),
            raig_io::checks::PLAUSIBLE_RATE_DPS
        );
    }
    if report.implausible.count > report.implausible.listed.len() {
        eprintln!(
            "warning: {}: {} more readings beyond any gyro's range",
            path.display(),
            report.implausible.count - report.implausible.listed.len()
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
