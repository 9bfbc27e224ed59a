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
//!
//! The second test shows what bounds the yaw margin at n = 8: the gyros' scale-factor errors,
//! which no filter without a rotation reference removes. Without them the RAIG filter's yaw
//! error is a fraction of the mean filter's; with them alone the two filters are equal. The
//! third sets the 6D attitude filter (with the simulated accelerometers) against gyros alone.
//!
//! The runs with every error source are simulated and fused once (at n = 8 and at n = 24,
//! [`rows`]) and shared by the three tests, which run on parallel threads; only the
//! scale-factor test's two sensor variants are simulated on their own.

use raig_core::attitude::{AttitudeError, Axis, Quaternion, integrate_attitude, rotation_between};
use raig_core::{RateSampling, Seconds};
use raig_fuse::{FilterChoice, FuseFrames, fuse_observed};
use raig_io::ArrayDescription;
use raig_sim::body::{BodyProfile, BodySimConfig, MountingSet, simulate_body};
use rayon::prelude::*;
use std::sync::OnceLock;

const RUNS: u64 = 50;
const CALIBRATION_S: f64 = 30.0;

/// The fused output of `filter` on each of one run's body axes, and the calibration's frames
/// and sample period.
fn fused(
    filter: &str,
    axes: &[raig_core::Recording],
) -> (Vec<raig_filters::FilterOutput>, usize, f64) {
    let config = FilterChoice {
        name: filter,
        ..Default::default()
    }
    .config()
    .unwrap();
    let mut calibration = (0, 0.0);
    let outputs = axes
        .iter()
        .map(|rec| {
            let fused = fuse_observed(
                config.as_ref(),
                rec,
                Seconds(CALIBRATION_S),
                RateSampling::IntervalMean,
                None,
                FuseFrames::AfterCalibration,
                None,
                |_, _, _, _| {},
            )
            .unwrap();
            calibration = (
                fused.calibration.frames,
                fused.calibration.initial.sample_period_s,
            );
            fused.output
        })
        .collect();
    (outputs, calibration.0, calibration.1)
}

/// |roll|, |pitch|, |yaw| of the error rotation at the end and its total angle, deg, of the
/// estimate `estimated` of the rotation from `truth_start` to `truth_end`.
fn end_error(truth_start: Quaternion, truth_end: Quaternion, estimated: Quaternion) -> [f64; 4] {
    AttitudeError::of(rotation_between(truth_start, truth_end), estimated).to_array()
}

/// [`end_error`] of `filter`'s rates on one run's body axes, integrated alone.
fn attitude_error(
    filter: &str,
    axes: &[raig_core::Recording],
    truth_start: Quaternion,
    truth_end: Quaternion,
) -> [f64; 4] {
    gyro_only_end(&fused(filter, axes).0, truth_start, truth_end)
}

/// [`end_error`] of the rates `outputs` (x, y, z) integrated alone.
fn gyro_only_end(
    outputs: &[raig_filters::FilterOutput],
    truth_start: Quaternion,
    truth_end: Quaternion,
) -> [f64; 4] {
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
    // The truth over the same frames: from the calibration's end to the last frame.
    end_error(truth_start, truth_end, *q.last().unwrap())
}

/// The sensor error sources a run keeps.
#[derive(Clone, Copy, PartialEq)]
enum Errors {
    /// The `paper-servo` preset's sensors, every source.
    All,
    /// Every source but the scale-factor error.
    NoScaleFactor,
    /// The scale-factor error, white noise and the turn-on bias (which the calibration
    /// removes) alone: no bias drift (instability, rate random walk, temperature).
    ScaleFactorOnly,
}

/// Run `run` (seed 1000 + run) of the ground robot with `n` IMUs of mixed mountings, 10
/// minutes, keeping the sensor errors `errors`: the simulation, its array file's description
/// and its three body axes.
fn simulated(
    n: usize,
    run: u64,
    errors: Errors,
) -> (
    raig_sim::body::BodySim,
    ArrayDescription,
    Vec<raig_core::Recording>,
) {
    let mut config = BodySimConfig::new(
        n,
        BodyProfile::GroundRobot,
        MountingSet::Mixed,
        Seconds(600.0),
        1000 + run,
    )
    .unwrap();
    // Zeroing a term leaves every random draw in place (each gyro's stream draws every term),
    // so the same run keeps its gyros' scale factors, noise and motion.
    let sensor = &mut config.base.sensor;
    match errors {
        Errors::All => {}
        Errors::NoScaleFactor => sensor.scale_factor_error_sd = 0.0,
        Errors::ScaleFactorOnly => {
            sensor.bias_instability_deg_per_h = 0.0;
            sensor.rrw_deg_per_h_per_sqrt_h = 0.0;
            config.base.temperature.sensitivity_mean_dps_per_c = 0.0;
            config.base.temperature.sensitivity_sd_dps_per_c = 0.0;
            config.base.outliers.fraction = 0.0;
            config.base.board.shared_sd_dps = 0.0;
        }
    }
    let sim = simulate_body(&config).unwrap();
    let file = sim.array_file();
    let text = toml::to_string(&file).unwrap();
    let description = ArrayDescription::from_toml(&text, "sim.toml").unwrap();
    let axes = description
        .body_axes_of(&sim.recording().unwrap(), &Axis::ALL, "sim.toml")
        .unwrap();
    (sim, description, axes)
}

