//! `raig bag`: ROS 2 bags (MCAP). `raig bag from-csv` writes a CSV recording of an array as
//! a bag, one `sensor_msgs/msg/Imu` topic per IMU, with the array file that reads it back;
//! `raig bag to-csv` writes a bag's IMU readings as a CSV recording with its array file;
//! `raig bag info` lists a bag's topics, types, counts, rates and gaps (as `raig info
//! bag.mcap` does).

use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::{Args, Subcommand};
use raig_core::config::from_toml_str;
use raig_io::ArrayDescription;
use raig_io::array::ArrayFile;

use super::columns::ensure_output;

/// `raig bag ...`.
#[derive(Debug, Subcommand)]
pub enum BagCommand {
    /// Write a CSV recording of an array as a ROS 2 bag: each IMU's gyro (rad/s) and
    /// accelerometer (m/s^2) in its own frame on its own sensor_msgs/msg/Imu topic, stamped by
    /// the time column.
    FromCsv(FromCsvArgs),
    /// Write a bag's IMU readings (through an array file naming their topics) as a CSV
    /// recording: t_s, then per IMU its angular velocity (rad/s) and linear acceleration
    /// (m/s^2) in its own frame, with the array file that reads it.
    ToCsv(ToCsvArgs),
    /// List a bag's topics: message type, encoding, count, rate, gaps.
    Info(BagInfoArgs),
}

/// Arguments of `raig bag to-csv`.
#[derive(Debug, Args)]
pub struct ToCsvArgs {
    /// The bag.
    input: PathBuf,
    /// Its array file (TOML whose IMUs name topics).
    #[arg(long, value_name = "BAG-ARRAY.toml")]
    array: PathBuf,
    /// Also write the array file that reads the CSV.
    #[arg(long, value_name = "CSV-ARRAY.toml")]
    array_out: Option<PathBuf>,
    /// The CSV to write.
    #[arg(short, long, value_name = "OUT.csv")]
    output: PathBuf,
}

/// Arguments of `raig bag from-csv`.
#[derive(Debug, Args)]
pub struct FromCsvArgs {
    /// The CSV recording.
    input: PathBuf,
    /// Its array file (TOML with the IMUs' columns).
    #[arg(long, value_name = "ARRAY.toml")]
    array: PathBuf,
    /// The topic of each IMU, `{imu}` standing for its name.
    #[arg(long, default_value = "/{imu}/data_raw", value_name = "TEMPLATE")]
    topic: String,
    /// Chunk compression: zstd (rosbag2's default), lz4 or none.
    #[arg(long, default_value = "zstd", value_name = "KIND")]
    compression: raig_io::bag::BagCompression,
    /// Also write the array file that reads the bag (the IMUs' topics instead of columns).
    #[arg(long, value_name = "BAG-ARRAY.toml")]
    array_out: Option<PathBuf>,
    /// The bag to write.
    #[arg(short, long, value_name = "OUT.mcap")]
    output: PathBuf,
}

/// Arguments of `raig bag info`.
#[derive(Debug, Args)]
pub struct BagInfoArgs {
    /// The bag.
    input: PathBuf,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
}

pub fn run(command: &BagCommand) -> anyhow::Result<()> {
    match command {
        BagCommand::FromCsv(args) => from_csv(args),
        BagCommand::ToCsv(args) => to_csv(args),
        BagCommand::Info(args) => info(&args.input, args.json),
    }
}

