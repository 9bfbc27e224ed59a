//! The fault monitor's unit tests: thresholds, stuck and saturated gyros, the fallback rate,
//! gain matching and the medians.
use super::gains::MATCHED_GAIN_MIN;
use super::median::{median, order_key, select_median};
use super::*;

fn init(sigmas: &[f64]) -> InitialConditions {
    InitialConditions {
        biases_dps: vec![0.0; sigmas.len()],
        noise_std_dps: sigmas.to_vec(),
        sample_period_s: 0.01,
        residuals_dps: Vec::new(),
    }
}

/// Five gyros on a still platform at frame `k`: readings of a few hundredths of a deg/s, each
/// changing from frame to frame.
fn still(k: usize) -> Vec<f64> {
    (0..5)
        .map(|i| 0.01 * (((k * 7 + i * 3) % 5) as f64 - 2.0))
        .collect()
}

#[test]
fn threshold_matches_the_false_alarm_rate() {
    let c = FaultConfig::default();
    // Phi^-1(1 - 5e-7) = 4.8916...
    assert!((c.threshold_sigmas() - 4.8916).abs() < 1e-3);
}

#[test]
fn a_zero_variance_gyro_is_stuck_from_the_start() {
    let mut m = FaultMonitor::new(FaultConfig::default(), None);
    m.reset(&init(&[0.1, 0.0, 0.1]));
    m.check(&[0.0, 0.0, 0.0], &[0.0; 3], 0.01);
    assert_eq!(m.active(), &[true, false, true]);
    assert_eq!(m.intervals()[0].gyro, 1);
    assert_eq!(m.intervals()[0].kind, FaultKind::Stuck);
}

#[test]
fn the_fallback_rate_is_computed_only_for_a_frame_without_an_active_gyro() {
    let mut m = FaultMonitor::new(FaultConfig::default(), Some(2000.0));
    m.reset(&init(&[0.1; 3]));
    let biases = [1.0, -2.0, 0.5];
    // Gyros in use: no fallback (NaN), the consensus is their median.
    let step = m.check(&[11.0, 8.0, 10.5], &biases, 0.01);
    assert_eq!(step.active, 3);
    assert!(step.fallback_dps.is_nan());
    assert_eq!(step.consensus_dps, 10.0);
    // Every gyro saturated: none usable, the fallback is the mean of all the bias-corrected
    // readings, summed in gyro order.
    let z = [2001.0, -2000.0, 1999.5];
    let step = m.check(&z, &biases, 0.01);
    assert_eq!((step.active, step.saturated), (0, 3));
    let all = ((z[0] - biases[0]) + (z[1] - biases[1])) + (z[2] - biases[2]);
    assert_eq!(step.fallback_dps, all / 3.0);
}

#[test]
fn saturation_uses_the_margin() {
    let mut m = FaultMonitor::new(FaultConfig::default(), Some(2000.0));
    m.reset(&init(&[0.1, 0.1]));
    m.check(&[1998.0, 1970.0], &[0.0; 2], 0.01);
    assert_eq!(m.saturated(), &[true, false]);
    assert_eq!(m.learnable(), &[false, true]);
}

#[test]
fn gain_matching_keeps_the_whole_arrays_gain_while_a_gyro_is_out() {
    let gains = [1.0, 1.01, 0.99, 1.008];
    let mean_gain = gains.iter().sum::<f64>() / 4.0;
    let mut m = FaultMonitor::new(FaultConfig::default(), None);
    m.reset(&init(&[0.01; 4]));
    let biases = [0.0; 4];
    // Noise-free readings of a ramp from 5 to 50 deg/s: every frame teaches the gains.
    for k in 0..300 {
        let rate = 5.0 + 0.15 * k as f64;
        let z: Vec<f64> = gains.iter().map(|g| g * rate).collect();
        m.check(&z, &biases, 0.01);
        assert_eq!(m.readings(&z), &z[..], "all gyros in: the raw readings");
    }
    // Gyro 3 reads wild: it is out, and the others stand in for the whole array's gain.
    let rate = 50.0;
    let mut z: Vec<f64> = gains.iter().map(|g| g * rate).collect();
    z[3] += 100.0;
    m.check(&z, &biases, 0.01);
    assert_eq!(m.active(), &[true, true, true, false]);
    let readings = m.readings(&z);
    let matched = (readings[0] + readings[1] + readings[2]) / 3.0;
    let raw = (z[0] + z[1] + z[2]) / 3.0;
    assert!(
        (matched / rate - mean_gain).abs() < 1e-5,
        "matched gain {} against the array's {mean_gain}",
        matched / rate
    );
    assert!(
        (raw / rate - mean_gain).abs() > 1e-3,
        "the raw mean differs"
    );
    // Switched off: the raw readings.
    let mut off = matching_off(&[0.01; 4]);
    off.check(&z, &biases, 0.01);
    assert_eq!(off.readings(&z), &z[..]);
}

