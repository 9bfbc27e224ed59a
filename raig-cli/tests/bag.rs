//! ROS 2 bags through the CLI: MIMU4444 exp1 written as an 8-topic bag (`raig bag from-csv`)
//! fuses as the CSV does for every filter, the fused estimate written as `-o fused.mcap` reads
//! back as the CSV output's numbers, and the flags refuse what they cannot do.

use std::path::{Path, PathBuf};

use raig_io::ArrayDescription;

mod common;
use common::{fresh_dir, fuse_xyz_at, mimu, raig};

fn array(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../arrays/{name}.toml"))
}

fn run(args: &[&str]) -> String {
    let (ok, _, stderr) = raig(args);
    assert!(ok, "raig {}: {stderr}", args.join(" "));
    stderr
}

/// `raig filter INPUT --array ARRAY --axes xyz --calibration 20s --filter FILTER EXTRA -o OUT`.
fn fuse(input: &Path, array: &Path, filter: &str, extra: &[&str], out: &Path) -> String {
    let mut args = vec!["--filter", filter];
    args.extend(extra);
    fuse_xyz_at(input, array, &args, out)
}

/// A CSV output: header and rows of numbers.
fn table(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let (header, rows) = raig_io::read_table_csv(path).unwrap();
    let rows = rows
        .iter()
        .map(|r| r.iter().map(|v| v.parse().unwrap()).collect())
        .collect();
    (header, rows)
}

/// exp1 as a bag, with the array file that reads it, in `dir`.
fn exp1_bag(dir: &Path) -> (PathBuf, PathBuf) {
    let bag = dir.join("exp1.mcap");
    let bag_array = dir.join("mimu4444-bag.toml");
    let stderr = run(&[
        "bag",
        "from-csv",
        mimu(1).to_str().unwrap(),
        "--array",
        array("mimu4444-board").to_str().unwrap(),
        "-o",
        bag.to_str().unwrap(),
        "--array-out",
        bag_array.to_str().unwrap(),
    ]);
    assert!(stderr.contains("37439 frames of 8 IMUs"), "{stderr}");
    (bag, bag_array)
}

/// The bag's readings as raig reads them (rad/s, m/s^2), written as a CSV recording with the
/// array file that reads those columns (`raig bag to-csv`): the same numbers by another reader.
fn bag_as_csv(bag: &Path, bag_array: &Path, dir: &Path) -> (PathBuf, PathBuf) {
    let (csv, csv_array) = (dir.join("exp1-rad.csv"), dir.join("exp1-rad.toml"));
    run(&[
        "bag",
        "to-csv",
        bag.to_str().unwrap(),
        "--array",
        bag_array.to_str().unwrap(),
        "-o",
        csv.to_str().unwrap(),
        "--array-out",
        csv_array.to_str().unwrap(),
    ]);
    (csv, csv_array)
}

/// Every filter, three ways: exp1.csv (counts), its bag, and the bag's numbers as CSV. The
/// bag and the CSV of its numbers agree bit for bit: the bag reader adds nothing. Against the
/// counts, the times agree bit for bit and every other value within 1e-9 (relative to 1 deg
/// or 1 deg/s): a reading in deg/s and its rad/s value differ by the rounding of the unit
/// change (one ulp on 14% of the MIMU's count values; no f64 in rad/s reads back as the same
/// deg/s for 5494 of the 65536), which the filters carry to about 1e-11 deg (`kalman-steady`
/// too, now that its gain is solved in the common-mode basis: it turned those ulps into up to
/// 3e-5 deg/s when solved in the gyros' coordinates).
#[test]
fn mimu4444_exp1_as_an_eight_topic_bag_fuses_as_the_csv_does_for_every_filter() {
    let dir = fresh_dir("bag-exp1");
    let (bag, bag_array) = exp1_bag(&dir);
    let (rad_csv, rad_array) = bag_as_csv(&bag, &bag_array, &dir);
    for (filter, _) in raig_fuse::registry::filter_names() {
        let [from_counts, from_bag, from_rad] =
            ["counts", "bag", "rad"].map(|k| dir.join(format!("{filter}-{k}.csv")));
        fuse(
            &mimu(1),
            &array("mimu4444-board"),
            filter,
            &[],
            &from_counts,
        );
        let stderr = fuse(&bag, &bag_array, filter, &[], &from_bag);
        assert!(
            stderr.contains("37439 frames at the header stamps of /imu0/data_raw"),
            "{stderr}"
        );
        fuse(&rad_csv, &rad_array, filter, &[], &from_rad);
        assert_eq!(
            std::fs::read(&from_bag).unwrap(),
            std::fs::read(&from_rad).unwrap(),
            "{filter}: the bag and the CSV of its numbers"
        );
        let (header, counts) = table(&from_counts);
        let (bag_header, bagged) = table(&from_bag);
        assert_eq!(header, bag_header, "{filter}");
        assert_eq!(counts.len(), 37439, "{filter}");
        let mut worst = 0.0f64;
        for (a, b) in counts.iter().zip(&bagged) {
            assert_eq!(a[0].to_bits(), b[0].to_bits(), "{filter}: t_s");
            for (x, y) in a.iter().zip(b).skip(1) {
                worst = worst.max((x - y).abs() / x.abs().max(1.0));
            }
        }
        println!("{filter}: largest difference from the counts CSV {worst:e}");
        assert!(worst <= 1e-9, "{filter}: {worst}");
    }
}

