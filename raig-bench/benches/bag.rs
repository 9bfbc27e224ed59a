//! Criterion bench of reading an array's recording from a ROS 2 bag against reading the same
//! numbers from CSV (`cargo bench -p raig-bench --bench bag`): 8 IMUs (gyro and accelerometer
//! each) for `RAIG_BENCH_BAG_MINUTES` minutes (default 60) at 200 Hz, written once to a
//! temporary folder as CSV (raw 16-bit counts, as loggers write them) and as the 8-topic bag
//! `raig bag from-csv` makes of it (zstd chunks, the MCAP default; lz4 and uncompressed beside). Two groups: the three body axes, as
//! `raig filter --array A --axes xyz` reads them, and the body axes with the specific force,
//! as `--attitude` reads them (issue 45: the bag at least as fast as the CSV).

use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use raig_core::attitude::Axis;
use raig_io::ArrayDescription;
use raig_io::bag::BagCompression;

const IMUS: usize = 8;
const RATE_HZ: f64 = 200.0;

/// The bags written, by chunk compression: zstd (the MCAP writers' default) first.
const COMPRESSIONS: [(BagCompression, &str); 3] = [
    (BagCompression::Zstd, "array.mcap"),
    (BagCompression::Lz4, "array-lz4.mcap"),
    (BagCompression::None, "array-none.mcap"),
];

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
    for (compression, name) in COMPRESSIONS {
        raig_io::bag::write_bag_from_csv(
            &dir.join("array.csv"),
            &csv_array,
            &topics,
            compression,
            &dir.join(name),
        )
        .unwrap();
    }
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
    // `RAIG_BENCH_BAG_KEEP=DIR` copies the inputs there, to profile a read on its own.
    if let Ok(keep) = std::env::var("RAIG_BENCH_BAG_KEEP") {
        std::fs::create_dir_all(&keep).unwrap();
        for name in [
            "array.csv",
            "array.mcap",
            "array-lz4.mcap",
            "array-none.mcap",
        ] {
            std::fs::copy(dir.path().join(name), Path::new(&keep).join(name)).unwrap();
        }
        std::fs::write(Path::new(&keep).join("bag.toml"), array_toml(true)).unwrap();
        std::fs::write(Path::new(&keep).join("csv.toml"), array_toml(false)).unwrap();
    }
    let size = |name: &str| std::fs::metadata(dir.path().join(name)).unwrap().len() as f64 / 1e6;
    println!(
        "{IMUS} IMUs x {minutes} min at {RATE_HZ} Hz ({frames} frames): CSV {:.0} MB, bags {:.0} MB (zstd), {:.0} MB (lz4), {:.0} MB (none)",
        size("array.csv"),
        size("array.mcap"),
        size("array-lz4.mcap"),
        size("array-none.mcap")
    );
    let csv = dir.path().join("array.csv");
    let bag = dir.path().join("array.mcap");
    // The bag's own numbers (rad/s, m/s^2) as CSV, shortest round-trip decimals: what a bag
    // exported to CSV holds.
    let float_csv = dir.path().join("array-floats.csv");
    let float_array = float_csv_of(&bag, &bag_array, &float_csv);
    println!(
        "the bag's numbers as CSV: {:.0} MB",
        size("array-floats.csv")
    );
    let bag_axes = |bag: &Path| {
        let (raw, _) = raig_io::bag::read_bag(bag, &bag_array, "bag.toml").unwrap();
        let axes = bag_array
            .body_axes_of(&raw, &Axis::ALL, "bag.toml")
            .unwrap();
        assert_eq!(axes[0].len(), frames);
        (raw, axes)
    };

    // The two CSVs: (name, file, array, its origin).
    let csvs = [
        ("csv", &csv, &csv_array, "csv.toml"),
        (
            "csv of the bag's numbers",
            &float_csv,
            &float_array,
            "f.toml",
        ),
    ];

    // What `raig filter --array A --axes xyz` reads.
    let mut group = c.benchmark_group(format!("read {IMUS} IMUs x {minutes} min, body axes"));
    group.sample_size(10);
    for (name, path, array, origin) in csvs {
        group.bench_function(name, |b| {
            b.iter(|| {
                let (axes, _) = array.read_body_axes(path, &Axis::ALL, origin).unwrap();
                assert_eq!(axes[0].len(), frames);
                axes
            })
        });
    }
    for (compression, name) in COMPRESSIONS {
        let bag = dir.path().join(name);
        group.bench_function(format!("bag, {compression:?}"), |b| {
            b.iter(|| bag_axes(&bag))
        });
    }
    group.finish();

    // What `--attitude` reads: the body axes and the specific force, in one read of the
    // CSV or the bag, as the CLI does.
    let mut group = c.benchmark_group(format!(
        "read {IMUS} IMUs x {minutes} min, body axes and force"
    ));
    group.sample_size(10);
    for (name, path, array, origin) in csvs {
        group.bench_function(name, |b| {
            b.iter(|| {
                let (axes, force, _) = array
                    .read_body_axes_with_force(path, &Axis::ALL, origin)
                    .unwrap();
                assert_eq!(axes[0].len(), frames);
                (axes, force)
            })
        });
    }
    for (compression, name) in COMPRESSIONS {
        let bag = dir.path().join(name);
        group.bench_function(format!("bag, {compression:?}"), |b| {
            b.iter(|| {
                let (raw, axes) = bag_axes(&bag);
                let force = bag_array.specific_force_of(&raw, "bag.toml").unwrap();
                (axes, force)
            })
        });
    }
    group.bench_function("bag, Zstd, frames only (read_bag)", |b| {
        b.iter(|| raig_io::bag::read_bag(&bag, &bag_array, "bag.toml").unwrap())
    });
    group.bench_function("bag, Zstd, records only (raig info)", |b| {
        b.iter(|| raig_io::bag::bag_info(&bag).unwrap())
    });
    group.finish();
}

criterion_group!(benches, read_bag_against_csv);
criterion_main!(benches);
