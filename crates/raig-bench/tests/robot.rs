//! Three-axis fusion against truth: the simulated ground robot (drives, turns, stops, roll and
//! pitch vibration) with mixed mountings (upright, underside, turned about z, general
//! rotations), n = 8 and 24 IMUs, 10 minutes, 50 runs. Each run reads the body axes through
//! the simulation's array file, fuses each axis with the mean filter and with the RAIG filter
//! after a 30-s calibration, integrates the attitude and compares it with the truth at the
//! end. The arrays issue asks the RAIG filter's yaw error to be at least 25% below the mean
//! filter's; roll and pitch are reported. Prints the table the README quotes (each ratio
//! with the 95% interval of the paired difference over the mean filter's error).
//!
//! What is asserted is what the runs establish at 95%: the RAIG filter's yaw error is below
//! the mean filter's. The 25% margin holds on these 50 runs' point estimates (27% at n = 8,
//! 36% at n = 24 when written) but the intervals reach past 0.75, and 200 runs gave 20% and
//! 28% (README), so it is printed, not asserted;
//! and in roll and pitch, where the robot vibrates and never holds a steady non-zero rate,
//! the RAIG filter is worse than the mean filter (printed too).

use raig_bench::fuse::{FilterChoice, FuseFrames, fuse_observed};
use raig_core::attitude::{Axis, Quaternion, integrate_attitude, multiply, rpy_deg};
use raig_core::{RateSampling, Seconds};
use raig_io::ArrayDescription;
use raig_io::sim::body::{BodyProfile, BodySimConfig, MountingSet, simulate_body};
use rayon::prelude::*;

const RUNS: u64 = 50;
const CALIBRATION_S: f64 = 30.0;

fn conjugate(q: Quaternion) -> Quaternion {
    [q[0], -q[1], -q[2], -q[3]]
}

/// |roll|, |pitch|, |yaw| of the error rotation at the end and its total angle, deg, for
/// `filter` on one run's body axes.
fn attitude_error(
    filter: &str,
    axes: &[raig_core::Recording],
    truth_start: Quaternion,
    truth_end: Quaternion,
) -> [f64; 4] {
    let config = FilterChoice {
        name: filter,
        ..Default::default()
    }
    .config()
    .unwrap();
    let outputs: Vec<_> = axes
        .iter()
        .map(|rec| {
            fuse_observed(
                config.as_ref(),
                rec,
                Seconds(CALIBRATION_S),
                RateSampling::IntervalMean,
                None,
                FuseFrames::AfterCalibration,
                None,
                |_, _, _, _| {},
            )
            .unwrap()
            .output
        })
        .collect();
    let time = &outputs[0].time_s;
    let q = integrate_attitude(
        time,
        [
            &outputs[0].rate_dps,
            &outputs[1].rate_dps,
            &outputs[2].rate_dps,
        ],
        RateSampling::IntervalMean,
    );
    let estimated = *q.last().unwrap();
    // The truth over the same frames: from the calibration's end to the last frame.
    let truth = multiply(conjugate(truth_start), truth_end);
    let error = multiply(conjugate(truth), estimated);
    let rpy = rpy_deg(error);
    let angle = raig_core::attitude::angle_between_deg(truth, estimated);
    [rpy[0].abs(), rpy[1].abs(), rpy[2].abs(), angle]
}

#[test]
fn on_the_ground_robot_the_raig_filter_beats_the_mean_filter_in_yaw() {
    for n in [8, 24] {
        let rows: Vec<([f64; 4], [f64; 4])> = (0..RUNS)
            .into_par_iter()
            .map(|run| {
                let config = BodySimConfig::new(
                    n,
                    BodyProfile::GroundRobot,
                    MountingSet::Mixed,
                    Seconds(600.0),
                    1000 + run,
                )
                .unwrap();
                let sim = simulate_body(&config).unwrap();
                let file = sim.array_file();
                let text = toml::to_string(&file).unwrap();
                let description = ArrayDescription::from_toml(&text, "sim.toml").unwrap();
                let axes = description
                    .body_axes_of(&sim.recording().unwrap(), &Axis::ALL, "sim.toml")
                    .unwrap();
                let start = axes[0].index_after(CALIBRATION_S);
                let truth_start = sim.truth_attitude[start];
                let truth_end = *sim.truth_attitude.last().unwrap();
                (
                    attitude_error("mean", &axes, truth_start, truth_end),
                    attitude_error("hmm", &axes, truth_start, truth_end),
                )
            })
            .collect();
        // Per run: (mean filter's errors, RAIG filter's errors).
        let mean_of = |filter: usize, c: usize| {
            rows.iter()
                .map(|r| if filter == 0 { r.0[c] } else { r.1[c] })
                .sum::<f64>()
                / rows.len() as f64
        };
        let names = ["roll", "pitch", "yaw", "attitude"];
        let mut upper = [0.0; 4];
        for (c, name) in names.iter().enumerate() {
            let mean = mean_of(0, c);
            let hmm = mean_of(1, c);
            // The standard error of the mean of the paired differences.
            let diffs: Vec<f64> = rows.iter().map(|r| r.1[c] - r.0[c]).collect();
            let d = diffs.iter().sum::<f64>() / diffs.len() as f64;
            let se = (diffs.iter().map(|x| (x - d) * (x - d)).sum::<f64>()
                / (diffs.len() as f64 - 1.0)
                / diffs.len() as f64)
                .sqrt();
            upper[c] = d + 1.96 * se;
            println!(
                "n = {n:2}, {RUNS} runs of 10 min, {name:8}: mean error |mean| {mean:.4} deg, |hmm| {hmm:.4} deg, hmm/mean {:.3} [{:.3}, {:.3}] (paired difference {d:+.4} +- {:.4} deg, 95%)",
                hmm / mean,
                (hmm - 1.96 * se) / mean,
                (hmm + 1.96 * se) / mean,
                1.96 * se
            );
        }
        assert!(
            upper[2] < 0.0,
            "n = {n}: the RAIG filter's yaw error is not below the mean filter's at 95% (paired difference up to {:+.4} deg)",
            upper[2]
        );
    }
}
