//! `raig filter --array` and `raig array check` on the MIMU4444 board: the array path gives
//! the column flags' output bit for bit, the raw capture through its underside mounting gives
//! the board-frame result, and on the static holds the per-axis RAIG filter turns the attitude
//! less than the per-axis mean filter.

use std::path::PathBuf;

use raig_core::attitude::angle_between_deg;

mod common;
use common::{mimu, raig, shared_data, static_holds, temp_dir};

fn arrays(name: &str) -> String {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../arrays")
        .join(name)
        .display()
        .to_string()
}

fn read_table(path: &std::path::Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    let mut columns = vec![Vec::new(); header.len()];
    for line in lines {
        for (c, v) in columns.iter_mut().zip(line.split(',')) {
            c.push(v.parse::<f64>().unwrap());
        }
    }
    (header, columns)
}

fn column<'a>(table: &'a (Vec<String>, Vec<Vec<f64>>), name: &str) -> &'a [f64] {
    let i = table.0.iter().position(|h| h == name).unwrap();
    &table.1[i]
}

#[test]
fn one_axis_through_an_identity_array_is_the_column_flags_output_bit_for_bit() {
    let dir = temp_dir("array_identity");
    let exp1 = mimu(1);
    let raw = shared_data().join("real/mimu4444-array/exp1-raw.csv");
    for filter in ["mean", "hmm"] {
        let run = |args: &[&str], out: &str| {
            let out = dir.join(out);
            let mut all = vec!["filter"];
            all.extend_from_slice(args);
            all.extend_from_slice(&["--filter", filter, "--calibration", "20s", "-o"]);
            all.push(out.to_str().unwrap());
            let (ok, _, stderr) = raig(&all);
            assert!(ok, "{stderr}");
            std::fs::read(out).unwrap()
        };
        let flags = run(
            &[
                exp1.to_str().unwrap(),
                "--gyros",
                "imu*_gz",
                "--scale",
                "0.060975609756097560",
            ],
            "flags.csv",
        );
        let board = arrays("mimu4444-board.toml");
        let array = run(
            &[exp1.to_str().unwrap(), "--array", &board, "--axes", "z"],
            "array.csv",
        );
        assert!(
            flags == array,
            "{filter}: --array output differs from the flags'"
        );
        // The raw capture, each IMU in its own frame, through the underside mounting.
        let raw_array = arrays("mimu4444-raw.toml");
        let from_raw = run(&[raw.to_str().unwrap(), "--array", &raw_array], "raw.csv");
        assert!(flags == from_raw, "{filter}: the raw capture differs");
    }
}

/// The arrays issue's check on real data: during the static holds of exp1 and exp2 (true
/// attitude constant) the per-axis RAIG filter changes the attitude (the angle between the
/// hold's first and last quaternion) less than the per-axis mean filter. Per axis it does not
/// always: the printed table (the README's) has the mean filter ahead on exp1's x and exp2's
/// z, where the holds' g-sensitive bias shifts happen to cancel in the mean and the RAIG
/// filter's implicit bias model learns the common bias only on frames its MAP puts at zero.
/// With a stronger stillness weight (`motion.peak` 100 or 1000, printed) more frames are
/// still and the holds turn far less.
#[test]
fn on_the_mimu4444_holds_three_axis_hmm_turns_less_than_three_axis_mean() {
    let dir = temp_dir("array_holds");
    let board = arrays("mimu4444-board.toml");
    for exp in [1, 2] {
        let path = mimu(exp);
        let holds = static_holds(&path);
        let mut per_filter = Vec::new();
        // The RAIG filter also with stronger stillness weights than the paper's 10 (printed
        // only: fig8's tuner, on the simulated servo, takes `motion.peak` to its bound 1000).
        for (filter, set) in [
            ("mean", None),
            ("hmm", None),
            ("hmm", Some("motion.peak=100")),
            ("hmm", Some("motion.peak=1000")),
        ] {
            let label = match set {
                Some(set) => format!("{filter} --set {set}"),
                None => filter.to_string(),
            };
            let out = dir.join(format!("exp{exp}-{}.csv", per_filter.len()));
            let mut args = vec![
                "filter",
                path.to_str().unwrap(),
                "--array",
                &board,
                "--axes",
                "xyz",
                "--filter",
                filter,
                "--calibration",
                "20s",
                "-o",
                out.to_str().unwrap(),
            ];
            if let Some(set) = set {
                args.extend(["--set", set]);
            }
            let (ok, _, stderr) = raig(&args);
            assert!(ok, "{stderr}");
            let table = read_table(&out);
            for name in ["q_w", "roll_deg", "pitch_deg", "yaw_deg", "rate_x_dps"] {
                assert!(table.0.iter().any(|h| h == name), "{name} in {:?}", table.0);
            }
            // Mean |change| of each axis's angle over a hold, and of the attitude.
            let mut axes = [0.0; 3];
            for (a, axis) in ["x", "y", "z"].iter().enumerate() {
                let angle = column(&table, &format!("angle_{axis}_deg"));
                axes[a] = holds
                    .iter()
                    .map(|h| (angle[h.end - 1] - angle[h.start]).abs())
                    .sum::<f64>()
                    / holds.len() as f64;
            }
            let q = |k: usize| ["q_w", "q_x", "q_y", "q_z"].map(|n| column(&table, n)[k]);
            let turn = holds
                .iter()
                .map(|h| angle_between_deg(q(h.start), q(h.end - 1)))
                .sum::<f64>()
                / holds.len() as f64;
            println!(
                "exp{exp} {label:28} mean change per hold over {} holds: x {:.4} deg, y {:.4} deg, z {:.4} deg; attitude {turn:.4} deg",
                holds.len(),
                axes[0],
                axes[1],
                axes[2]
            );
            per_filter.push((axes, turn));
        }
        // The assertions are on the two filters as registered (`hmm`: the paper's model).
        let ((mean, mean_turn), (hmm, hmm_turn)) = (per_filter[0], per_filter[1]);
        assert!(hmm_turn < mean_turn, "exp{exp}: {hmm_turn} vs {mean_turn}");
        // Summed over the axes the RAIG filter is ahead too.
        let total = |a: [f64; 3]| a.iter().sum::<f64>();
        assert!(total(hmm) < total(mean), "exp{exp}: {hmm:?} vs {mean:?}");
    }
}

