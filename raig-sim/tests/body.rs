//! The 3-axis simulator: noise-free gyros read back through their mountings give the true
//! body rates, the true attitude is the integral of the true rates, the servo profile turns
//! about z alone, and a run is the same for a seed.

use raig_core::Seconds;
use raig_core::attitude::{Attitude, Axis, angle_between_deg};
use raig_sim::body::{BodyProfile, BodySimConfig, MountingSet, simulate_body};

fn quiet(mut config: BodySimConfig) -> BodySimConfig {
    let s = &mut config.base.sensor;
    s.arw_deg_per_sqrt_h = 1e-9;
    s.turn_on_bias_sd_dps = 0.0;
    s.bias_instability_deg_per_h = 1e-9;
    s.rrw_deg_per_h_per_sqrt_h = 0.0;
    s.scale_factor_error_sd = 0.0;
    config.base.temperature.sensitivity_mean_dps_per_c = 0.0;
    config.base.temperature.sensitivity_sd_dps_per_c = 0.0;
    config.base.board.shared_sd_dps = 0.0;
    config.base.outliers.fraction = 0.0;
    config
}

#[test]
fn noise_free_gyros_through_their_mountings_read_the_true_body_rates() {
    let config = quiet(
        BodySimConfig::new(
            8,
            BodyProfile::GroundRobot,
            MountingSet::Mixed,
            Seconds(120.0),
            3,
        )
        .unwrap(),
    );
    let sim = simulate_body(&config).unwrap();
    let n = sim.imus.len() * 3;
    let mut worst: f64 = 0.0;
    let mut moving = 0;
    for k in 1..sim.time_s.len() {
        let truth = Axis::ALL.map(|a| sim.truth_rate_dps[a.index()][k]);
        if truth.iter().any(|r| r.abs() > 1.0) {
            moving += 1;
        }
        for (i, (_, rotation)) in sim.imus.iter().enumerate() {
            let sensor = [0, 1, 2].map(|j| sim.readings_dps[k * n + 3 * i + j]);
            let body = rotation.apply(sensor);
            for a in 0..3 {
                worst = worst.max((body[a] - truth[a]).abs());
            }
        }
    }
    // 65.5 counts per deg/s averaged over 10 raw samples: within a count's worth.
    assert!(worst < 0.02, "worst {worst} deg/s");
    assert!(moving > 2000, "{moving} moving frames");
    // The attitude is the integral of the rates (interval means, exact per frame to the
    // second order of the frame's rotation).
    let mut attitude = Attitude::new(raig_core::RateSampling::IntervalMean);
    let mut q = [1.0, 0.0, 0.0, 0.0];
    for k in 0..sim.time_s.len() {
        q = attitude.push(
            sim.time_s[k],
            Axis::ALL.map(|a| sim.truth_rate_dps[a.index()][k]),
        );
    }
    let end = *sim.truth_attitude.last().unwrap();
    assert!(
        angle_between_deg(q, end) < 0.05,
        "{}",
        angle_between_deg(q, end)
    );
    assert!(angle_between_deg([1.0, 0.0, 0.0, 0.0], end) > 1.0);
}

#[test]
fn the_servo_profile_turns_about_z_and_runs_are_reproducible() {
    let config = BodySimConfig::new(
        24,
        BodyProfile::Servo,
        MountingSet::PaperBlock,
        Seconds(120.0),
        5,
    )
    .unwrap();
    let a = simulate_body(&config).unwrap();
    let b = simulate_body(&config).unwrap();
    assert_eq!(a, b);
    assert!(a.truth_rate_dps[0].iter().all(|r| *r == 0.0));
    assert!(a.truth_rate_dps[2].iter().any(|r| r.abs() > 5.0));
    // Turned 90 deg about z, gyros 9-16 read body z on their own z.
    assert_eq!(a.imus[10].1.row(Axis::Z), [0.0, 0.0, 1.0]);
    assert_eq!(a.imus[10].1.row(Axis::X), [0.0, 1.0, 0.0]);
    // A mounting that does not keep z is refused for the servo.
    let mixed = BodySimConfig {
        mountings: MountingSet::Mixed,
        ..config
    };
    let e = simulate_body(&mixed).unwrap_err().to_string();
    assert!(e.contains("mountings") && e.contains("about z"), "{e}");
}