/// A monitor with gain matching off, reset for gyros of these noise levels.
fn matching_off(sigmas: &[f64]) -> FaultMonitor {
    let mut off = FaultMonitor::new(
        FaultConfig {
            gain_matching: false,
            ..FaultConfig::default()
        },
        None,
    );
    off.reset(&init(sigmas));
    off
}

#[test]
fn whole_array_readings_give_every_gyro_the_arrays_mean_gain_on_every_frame() {
    let gains = [1.0, 1.01, 0.99, 1.008];
    let mean_gain = gains.iter().sum::<f64>() / 4.0;
    let mut m = FaultMonitor::new(FaultConfig::default(), None);
    m.reset(&init(&[0.01; 4]));
    let mut out = Vec::new();
    // Before the array moves no gain is known: the readings as they are.
    m.check(&[0.001, -0.002, 0.0, 0.003], &[0.0; 4], 0.01);
    m.whole_array_readings(&[0.001, -0.002, 0.0, 0.003], &mut out);
    assert_eq!(out, [0.001, -0.002, 0.0, 0.003]);
    for k in 0..300 {
        let rate = 5.0 + 0.15 * k as f64;
        let z: Vec<f64> = gains.iter().map(|g| g * rate).collect();
        m.check(&z, &[0.0; 4], 0.01);
    }
    // Every gyro in use, none left out: each reading still rescaled, to within the gain
    // estimates' error (the prior pulls them a little towards 1).
    let rate = 50.0;
    let z: Vec<f64> = gains.iter().map(|g| g * rate).collect();
    m.check(&z, &[0.0; 4], 0.01);
    assert_eq!(m.active(), &[true; 4]);
    assert_eq!(
        m.readings(&z),
        &z[..],
        "the other filters read the raw readings"
    );
    m.whole_array_readings(&z, &mut out);
    for (i, r) in out.iter().enumerate() {
        assert!(
            (r / rate - mean_gain).abs() < 2e-4,
            "gyro {i}: matched gain {} against the array's {mean_gain}",
            r / rate
        );
    }
    // Off: the raw readings.
    let mut off = matching_off(&[0.01; 4]);
    off.check(&z, &[0.0; 4], 0.01);
    off.whole_array_readings(&z, &mut out);
    assert_eq!(out, z);
}

#[test]
fn a_gain_beyond_a_factor_of_two_is_not_divided_by() {
    let mut m = FaultMonitor::new(
        FaultConfig {
            // A weak prior, so that the regression can follow a wild gyro.
            scale_factor_tolerance: 10.0,
            ..FaultConfig::default()
        },
        None,
    );
    m.reset(&init(&[0.01; 3]));
    for k in 0..300 {
        let rate = 5.0 + 0.15 * k as f64;
        m.check(&[rate, rate, 1e-3 * rate], &[0.0; 3], 0.01);
    }
    assert!(m.gain(2) < MATCHED_GAIN_MIN, "gain {}", m.gain(2));
    let z = [50.0, 50.0, 0.05];
    m.check(&z, &[0.0; 3], 0.01);
    let mut out = Vec::new();
    m.whole_array_readings(&z, &mut out);
    assert_eq!(out[2], z[2], "the wild gyro's reading is left as it is");
    assert!((out[0] - 50.0).abs() < 1e-6 && (out[1] - 50.0).abs() < 1e-6);
}

