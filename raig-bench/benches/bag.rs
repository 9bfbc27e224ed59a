//! Criterion bench of reading an array's recording from a ROS 2 bag against reading the same
//! numbers from CSV (`cargo bench -p raig-bench --bench bag`): 8 IMUs (gyro and accelerometer
//! each) for `RAIG_BENCH_BAG_MINUTES` minutes (default 60) at 200 Hz, written once to a
//! temporary folder as CSV (raw 16-bit counts, as loggers write them) and as the 8-topic bag
//! `raig bag from-csv` makes of it (zstd chunks); each read gives the three body axes and the
//! specific force, as `raig filter --axes xyz --attitude` reads them (issue 45: the bag at
//! least as fast as the CSV).

use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use raig_core::attitude::Axis;
use raig_io::ArrayDescription;

const IMUS: usize = 8;
const RATE_HZ: f64 = 200.0;

fn array_toml(topics: bool) -> String {
    let mut text = String::from("scale = 0.06097560975609756\naccel_scale = 0.0047884033203125\n");
    if topics {
        text.clear();
    }
    for k in 0..IMUS {
        let axes = if k % 2 == 0 { "x,y,z" } else { "-y,-x,-z" };
        if topics {
            text += &format!(
                "[[imu]]\nname = \"imu{k}\"\ntopic = \"/imu{k}/data_raw\"\naxes = \"{axes}\"\n"
            );
        } else {
            text += &format!(
                "[[imu]]\nname = \"imu{k}\"\ngyro = {{ x = \"imu{k}_gx\", y = \"imu{k}_gy\", z = \"imu{k}_gz\" }}\naccel = {{ x = \"imu{k}_ax\", y = \"imu{k}_ay\", z = \"imu{k}_az\" }}\naxes = \"{axes}\"\n"
            );
        }
    }
    text
}

/// Write the CSV of `frames` frames and its bag into `dir`.
fn write_inputs(dir: &Path, frames: usize) -> (ArrayDescription, ArrayDescription) {
    let csv_array = ArrayDescription::from_toml(&array_toml(false), "csv.toml").unwrap();
    let bag_array = ArrayDescription::from_toml(&array_toml(true), "bag.toml").unwrap();
    let mut names = vec!["t_s".to_string()];
    for k in 0..IMUS {
        for s in ["ax", "ay", "az", "gx", "gy", "gz"] {
            names.push(format!("imu{k}_{s}"));
        }
    }
    // Counts as a board logs them: gravity on z, a slow turn and a little noise.
    let mut columns: Vec<Vec<f64>> = vec![(0..frames).map(|i| i as f64 / RATE_HZ).collect()];
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut noise = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state % 41) as f64 - 20.0
    };
    for _ in 0..IMUS {
        for base in [0.0, 0.0, 2048.0, 0.0, 0.0, 500.0] {
            columns.push((0..frames).map(|_| base + noise()).collect());
        }
    }
    let refs: Vec<&str> = names.iter().map(String::as_str).collect();
    let slices: Vec<&[f64]> = columns.iter().map(Vec::as_slice).collect();
    raig_io::write_columns_csv(&dir.join("array.csv"), &refs, &slices).unwrap();
    let topics: Vec<String> = (0..IMUS).map(|k| format!("/imu{k}/data_raw")).collect();
    raig_io::bag::write_bag_from_csv(
        &dir.join("array.csv"),
        &csv_array,
        &topics,
        raig_io::bag::BagCompression::Zstd,
        &dir.join("array.mcap"),
    )
    .unwrap();
    (csv_array, bag_array)
}

/// Write the readings of `bag` as the CSV `out` and return the array that reads them.
fn float_csv_of(bag: &Path, bag_array: &ArrayDescription, out: &Path) -> ArrayDescription {
    let (raw, _) = raig_io::bag::read_bag(bag, bag_array, "bag.toml").unwrap();
    let text = raig_io::bag::write_csv_from_bag(&raw, bag, bag_array, out).unwrap();
    ArrayDescription::from_toml(&text, "f.toml").unwrap()
}

fn read_bag_against_csv(c: &mut Criterion) {
    let minutes: f64 = std::env::var("RAIG_BENCH_BAG_MINUTES")
        .ok()
        .and_then(|m| m.parse().ok())
        .unwrap_or(60.0);
    let frames = (minutes * 60.0 * RATE_HZ) as usize;
    let dir = tempfile::tempdir().unwrap();
    let (csv_array, bag_array) = write_inputs(dir.path(), frames);
    let size = |name: &str| std::fs::metadata(dir.path().join(name)).unwrap().len() as f64 / 1e6;
    println!(
        "{IMUS} IMUs x {minutes} min at {RATE_HZ} Hz ({frames} frames): CSV {:.0} MB, bag {:.0} MB",
        size("array.csv"),
        size("array.mcap")
    );
    let mut group = c.benchmark_group(format!(
        "read {IMUS} IMUs x {minutes} min, body axes and force"
    ));
    group.sample_size(10);
    let csv = dir.path().join("array.csv");
    group.bench_function("csv", |b| {
        b.iter(|| {
            let (axes, _) = csv_array
                .read_body_axes(&csv, &Axis::ALL, "csv.toml")
                .unwrap();
            let (force, _) = csv_array.read_specific_force(&csv, "csv.toml").unwrap();
            assert_eq!(axes[0].len(), frames);
            (axes, force)
        })
    });
    // The bag's own numbers (rad/s, m/s^2) as CSV, shortest round-trip decimals: what a bag
    // exported to CSV holds.
    let float_csv = dir.path().join("array-floats.csv");
    let float_array = float_csv_of(&dir.path().join("array.mcap"), &bag_array, &float_csv);
    println!(
        "the bag's numbers as CSV: {:.0} MB",
        size("array-floats.csv")
    );
    group.bench_function("csv of the bag's numbers", |b| {
        b.iter(|| {
            let (axes, _) = float_array
                .read_body_axes(&float_csv, &Axis::ALL, "f.toml")
                .unwrap();
            let (force, _) = float_array
                .read_specific_force(&float_csv, "f.toml")
                .unwrap();
            assert_eq!(axes[0].len(), frames);
            (axes, force)
        })
    });
    let bag = dir.path().join("array.mcap");
    group.bench_function("bag", |b| {
        b.iter(|| {
            let (raw, _) = raig_io::bag::read_bag(&bag, &bag_array, "bag.toml").unwrap();
            let axes = bag_array
                .body_axes_of(&raw, &Axis::ALL, "bag.toml")
                .unwrap();
            let force = bag_array.specific_force_of(&raw, "bag.toml").unwrap();
            assert_eq!(axes[0].len(), frames);
            (axes, force)
        })
    });
    group.bench_function("bag, frames only (read_bag)", |b| {
        b.iter(|| raig_io::bag::read_bag(&bag, &bag_array, "bag.toml").unwrap())
    });
    group.bench_function("bag, records only (raig info)", |b| {
        b.iter(|| raig_io::bag::bag_info(&bag).unwrap())
    });
    group.finish();
}

criterion_group!(benches, read_bag_against_csv);
criterion_main!(benches);