/// Noise- and bias-free accelerometers read back through their mountings give gravity in the
/// body frame of the true attitude plus the robot's fore-aft acceleration alone: zero at rest
/// and in turns, +-0.5 m/s^2 while a drive speeds up or brakes; with the default model, each
/// IMU's reading minus that truth has the biases the simulation reports as its mean.
#[test]
fn accelerometers_read_gravity_in_the_true_attitude_and_the_forward_acceleration() {
    use raig_core::attitude::{conjugate, rotate};
    use raig_sim::body::STANDARD_GRAVITY_MPS2;
    let mut config = BodySimConfig::new(
        8,
        BodyProfile::GroundRobot,
        MountingSet::Mixed,
        Seconds(120.0),
        5,
    )
    .unwrap();
    config.accel.noise_mps2_per_sqrt_hz = 0.0;
    config.accel.bias_sd_mps2 = 0.0;
    let sim = simulate_body(&config).unwrap();
    let n = sim.imus.len() * 3;
    let (mut speeding_up, mut braking, mut worst) = (0, 0, 0.0f64);
    for (k, &q) in sim.truth_attitude.iter().enumerate() {
        let gravity = rotate(conjugate(q), [0.0, 0.0, STANDARD_GRAVITY_MPS2]);
        for (i, (_, rotation)) in sim.imus.iter().enumerate() {
            let body = rotation.apply([0, 1, 2].map(|j| sim.accel_mps2[k * n + 3 * i + j]));
            let forward = body[0] - gravity[0];
            match forward {
                f if (f - 0.5).abs() < 1e-9 => speeding_up += 1,
                f if (f + 0.5).abs() < 1e-9 => braking += 1,
                f => worst = worst.max(f.abs()),
            }
            worst = worst
                .max((body[1] - gravity[1]).abs())
                .max((body[2] - gravity[2]).abs());
        }
        if k < sim.time_s.iter().position(|&t| t >= 30.0).unwrap() {
            assert!(
                (gravity[2] - STANDARD_GRAVITY_MPS2).abs() < 1e-12,
                "level at rest"
            );
        }
    }
    assert!(worst < 1e-9, "worst {worst} m/s^2");
    assert!(
        speeding_up > 100 && braking > 100,
        "{speeding_up} {braking}"
    );
    // The default model: the readings' mean error is each IMU's bias, to the noise's standard
    // error (the same seed: the same motion and attitude).
    let noise_free = sim;
    let sim = simulate_body(&BodySimConfig {
        accel: Default::default(),
        ..config.clone()
    })
    .unwrap();
    let frames = sim.time_s.len();
    let sd =
        400e-6 * STANDARD_GRAVITY_MPS2 * config.base.log_rate_hz.sqrt() / (frames as f64).sqrt();
    for (i, biases) in sim.accel_bias_mps2.iter().enumerate() {
        for (a, bias) in biases.iter().enumerate() {
            let mean = (0..frames)
                .map(|k| {
                    sim.accel_mps2[k * n + 3 * i + a] - noise_free.accel_mps2[k * n + 3 * i + a]
                })
                .sum::<f64>()
                / frames as f64;
            assert!(
                (mean - bias).abs() < 5.0 * sd,
                "imu{i} axis {a}: {mean} against {bias}"
            );
        }
    }
    assert!(sim.accel_bias_mps2.iter().flatten().any(|b| b.abs() > 0.01));
}

/// The ground robot's drive wander: while it drives its yaw rate wanders with the stated
/// standard deviation (2 h of drives hold about a thousand correlation times, so the sample
/// standard deviation is within 10% of it); outside the drives, and on the other axes, the run
/// is the straight-driving one (the wander has its own random stream).
#[test]
fn the_drive_wander_moves_the_yaw_rate_in_drives_alone() {
    let straight = BodySimConfig::new(
        2,
        BodyProfile::GroundRobot,
        MountingSet::Identity,
        Seconds(7200.0),
        11,
    )
    .unwrap();
    let wander = BodySimConfig {
        wander: raig_sim::body::DriveWanderSim {
            sd_dps: 0.5,
            time_s: 1.0,
        },
        ..straight.clone()
    };
    let (a, b) = (
        simulate_body(&straight).unwrap(),
        simulate_body(&wander).unwrap(),
    );
    assert_eq!(a.time_s, b.time_s);
    let speed = a
        .input_names
        .iter()
        .position(|n| n == "cmd_speed_mps")
        .unwrap();
    let dt = a.time_s[1] - a.time_s[0];
    let (mut sum2, mut count, mut drive_start) = (0.0, 0usize, None);
    for k in 0..a.time_s.len() {
        for axis in 0..2 {
            assert!((a.truth_rate_dps[axis][k] - b.truth_rate_dps[axis][k]).abs() < 1e-9);
        }
        let (ya, yb) = (a.truth_rate_dps[2][k], b.truth_rate_dps[2][k]);
        let driving = a.inputs[speed][k] > 0.0;
        if !driving {
            drive_start = None;
            // A frame's truth is its interval's mean: the one after a drive holds its end.
            if k > 0 && a.inputs[speed][k - 1] == 0.0 {
                assert!((ya - yb).abs() < 1e-9, "frame {k}: {ya} against {yb}");
            }
            continue;
        }
        assert_eq!(ya, 0.0, "frame {k}: a straight drive does not turn");
        let start = *drive_start.get_or_insert(k);
        // Stationary: 3 s into the drive (the wander starts at zero 0.5 s in, and after 2.5
        // correlation times holds 99.3% of its variance) and 1 s before its end.
        let end = (k..a.time_s.len())
            .find(|&j| a.inputs[speed][j] == 0.0)
            .unwrap_or(a.time_s.len());
        if (k - start) as f64 * dt >= 3.0 && (end - k) as f64 * dt >= 1.0 {
            sum2 += yb * yb;
            count += 1;
        }
    }
    assert!(count > 50_000, "{count} frames of drives");
    let sd = (sum2 / count as f64).sqrt();
    assert!((0.45..0.55).contains(&sd), "drive yaw-rate sd {sd} deg/s");
    let bad = BodySimConfig {
        wander: raig_sim::body::DriveWanderSim {
            sd_dps: -1.0,
            time_s: 1.0,
        },
        ..straight
    };
    let e = simulate_body(&bad).unwrap_err().to_string();
    assert!(e.contains("wander.sd_dps"), "{e}");
}