/// The mean filter's and the RAIG filter's end errors (as [`attitude_error`]) on run `run`
/// of [`simulated`].
fn run_pair(n: usize, run: u64, errors: Errors) -> ([f64; 4], [f64; 4]) {
    let (sim, _, axes) = simulated(n, run, errors);
    let start = axes[0].index_after(CALIBRATION_S);
    let truth_start = sim.truth_attitude[start];
    let truth_end = *sim.truth_attitude.last().unwrap();
    (
        attitude_error("mean", &axes, truth_start, truth_end),
        attitude_error("hmm", &axes, truth_start, truth_end),
    )
}

/// One run's end errors (as [`end_error`]) with every error source: the mean filter's and
/// the RAIG filter's rates integrated alone, and the RAIG filter's rates through the 6D
/// attitude filter with the array's accelerometers (`raig filter --axes xyz --attitude 6d`),
/// with the accelerometer-bias floor of roll and pitch.
#[derive(Clone, Copy)]
struct Row {
    mean: [f64; 4],
    hmm: [f64; 4],
    six_d: [f64; 4],
    floor: [f64; 2],
}

/// The [`Row`] of run `run` of [`simulated`] (every error source).
fn full_run(n: usize, run: u64) -> Row {
    let (sim, description, axes) = simulated(n, run, Errors::All);
    let start = axes[0].index_after(CALIBRATION_S);
    let truth_start = sim.truth_attitude[start];
    let truth_end = *sim.truth_attitude.last().unwrap();
    let (outputs, calibration_frames, period_s) = fused("hmm", &axes);
    let force = description
        .specific_force_of(&sim.recording().unwrap(), "sim.toml")
        .unwrap();
    let attitude = raig_fuse::registry::attitude_config("6d").unwrap();
    let (_, estimates) = raig_fuse::run_attitude(
        attitude.as_ref(),
        &outputs[0].time_s,
        [
            &outputs[0].rate_dps,
            &outputs[1].rate_dps,
            &outputs[2].rate_dps,
        ],
        &force,
        calibration_frames,
        period_s,
        RateSampling::IntervalMean,
        [None; 3],
    )
    .unwrap();
    // The 6D estimate is body to a level earth frame whose heading is the start's; the truth
    // starts level, at rest, so the same rotation compares with both.
    // The floor no filter goes below without another reference: the tilt of the array's
    // mean accelerometer bias (in the body frame) against gravity, roll from y, pitch from x.
    let mut bias = [0.0; 3];
    for ((_, mounting), b) in sim.imus.iter().zip(&sim.accel_bias_mps2) {
        let body = mounting.apply(*b);
        for (s, v) in bias.iter_mut().zip(body) {
            *s += v / n as f64;
        }
    }
    let g = raig_sim::body::STANDARD_GRAVITY_MPS2;
    Row {
        mean: attitude_error("mean", &axes, truth_start, truth_end),
        hmm: gyro_only_end(&outputs, truth_start, truth_end),
        six_d: end_error(truth_start, truth_end, estimates.last().unwrap().q),
        floor: [
            bias[1].atan2(g).to_degrees().abs(),
            bias[0].atan2(g).to_degrees().abs(),
        ],
    }
}

/// The 50 [`Row`]s at `n` (8 or 24), simulated once for every test that reads them (the
/// tests of this file run on parallel threads; the second to ask waits for the first).
fn rows(n: usize) -> &'static [Row] {
    static ROWS: [OnceLock<Vec<Row>>; 2] = [OnceLock::new(), OnceLock::new()];
    let slot = match n {
        8 => &ROWS[0],
        24 => &ROWS[1],
        _ => panic!("rows are kept for n = 8 and 24, not {n}"),
    };
    slot.get_or_init(|| {
        (0..RUNS)
            .into_par_iter()
            .map(|run| full_run(n, run))
            .collect()
    })
}