/// `-o fused.mcap` holds the CSV output's numbers: the rates (to rad/s), the stamps (t_s in
/// ns), with --attitude the mean specific force; without it, no linear acceleration.
#[test]
fn the_fused_bag_holds_the_csv_outputs_rates_and_stamps() {
    let dir = fresh_dir("bag-fused");
    let (bag, bag_array) = exp1_bag(&dir);
    let fused_array = dir.join("fused.toml");
    std::fs::write(
        &fused_array,
        "[[imu]]\nname = \"raig\"\ntopic = \"/raig/imu\"\n",
    )
    .unwrap();
    let fused = ArrayDescription::load(&fused_array).unwrap();
    for extra in [&[][..], &["--attitude", "6d"][..]] {
        let (csv, mcap) = (dir.join("fused.csv"), dir.join("fused.mcap"));
        fuse(&bag, &bag_array, "hmm", extra, &csv);
        let stderr = fuse(&bag, &bag_array, "hmm", extra, &mcap);
        assert!(
            stderr.contains("sensor_msgs/msg/Imu on /raig/imu"),
            "{stderr}"
        );
        let (header, rows) = table(&csv);
        let (raw, report) = raig_io::bag::read_bag(&mcap, &fused, "fused.toml").unwrap();
        assert_eq!(raw.len(), rows.len());
        assert_eq!(report.start_stamp_ns, 0);
        let col = |name: &str| header.iter().position(|h| h == name).unwrap();
        for (k, (frame, row)) in raw.frames().zip(&rows).enumerate().step_by(97) {
            assert_eq!(frame.time_s, row[0], "frame {k}");
            for (a, name) in ["rate_x_dps", "rate_y_dps", "rate_z_dps"]
                .iter()
                .enumerate()
            {
                assert_eq!(
                    frame.rates_dps[a],
                    row[col(name)].to_radians(),
                    "frame {k} {name}"
                );
            }
        }
        let none = report.topics[0].no_acceleration;
        if extra.is_empty() {
            assert_eq!(none as usize, rows.len());
        } else {
            assert_eq!(none, 0);
            let g = raw.frames().next().unwrap().rates_dps[3..6].to_vec();
            let norm = g.iter().map(|v| v * v).sum::<f64>().sqrt();
            assert!((norm - 9.81).abs() < 0.3, "{g:?}");
        }
    }
}

#[test]
fn bag_flags_refuse_what_they_cannot_do() {
    let dir = fresh_dir("bag-flags");
    let (bag, bag_array) = exp1_bag(&dir);
    let out = dir.join("o.csv");
    let (z_mcap, x_mcap, exp1, board) = (
        dir.join("z.mcap"),
        dir.join("x.mcap"),
        mimu(1),
        array("mimu4444-board"),
    );
    let cases: [(Vec<&str>, &str); 5] = [
        (
            vec!["filter", bag.to_str().unwrap(), "-o", out.to_str().unwrap()],
            "a ROS 2 bag is read through an array file",
        ),
        (
            vec![
                "filter",
                bag.to_str().unwrap(),
                "--array",
                bag_array.to_str().unwrap(),
                "--stream",
                "-o",
                out.to_str().unwrap(),
            ],
            "a bag (",
        ),
        (
            vec![
                "filter",
                bag.to_str().unwrap(),
                "--array",
                bag_array.to_str().unwrap(),
                "-o",
                z_mcap.to_str().unwrap(),
            ],
            "carries the three body axes",
        ),
        (
            vec![
                "filter",
                exp1.to_str().unwrap(),
                "--array",
                bag_array.to_str().unwrap(),
                "-o",
                out.to_str().unwrap(),
            ],
            "names column `/imu0/data_raw#angular_velocity.z`",
        ),
        (
            vec![
                "bag",
                "from-csv",
                exp1.to_str().unwrap(),
                "--array",
                board.to_str().unwrap(),
                "--topic",
                "/imu",
                "-o",
                x_mcap.to_str().unwrap(),
            ],
            "needs `{imu}`",
        ),
    ];
    for (args, expected) in cases {
        let (ok, _, stderr) = raig(&args);
        assert!(!ok && stderr.contains(expected), "{args:?}: {stderr}");
    }
    let (ok, stdout, stderr) = raig(&["info", bag.to_str().unwrap(), "--json"]);
    assert!(ok, "{stderr}");
    let info: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let channels = info["channels"].as_array().unwrap();
    assert_eq!(channels.len(), 8);
    assert_eq!(channels[3]["topic"], "/imu3/data_raw");
    assert_eq!(channels[3]["messages"], 37439);
}