#[test]
fn a_repeated_reading_teaches_no_bias_and_a_frozen_one_is_stuck_at_once() {
    let mut m = FaultMonitor::new(FaultConfig::default(), None);
    m.reset(&init(&[0.05; 5]));
    let biases = [0.0; 5];
    for k in 0..50 {
        m.check(&still(k), &biases, 0.01);
    }
    // Gyro 0 jumps by 1 deg/s and then repeats that reading on a still platform: out for
    // its residual, and while its reading repeats it teaches no bias.
    let mut z = still(50);
    z[0] = 1.0;
    m.check(&z, &biases, 0.01);
    assert!(!m.active()[0]);
    for k in 51..60 {
        let mut z = still(k);
        z[0] = 1.0;
        m.check(&z, &biases, 0.01);
        assert!(!m.learnable_at(0.0)[0], "frame {k}: a repeated reading");
    }
    let z = still(60);
    m.check(&z, &biases, 0.01);
    assert!(m.learnable_at(0.0)[0], "a changing reading may teach again");
    // A reading that stops changing while the platform starts to turn is left out from the
    // frame the others have moved beyond the noise (stale), and is a stuck gyro, an interval
    // with its probation, once it has stayed frozen for `stuck_time_s` (0.1 s).
    let mut fresh = FaultMonitor::new(FaultConfig::default(), None);
    fresh.reset(&init(&[0.05; 5]));
    for k in 0..50 {
        fresh.check(&still(k), &biases, 0.01);
    }
    let frozen = still(49)[1];
    let mut left_out_from = None;
    for k in 0..15 {
        let mut z: Vec<f64> = still(50 + k).iter().map(|v| v + 0.5 * k as f64).collect();
        z[1] = frozen;
        fresh.check(&z, &biases, 0.01);
        if !fresh.active()[1] && left_out_from.is_none() {
            left_out_from = Some(k);
        }
        if k < 9 {
            assert!(
                fresh.intervals().is_empty(),
                "frame {k}: {:?}",
                fresh.intervals()
            );
        }
    }
    assert!(left_out_from.is_some_and(|k| k <= 2), "{left_out_from:?}");
    let interval = fresh.intervals()[0];
    assert_eq!((interval.gyro, interval.kind), (1, FaultKind::Stuck));
    assert!(interval.start_s < 0.5 + 0.15, "{}", interval.start_s);
    // One repeated sample in a fast turn is left out on its frame only: no interval, and the
    // next changing reading is used again.
    let mut late = FaultMonitor::new(FaultConfig::default(), None);
    late.reset(&init(&[0.05; 5]));
    for k in 0..50 {
        late.check(&still(k), &biases, 0.01);
    }
    let turn = |k: usize| -> Vec<f64> { still(k).iter().map(|v| v + 2.0 * k as f64).collect() };
    late.check(&turn(50), &biases, 0.01);
    let mut repeat = turn(51);
    repeat[3] = turn(50)[3];
    late.check(&repeat, &biases, 0.01);
    assert!(!late.active()[3] && !late.learnable_at(0.0)[3]);
    late.check(&turn(52), &biases, 0.01);
    assert!(late.active()[3]);
    assert!(late.intervals().is_empty(), "{:?}", late.intervals());
}

#[test]
fn validation_names_the_key() {
    let c = FaultConfig {
        false_alarm: 0.7,
        ..FaultConfig::default()
    };
    assert!(
        c.validate()
            .unwrap_err()
            .to_string()
            .contains("false_alarm")
    );
}

/// The median by sorting: the definition [`median`] must match bit for bit.
fn sorted_median(values: &[f64]) -> f64 {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let m = v.len();
    if m % 2 == 1 {
        v[m / 2]
    } else {
        0.5 * (v[m / 2 - 1] + v[m / 2])
    }
}

proptest::proptest! {
    /// The selection median equals the sorted median bit for bit, for odd and even counts,
    /// on readings from a few levels (ties) plus jitter.
    #[test]
    fn median_is_the_sorted_median(
        levels in proptest::collection::vec((-4i32..=4, 0u8..3), 1..90),
    ) {
        let values: Vec<f64> = levels
            .iter()
            .map(|(l, j)| *l as f64 * 0.25 + *j as f64 * 1e-3)
            .collect();
        let zeros = vec![0.0; values.len()];
        let mut scratch = vec![0; values.len()];
        let got = median(&mut scratch, &values, &zeros, |_| true);
        proptest::prop_assert_eq!(got.to_bits(), sorted_median(&values).to_bits());
    }

    /// The guided selection equals the sorted median bit for bit whatever its guess: far
    /// off (the selection runs) or within a level or so of the median, above or below it
    /// (the buffer passes, from either side), on many ties.
    #[test]
    fn guided_median_is_the_sorted_median_for_any_guess(
        levels in proptest::collection::vec((-40i32..=40, 0u8..3), 1..120),
        far in -12.0f64..12.0,
        near in -0.6f64..0.6,
    ) {
        let values: Vec<f64> = levels
            .iter()
            .map(|(l, j)| *l as f64 * 0.25 + *j as f64 * 1e-3)
            .collect();
        let expected = sorted_median(&values).to_bits();
        for guess in [far, f64::from_bits(expected) + near, f64::NAN] {
            let mut keys: Vec<i64> =
                values.iter().map(|v| order_key(v.to_bits() as i64)).collect();
            proptest::prop_assert_eq!(select_median(&mut keys, guess).to_bits(), expected);
        }
    }
}