/// Over runs of (mean filter's errors, RAIG filter's errors), for component `c` of
/// [`attitude_error`]: the mean filter's mean error, the RAIG filter's, and the 95% interval
/// of the mean paired difference (RAIG minus mean), deg.
fn paired(rows: &[([f64; 4], [f64; 4])], c: usize) -> (f64, f64, f64, f64) {
    let runs = rows.len() as f64;
    let mean = rows.iter().map(|r| r.0[c]).sum::<f64>() / runs;
    let hmm = rows.iter().map(|r| r.1[c]).sum::<f64>() / runs;
    let diffs: Vec<f64> = rows.iter().map(|r| r.1[c] - r.0[c]).collect();
    let d = diffs.iter().sum::<f64>() / runs;
    // The standard error of the mean of the paired differences.
    let se = (diffs.iter().map(|x| (x - d) * (x - d)).sum::<f64>() / (runs - 1.0) / runs).sqrt();
    (mean, hmm, d - 1.96 * se, d + 1.96 * se)
}

#[test]
fn on_the_ground_robot_the_raig_filter_beats_the_mean_filter_in_yaw() {
    for n in [8, 24] {
        let rows: Vec<([f64; 4], [f64; 4])> = rows(n).iter().map(|r| (r.mean, r.hmm)).collect();
        let names = ["roll", "pitch", "yaw", "attitude"];
        let mut upper = [0.0; 4];
        for (c, name) in names.iter().enumerate() {
            let (mean, hmm, low, high) = paired(&rows, c);
            upper[c] = high;
            println!(
                "n = {n:2}, {RUNS} runs of 10 min, {name:8}: mean error |mean| {mean:.4} deg, |hmm| {hmm:.4} deg, hmm/mean {:.3} [{:.3}, {:.3}] (paired difference {:+.4} +- {:.4} deg, 95%)",
                hmm / mean,
                (mean + low) / mean,
                (mean + high) / mean,
                (low + high) / 2.0,
                (high - low) / 2.0
            );
        }
        assert!(
            upper[2] < 0.0,
            "n = {n}: the RAIG filter's yaw error is not below the mean filter's at 95% (paired difference up to {:+.4} deg)",
            upper[2]
        );
    }
}

/// Why the yaw margin stops near 20% at n = 8: the gyros' scale-factor errors. A fusion
/// filter without a rotation reference cannot see the array's common scale error (it turns
/// every rate by the same factor), so the heading error it leaves is a floor for every
/// filter; the RAIG filter's gain over the mean filter is all in the bias drift.
///
/// On the same 50 runs at n = 8 (the same gyros, scale factors, motion and noise), three
/// sensor variants: every error source; no scale-factor error; the scale-factor error alone
/// (with white noise and the calibrated turn-on bias, no drift). Asserted, at 95%: without
/// the scale-factor error the RAIG filter's yaw error is below half the mean filter's; and
/// its yaw error with every source is within 10% of its error with the scale-factor error
/// alone, so the drift it leaves is small against the scale-factor floor. Printed: the floor
/// over the mean filter's error (the scale-factor-alone error over the full one), the best
/// ratio a filter that removes every bias reaches on these runs.
#[test]
fn the_yaw_margin_at_n_8_is_bounded_by_the_common_scale_factor_error() {
    let n = 8;
    let of = |errors| -> Vec<([f64; 4], [f64; 4])> {
        (0..RUNS)
            .into_par_iter()
            .map(|run| run_pair(n, run, errors))
            .collect()
    };
    let (all, no_sf, sf_only) = (
        rows(n).iter().map(|r| (r.mean, r.hmm)).collect::<Vec<_>>(),
        of(Errors::NoScaleFactor),
        of(Errors::ScaleFactorOnly),
    );
    let yaw = 2;
    let (all_mean, all_hmm, _, _) = paired(&all, yaw);
    let (no_sf_mean, no_sf_hmm, _, no_sf_high) = paired(&no_sf, yaw);
    let (sf_mean, sf_hmm, _, _) = paired(&sf_only, yaw);
    // The RAIG filter with every source against itself with the scale-factor error alone,
    // run by run (first: the scale-factor-alone error, second: every source).
    let drift: Vec<([f64; 4], [f64; 4])> = sf_only
        .iter()
        .zip(&all)
        .map(|(sf, every)| (sf.1, every.1))
        .collect();
    let (_, _, drift_low, drift_high) = paired(&drift, yaw);
    println!(
        "n = {n}, {RUNS} runs, yaw |error|, deg: every source: mean {all_mean:.4}, hmm {all_hmm:.4} (hmm/mean {:.3}); no scale-factor error: mean {no_sf_mean:.4}, hmm {no_sf_hmm:.4} (hmm/mean {:.3}); scale-factor error alone: mean {sf_mean:.4}, hmm {sf_hmm:.4}; hmm with every source over hmm with the scale-factor error alone {:.3} [{:.3}, {:.3}]; floor (scale-factor error alone over every source, mean filter) {:.3}",
        all_hmm / all_mean,
        no_sf_hmm / no_sf_mean,
        all_hmm / sf_hmm,
        (sf_hmm + drift_low) / sf_hmm,
        (sf_hmm + drift_high) / sf_hmm,
        sf_mean / all_mean,
    );
    assert!(
        (no_sf_mean + no_sf_high) / no_sf_mean < 0.5,
        "without scale-factor errors the RAIG filter's yaw error is not below half the mean filter's at 95%: hmm/mean up to {:.3}",
        (no_sf_mean + no_sf_high) / no_sf_mean
    );
    assert!(
        drift_low / sf_hmm > -0.1 && drift_high / sf_hmm < 0.1,
        "the RAIG filter's yaw error with every source is not within 10% of its error with the scale-factor error alone at 95%: [{:+.3}, {:+.3}]",
        drift_low / sf_hmm,
        drift_high / sf_hmm
    );
}