fn from_csv(args: &FromCsvArgs) -> anyhow::Result<()> {
    if !args.topic.contains("{imu}") {
        anyhow::bail!(
            "--topic `{}`: needs `{{imu}}` (one topic per IMU), e.g. /{{imu}}/data_raw",
            args.topic
        );
    }
    ensure_output(&args.input, &args.output)?;
    ensure_output(&args.array, &args.output)?;
    let text = std::fs::read_to_string(&args.array)
        .with_context(|| format!("cannot read {}", args.array.display()))?;
    let origin = args.array.display().to_string();
    let file: ArrayFile = from_toml_str(&text, &origin)?;
    let description = ArrayDescription::from_toml(&text, &origin)?;
    let topic_of = |name: &str| args.topic.replace("{imu}", name);
    let topics: Vec<String> = description.imus.iter().map(|i| topic_of(&i.name)).collect();
    if let Some(out) = &args.array_out {
        ensure_output(&args.input, out)?;
        ensure_output(&args.array, out)?;
        if out == &args.output {
            anyhow::bail!("--array-out: {} is also -o", out.display());
        }
    }
    let written = raig_io::bag::write_bag_from_csv(
        &args.input,
        &description,
        &topics,
        args.compression,
        &args.output,
    )?;
    eprintln!(
        "{}: {} frames of {} IMUs, one sensor_msgs/msg/Imu topic each ({}) -> {}",
        args.input.display(),
        written.frames,
        written.topics.len(),
        written.topics.join(", "),
        args.output.display()
    );
    if let Some(out) = &args.array_out {
        write_bag_array(&file, &topic_of, out, &args.array)?;
    }
    Ok(())
}

fn to_csv(args: &ToCsvArgs) -> anyhow::Result<()> {
    ensure_output(&args.input, &args.output)?;
    ensure_output(&args.array, &args.output)?;
    if let Some(out) = &args.array_out {
        ensure_output(&args.input, out)?;
        ensure_output(&args.array, out)?;
        if out == &args.output {
            anyhow::bail!("--array-out: {} is also -o", out.display());
        }
    }
    let (description, raw, report) = super::columns::read_bag(&args.input, &args.array)?;
    let text = raig_io::bag::write_csv_from_bag(&raw, &args.input, &description, &args.output)?;
    eprintln!(
        "{}: {} frames of {} IMU topics -> {}",
        args.input.display(),
        report.frames,
        report.topics.len(),
        args.output.display()
    );
    if let Some(out) = &args.array_out {
        ArrayDescription::from_toml(&text, &out.display().to_string())?;
        raig_io::write_atomic(out, text.as_bytes())
            .with_context(|| format!("cannot write {}", out.display()))?;
        eprintln!("the array file that reads it -> {}", out.display());
    }
    Ok(())
}

/// The array file that reads the bag, checked by loading it back.
fn write_bag_array(
    file: &ArrayFile,
    topic_of: &dyn Fn(&str) -> String,
    out: &Path,
    from: &Path,
) -> anyhow::Result<()> {
    let bag_file = raig_io::bag::bag_array_file(file, topic_of);
    let text = format!(
        "# The array file of a bag written by `raig bag from-csv` from a recording read through\n# {}: each IMU reads its sensor_msgs/msg/Imu topic (rad/s, m/s^2, its own frame); mountings as there.\n{}",
        from.display(),
        toml::to_string(&bag_file)?
    );
    ArrayDescription::from_toml(&text, &out.display().to_string())?;
    raig_io::write_atomic(out, text.as_bytes())
        .with_context(|| format!("cannot write {}", out.display()))?;
    eprintln!("the array file that reads it -> {}", out.display());
    Ok(())
}

/// `raig bag info` and `raig info bag.mcap`.
pub fn info(input: &Path, json: bool) -> anyhow::Result<()> {
    let info = raig_io::bag::bag_info(input)?;
    if json {
        println!("{}", serde_json::to_string_pretty(&info)?);
        return Ok(());
    }
    println!("file  {}", info.file);
    println!(
        "{:<28} {:<26} {:>5} {:>9} {:>10} {:>10} {:>10} {:>5}",
        "topic", "type", "enc", "messages", "rate Hz", "first s", "last s", "gaps"
    );
    for c in &info.channels {
        let num = |v: Option<f64>, digits: usize| {
            v.map_or_else(|| "-".to_string(), |v| format!("{v:.digits$}"))
        };
        println!(
            "{:<28} {:<26} {:>5} {:>9} {:>10} {:>10} {:>10} {:>5}",
            c.topic,
            if c.message_type.is_empty() {
                "(no schema)"
            } else {
                &c.message_type
            },
            c.encoding,
            c.messages,
            num(c.rate_hz, 3),
            num(c.first_s, 3),
            num(c.last_s, 3),
            c.gap_count
        );
        for gap in &c.gaps {
            println!("  gap: message {gap}");
        }
        if c.not_increasing > 0 {
            println!(
                "  {} messages whose stamp is not after the one before",
                c.not_increasing
            );
        }
    }
    Ok(())
}
