//! Faults end to end: a turn faster than the HMM's grid must not corrupt its biases, a stuck
//! gyro must not ruin any estimate and is named in the diagnostics, and the switch restores the
//! published filters (the cases of the faults issue, as tests).

use raig_core::config::{BuildContext, FilterConfig};
use raig_core::{Metadata, RateSampling, Recording};
use raig_filters::{
    Calibration, CalibrationConfig, FaultConfig, HmmFilterConfig, MeanFilterConfig, run_filter,
};
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus as StdRng;
use rand_distr::{Distribution, Normal};

const DT_S: f64 = 0.01;
const CALIBRATION_S: f64 = 20.0;

/// `n` gyros (biases `0.1 i` deg/s, white noise `sigma` deg/s) on a platform turning at
/// `truth(t)`; `reading` may replace a gyro's reading (a fault).
fn record(
    n: usize,
    duration_s: f64,
    sigma: f64,
    seed: u64,
    truth: impl Fn(f64) -> f64,
    reading: impl Fn(usize, f64, f64) -> Option<f64>,
) -> Recording {
    let names = (0..n).map(|i| format!("g{i}")).collect();
    let mut recording = Recording::new(names, Metadata::default()).unwrap();
    let mut rng = StdRng::seed_from_u64(seed);
    let noise = Normal::new(0.0, sigma).unwrap();
    let frames = (duration_s / DT_S).round() as usize;
    let mut heading = 0.0;
    let mut rates = vec![0.0; n];
    for k in 0..frames {
        let t = k as f64 * DT_S;
        let w = truth(t);
        if k > 0 {
            heading += 0.5 * (w + truth(t - DT_S)) * DT_S;
        }
        for (i, r) in rates.iter_mut().enumerate() {
            let healthy = w + 0.1 * i as f64 + noise.sample(&mut rng);
            *r = reading(i, t, healthy).unwrap_or(healthy);
        }
        recording
            .push_frame(t, &rates, Some(w), Some(heading))
            .unwrap();
    }
    recording
}

/// Run `config` over `recording` after the standard calibration; the output and diagnostics.
fn run(
    config: &dyn FilterConfig,
    recording: &Recording,
    context: BuildContext,
) -> raig_filters::FilterOutput {
    let calibration = Calibration::from_recording(
        recording,
        &CalibrationConfig {
            period: raig_core::Seconds(CALIBRATION_S),
            ..CalibrationConfig::default()
        },
    )
    .unwrap();
    let mut filter = config.build(&context).unwrap();
    run_filter(
        &mut filter,
        recording,
        &calibration.initial,
        RateSampling::Instantaneous,
    )
    .unwrap()
}

/// 600 deg/s for one second after the calibration, then still: the truth ends at 600 deg.
fn turn_600(t: f64) -> f64 {
    if (30.0..31.0).contains(&t) {
        600.0
    } else {
        0.0
    }
}

/// Largest |mean rate| over the 1-s blocks from `from_s` on: the still-platform rate error.
fn worst_still_error(output: &raig_filters::FilterOutput, from_s: f64) -> f64 {
    let start = output.time_s.iter().position(|t| *t >= from_s).unwrap();
    output.rate_dps[start..]
        .chunks(100)
        .map(|c| (c.iter().sum::<f64>() / c.len() as f64).abs())
        .fold(0.0, f64::max)
}

#[test]
fn a_turn_beyond_the_grid_leaves_no_lasting_bias_error() {
    // The case as reported: the grid stops at +-500 deg/s (an explicit context without the
    // data's range) and the platform turns at 600 deg/s for one second.
    let recording = record(3, 400.0, 0.05, 7, turn_600, |_, _, _| None);
    let config = HmmFilterConfig::default();
    let output = run(&config, &recording, BuildContext::new(3, DT_S));
    let error = worst_still_error(&output, 31.0 + 5.0);
    let final_heading = *output.heading_deg.last().unwrap();
    println!(
        "grid +-500: still error after 5 s {error:.4} deg/s, final heading {final_heading:.3} deg (truth 600); off-grid steps {}",
        output.diagnostics["off_grid_steps"]
    );
    assert!(
        error < 0.05,
        "rate error on the still platform {error} deg/s"
    );
    assert!((final_heading - 600.0).abs() < 2.0, "{final_heading}");
    assert!(output.diagnostics["off_grid_steps"] >= 99.0);

    // The same data with the range known: the default grid covers it.
    let output = run(
        &config,
        &recording,
        BuildContext::new(3, DT_S).with_range(None, recording.max_abs_rate_dps()),
    );
    let error = worst_still_error(&output, 31.0 + 5.0);
    let final_heading = *output.heading_deg.last().unwrap();
    println!("grid covering the data: {error:.4} deg/s, {final_heading:.3} deg");
    assert!(error < 0.05, "{error}");
    assert!((final_heading - 600.0).abs() < 2.0, "{final_heading}");
}