/// The wheel odometry is the encoders' counts: with neither scale error nor slips, the heading
/// it integrates to stays within two counts (one per wheel) of the true heading through half
/// an hour of drives and turns, where white noise of the same per-frame size would walk away;
/// its per-frame error while the robot turns is the quantisation's, about 0.5 deg/s with the
/// defaults (sqrt(1/3) counts of wheel travel over the track per frame); at rest it reads
/// exactly zero; bad encoder keys are refused by name.
#[test]
fn the_wheel_odometry_quantises_the_wheels_travel_and_its_heading_does_not_drift() {
    let mut config = BodySimConfig::new(
        1,
        BodyProfile::GroundRobot,
        MountingSet::Identity,
        Seconds(1800.0),
        7,
    )
    .unwrap();
    config.signals.odometry_scale_sd = 0.0;
    config.signals.slip_probability = 0.0;
    let sim = simulate_body(&config).unwrap();
    let odom = sim
        .input_names
        .iter()
        .position(|n| n == "odom_yaw_dps")
        .unwrap();
    let (odom, yaw) = (&sim.inputs[odom], &sim.truth_rate_dps[2]);
    let dt = sim.time_s[1] - sim.time_s[0];
    let s = &config.signals;
    let count_deg = (std::f64::consts::TAU * s.wheel_radius_m
        / f64::from(s.encoder_counts_per_rev)
        / s.track_m)
        .to_degrees();
    let (mut heading_error_deg, mut largest_deg) = (0.0f64, 0.0f64);
    let (mut sum2, mut turning) = (0.0, 0usize);
    for k in 0..odom.len() {
        heading_error_deg += (odom[k] - yaw[k]) * dt;
        largest_deg = largest_deg.max(heading_error_deg.abs());
        if yaw[k].abs() > 1.0 {
            sum2 += (odom[k] - yaw[k]).powi(2);
            turning += 1;
        }
        if sim.time_s[k] < config.still_start_s {
            assert_eq!(odom[k], 0.0, "frame {k}: at rest");
        }
    }
    assert!(
        largest_deg < 2.0 * count_deg * (1.0 + 1e-6),
        "the odometry's heading strayed {largest_deg} deg from the truth (a count is {count_deg} deg)"
    );
    assert!(turning > 10_000, "{turning} frames of turns");
    let sd = (sum2 / turning as f64).sqrt();
    let expected = count_deg / dt / 3f64.sqrt();
    assert!(
        (sd - expected).abs() < 0.1 * expected && (0.4..0.6).contains(&sd),
        "per-frame error {sd} deg/s in turns, {expected} expected"
    );
    for (key, bad) in [
        (
            "signals.encoder_counts_per_rev",
            BodySimConfig {
                signals: raig_sim::body::RobotSignalsSim {
                    encoder_counts_per_rev: 0,
                    ..config.signals.clone()
                },
                ..config.clone()
            },
        ),
        (
            "signals.track_m",
            BodySimConfig {
                signals: raig_sim::body::RobotSignalsSim {
                    track_m: -0.3,
                    ..config.signals.clone()
                },
                ..config.clone()
            },
        ),
    ] {
        let e = simulate_body(&bad).unwrap_err().to_string();
        assert!(e.contains(key), "{e}");
    }
}