/// Issue 43: the accelerometers against roll and pitch drift. On the same 50 runs at n = 8 and 24 (the
/// simulator's accelerometers: gravity and the robot's fore-aft acceleration of up to
/// 0.5 m/s^2, biases of 20 mg and 400 ug/sqrt(Hz) of noise, as the MIMU4444's at rest), the
/// RAIG filter's rates through the 6D filter against the same rates integrated alone, at the
/// end of each run. Printed: each error, the ratios, and the floor the accelerometers' biases
/// set (the tilt of the array's mean bias against gravity, which no filter without another
/// reference removes). Asserted is what the runs establish at 95%: the 6D filter's roll and
/// its total attitude error are below the gyro-only ones, and its yaw error is not worse (the
/// paired difference's interval reaches 0 or below).
///
/// Issue 43 asks roll and pitch at a tenth of the gyro-only error. When written: roll 0.231
/// (n = 8) and 0.265 (n = 24) of it, against an accelerometer-bias floor of 0.186 and 0.174;
/// pitch 0.423 and 0.740, against a floor of 0.222 and 0.268. The tenth is below the floor,
/// and pitch, the axis the robot accelerates along, stays well above it: at n = 24 it is not
/// below the gyro-only error at 95%, so pitch is printed, not asserted.
#[test]
fn with_the_accelerometers_the_6d_filter_beats_gyros_alone_in_roll_and_yaw_is_not_worse() {
    for n in [8, 24] {
        let rows = rows(n);
        let pairs: Vec<([f64; 4], [f64; 4])> = rows.iter().map(|r| (r.hmm, r.six_d)).collect();
        let mut high = [0.0; 4];
        let mut low = [0.0; 4];
        for (c, name) in ["roll", "pitch", "yaw", "attitude"].iter().enumerate() {
            let (gyro, six, l, h) = paired(&pairs, c);
            (low[c], high[c]) = (l, h);
            let floor = if c < 2 {
                let f = rows.iter().map(|r| r.floor[c]).sum::<f64>() / RUNS as f64;
                format!(
                    ", accelerometer-bias floor {f:.4} deg ({:.3} of gyro-only)",
                    f / gyro
                )
            } else {
                String::new()
            };
            println!(
                "n = {n:2}, {RUNS} runs of 10 min, {name:8}: hmm gyros only {gyro:.4} deg, hmm+6d {six:.4} deg, 6d/gyro-only {:.3} (paired difference {:+.4} +- {:.4} deg, 95%){floor}",
                six / gyro,
                (l + h) / 2.0,
                (h - l) / 2.0
            );
        }
        for (c, name) in [(0, "roll"), (3, "total attitude")] {
            assert!(
                high[c] < 0.0,
                "n = {n}: the 6D filter's {name} error is not below the gyro-only one at 95% (paired difference up to {:+.4} deg)",
                high[c]
            );
        }
        assert!(
            low[2] <= 0.0,
            "n = {n}: the 6D filter's yaw error is worse than the gyro-only one at 95% (paired difference from {:+.4} deg)",
            low[2]
        );
    }
}