#[test]
fn a_stuck_gyro_is_excluded_and_named() {
    // Gyro 1 reads exactly 0 throughout (no calibration variance) while the platform turns at
    // 10 deg/s for 30 s after the calibration: the truth ends at 300 deg.
    let truth = |t: f64| if (25.0..55.0).contains(&t) { 10.0 } else { 0.0 };
    let recording = record(4, 70.0, 0.05, 11, truth, |i, _, _| (i == 1).then_some(0.0));
    let truth_end = *recording.truth_heading_deg().unwrap().last().unwrap();
    for (name, config) in [
        (
            "hmm",
            Box::new(HmmFilterConfig::default()) as Box<dyn FilterConfig>,
        ),
        ("mean", Box::new(MeanFilterConfig::default())),
    ] {
        let output = run(config.as_ref(), &recording, BuildContext::new(4, DT_S));
        let end = *output.heading_deg.last().unwrap();
        let d = &output.diagnostics;
        println!(
            "{name}: final heading {end:.3} deg (truth {truth_end:.3}); gyro 1 excluded {:.3}",
            d["faults.gyro1.excluded_fraction"]
        );
        assert!((end - truth_end).abs() < 2.0, "{end} against {truth_end}");
        assert_eq!(d["faults.gyro1.first_start_s"], 0.0);
        assert!(
            !d.contains_key("faults.gyro1.last_end_s"),
            "never readmitted"
        );
        assert!(d["faults.gyro1.excluded_fraction"] > 0.99);
        for other in [0, 2, 3] {
            assert!(
                !d.contains_key(&format!("faults.gyro{other}.excluded_fraction")),
                "healthy gyro {other} flagged: {d:?}"
            );
        }
    }
}

#[test]
fn a_gyro_that_sticks_mid_run_is_detected_and_readmitted_when_it_recovers() {
    // Gyro 2 freezes at one reading from 30 s to 40 s while the platform turns back and forth.
    let truth = |t: f64| 20.0 * (0.5 * t).sin() * f64::from(t > 25.0);
    let recording = record(5, 60.0, 0.05, 3, truth, |i, t, _| {
        (i == 2 && (30.0..40.0).contains(&t)).then_some(12.5)
    });
    let truth_end = *recording.truth_heading_deg().unwrap().last().unwrap();
    let output = run(
        &MeanFilterConfig::default(),
        &recording,
        BuildContext::new(5, DT_S),
    );
    let d = &output.diagnostics;
    let start = d["faults.gyro2.first_start_s"];
    let end = d["faults.gyro2.last_end_s"];
    println!("stuck 30-40 s: detected at {start:.2} s, readmitted at {end:.2} s");
    assert!((30.0..30.6).contains(&start), "{start}");
    assert!((40.0..42.0).contains(&end), "{end}");
    let heading = *output.heading_deg.last().unwrap();
    assert!(
        (heading - truth_end).abs() < 0.5,
        "{heading} against {truth_end}"
    );
}

#[test]
fn a_bias_jump_is_excluded_and_switching_faults_off_shows_its_cost() {
    // Gyro 0 of 6 jumps by 2 deg/s at 30 s and stays there.
    let truth = |t: f64| 5.0 * (0.2 * t).sin() * f64::from(t > 25.0);
    let recording = record(6, 120.0, 0.05, 5, truth, |i, t, z| {
        (i == 0 && t >= 30.0).then_some(z + 2.0)
    });
    let truth_end = *recording.truth_heading_deg().unwrap().last().unwrap();
    let on = run(
        &MeanFilterConfig::default(),
        &recording,
        BuildContext::new(6, DT_S),
    );
    let off_config = MeanFilterConfig {
        faults: FaultConfig {
            enabled: false,
            ..FaultConfig::default()
        },
        ..MeanFilterConfig::default()
    };
    let off = run(&off_config, &recording, BuildContext::new(6, DT_S));
    let error_on = (on.heading_deg.last().unwrap() - truth_end).abs();
    let error_off = (off.heading_deg.last().unwrap() - truth_end).abs();
    println!(
        "bias jump: heading error {error_on:.3} deg with fault handling, {error_off:.3} without"
    );
    // Without handling the jump adds 2/6 deg/s over 90 s = 30 deg.
    assert!((error_off - 30.0).abs() < 1.0, "{error_off}");
    assert!(error_on < 0.5, "{error_on}");
    assert!(on.diagnostics["faults.gyro0.first_start_s"] >= 30.0);
}