#[test]
fn with_detection_off_the_screen_passes_every_gyro_and_reading() {
    let mut m = FaultMonitor::disabled();
    m.reset(&init(&[0.1, 0.2, 0.0]));
    // A wild reading, a saturated one and a silent gyro: nothing is left out or rescaled.
    let z = [1.0, 90.0, 1e6];
    let biases = [0.5, -0.5, 0.0];
    let mut s = m.screen(&z, &biases, 0.01);
    assert_eq!(s.active_count(), 3);
    assert_eq!(s.active, &[true; 3]);
    assert_eq!(s.readings_dps, &z);
    assert_eq!(s.step.saturated, 1);
    let plain = ((z[0] - biases[0]) + (z[1] - biases[1])) + (z[2] - biases[2]);
    assert_eq!(s.mean_dps(&biases), plain / 3.0);
    // Every gyro in: the caller's every-gyro std, whatever the monitor's sigmas.
    assert_eq!(s.mean_and_std(&biases, 0.125).1, 0.125);
    assert_eq!(s.learnable_at(1e9), &[true; 3]);
}

#[test]
fn the_screen_leaves_a_faulty_gyro_out_of_the_mean_and_its_std() {
    let mut m = FaultMonitor::new(FaultConfig::default(), Some(2000.0));
    m.reset(&init(&[0.1, 0.1, 0.1, 0.2]));
    let biases = [0.0; 4];
    for _ in 0..10 {
        m.screen(&[0.01, -0.01, 0.0, 0.02], &biases, 0.01);
    }
    // Gyro 3 jumps by 50 sigma at rest: out of the mean, its sigma out of the std.
    let s = m.screen(&[0.01, -0.01, 0.0, 10.0], &biases, 0.01);
    assert_eq!(s.active, &[true, true, true, false]);
    let (rate, std) = s.mean_and_std(&biases, f64::NAN);
    assert_eq!(rate, ((0.01 + -0.01) + 0.0) / 3.0);
    let var = (0.1f64.powi(2) + 0.1f64.powi(2)) + 0.1f64.powi(2);
    assert_eq!(std, var.sqrt() / 3.0);
    let combined = s.combined_std_dps().unwrap();
    assert!((combined - 0.1 / 3.0f64.sqrt()).abs() < 1e-15);
}

/// One wild frame is a transient: that frame is left out (counted, not learnt from), no
/// interval opens and the next frame uses the gyro. A second failure within
/// `recover_time_s` is a fault: an interval opens, with its probation.
#[test]
fn one_wild_frame_is_left_out_alone_and_a_second_opens_a_fault() {
    let mut m = FaultMonitor::new(FaultConfig::default(), None);
    m.reset(&init(&[0.05; 5]));
    let biases = [0.0; 5];
    for k in 0..200 {
        m.check(&still(k), &biases, 0.01);
    }
    let mut wild = still(200);
    wild[2] = 3.0;
    m.check(&wild, &biases, 0.01);
    assert!(!m.active()[2] && !m.learnable_at(0.0)[2]);
    assert!(m.intervals().is_empty(), "{:?}", m.intervals());
    m.check(&still(201), &biases, 0.01);
    assert!(m.active()[2], "the frame after a transient uses the gyro");
    // 0.5 s later, within the 1-s recover time: a fault.
    for k in 202..250 {
        m.check(&still(k), &biases, 0.01);
    }
    let mut wild = still(250);
    wild[2] = 3.0;
    m.check(&wild, &biases, 0.01);
    assert_eq!(m.intervals().len(), 1);
    assert_eq!(
        (m.intervals()[0].gyro, m.intervals()[0].kind),
        (2, FaultKind::Residual)
    );
    m.check(&still(251), &biases, 0.01);
    assert!(!m.active()[2], "in probation");
}