#[test]
fn array_check_names_what_each_axis_is_made_of_and_flags_a_flipped_mounting() {
    let raw = shared_data().join("real/mimu4444-array/exp1-raw.csv");
    let (ok, stdout, stderr) = raig(&[
        "array",
        "check",
        &arrays("mimu4444-raw.toml"),
        raw.to_str().unwrap(),
    ]);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("imu1: (-imu1_gy)"), "{stdout}");
    assert!(stdout.contains("37439 frames"), "{stdout}");
    assert!(!stdout.contains("does not follow"), "{stdout}");
    // The accelerometers, mounted as the gyros, agree with each other too.
    assert!(stdout.contains("accelerometers: 8 IMUs"), "{stdout}");
    // imu3 declared upright although it sits on the underside.
    let dir = temp_dir("array_check");
    let text = std::fs::read_to_string(arrays("mimu4444-raw.toml")).unwrap();
    let wrong = text.replacen(
        "name = \"imu3\"\ngyro = { x = \"imu3_gx\", y = \"imu3_gy\", z = \"imu3_gz\" }\naxes = \"-y,-x,-z\"",
        "name = \"imu3\"\ngyro = { x = \"imu3_gx\", y = \"imu3_gy\", z = \"imu3_gz\" }\naxes = \"x,y,z\"",
        1,
    );
    assert_ne!(wrong, text);
    let wrong_path = dir.join("wrong.toml");
    std::fs::write(&wrong_path, wrong).unwrap();
    let (ok, stdout, stderr) = raig(&[
        "array",
        "check",
        wrong_path.to_str().unwrap(),
        raw.to_str().unwrap(),
    ]);
    assert!(ok, "{stderr}");
    // Its z flips (correlation near -1), its x and y swap (near 0): flagged on each axis,
    // and its accelerometer (mounted as its gyro) once.
    let flagged: Vec<&str> = stdout
        .lines()
        .filter(|l| l.contains("does not follow"))
        .collect();
    assert_eq!(flagged.len(), 4, "{stdout}");
    assert!(flagged.iter().all(|l| l.contains("imu3")), "{stdout}");
    assert!(
        flagged.iter().any(|l| l.contains("accel columns")),
        "{stdout}"
    );
    // A bad array file fails with the IMU and key.
    let bad = dir.join("bad.toml");
    std::fs::write(
        &bad,
        "[[imu]]\nname = \"a\"\ngyro = { z = \"imu0_gz\" }\nmatrix = [[1, 0, 0], [0, 1, 0], [0, 0, -1]]\n",
    )
    .unwrap();
    let (ok, _, stderr) = raig(&[
        "array",
        "check",
        bad.to_str().unwrap(),
        raw.to_str().unwrap(),
    ]);
    assert!(
        !ok && stderr.contains("imu `a`.matrix") && stderr.contains("determinant"),
        "{stderr}"
    );
}
