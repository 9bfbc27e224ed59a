//! Tests of the `6d` attitude filter on exact motions: what it must hold and learn.

use raig_core::attitude::{EarthError, exp_rotation, multiply, rpy_deg};
use raig_core::config::{AttitudeConfig, from_toml_str};

use super::*;

const G: f64 = 9.80665;

fn filter(config: &SixDConfig, period_s: f64) -> Box<dyn AttitudeFilter> {
    config.build(period_s).unwrap()
}

/// The specific force a body at attitude `q` (body to earth) feels at rest.
fn gravity_in_body(q: Quaternion) -> [f64; 3] {
    rotate(conjugate(q), [0.0, 0.0, G])
}

fn about(axis: [f64; 3], deg: f64) -> Quaternion {
    exp_rotation(axis.map(|a| a * deg.to_radians()))
}

#[test]
fn the_low_pass_has_unit_gain_and_starts_steady() {
    let lp = LowPass::new(3.0, 0.01);
    let mut s = lp.steady([1.0, -2.0, 3.0]);
    for _ in 0..10 {
        assert_eq!(
            lp.step(&mut s, [1.0, -2.0, 3.0])
                .map(|v| (v * 1e12).round()),
            [1e12, -2e12, 3e12]
        );
    }
    // Butterworth: -3 dB at the cut-off sqrt(2) / (2 pi tau), flat below, falling above.
    let gain = |hz: f64| {
        let w = 2.0 * std::f64::consts::PI * hz * 0.01;
        // H(z) = (b0 + b1 z^-1 + b2 z^-2) / (1 + a1 z^-1 + a2 z^-2) on the unit circle.
        let (c1, s1, c2, s2) = (w.cos(), w.sin(), (2.0 * w).cos(), (2.0 * w).sin());
        let num = (
            lp.b[0] + lp.b[1] * c1 + lp.b[2] * c2,
            -(lp.b[1] * s1 + lp.b[2] * s2),
        );
        let den = (
            1.0 + lp.a[0] * c1 + lp.a[1] * c2,
            -(lp.a[0] * s1 + lp.a[1] * s2),
        );
        (num.0.hypot(num.1)) / (den.0.hypot(den.1))
    };
    let cutoff = std::f64::consts::SQRT_2 / (2.0 * std::f64::consts::PI * 3.0);
    assert!((gain(cutoff) - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-12);
    assert!(gain(cutoff / 10.0) > 0.9999 && gain(cutoff * 10.0) < 0.011);
    // A step settles to 1 (the coefficients sum to the denominator's).
    let mut s = lp.steady([0.0; 3]);
    let mut y = [0.0; 3];
    for _ in 0..30_000 {
        y = lp.step(&mut s, [1.0; 3]);
    }
    assert!((y[0] - 1.0).abs() < 1e-9);
}

#[test]
fn a_tilted_body_at_rest_reads_its_tilt_with_heading_zero() {
    let truth = multiply(
        about([0.0, 0.0, 1.0], 40.0),
        multiply(about([0.0, 1.0, 0.0], -25.0), about([1.0, 0.0, 0.0], 10.0)),
    );
    let f = gravity_in_body(truth);
    let mut filter = filter(&SixDConfig::default(), 0.01);
    filter.reset(f);
    let mut last = None;
    for _ in 0..1000 {
        last = Some(filter.step(0.01, [0.0; 3], f, false));
    }
    let e = last.unwrap();
    let [roll, pitch, yaw] = rpy_deg(e.q);
    let [t_roll, t_pitch, _] = rpy_deg(truth);
    assert!(
        (roll - t_roll).abs() < 1e-9 && (pitch - t_pitch).abs() < 1e-9,
        "{roll} {pitch}"
    );
    assert!(yaw.abs() < 1e-9, "heading starts at 0: {yaw}");
    assert!(e.rest && e.accel_used);
    assert!(e.bias_dps.iter().all(|b| b.abs() < 1e-12));
}

/// A body turning about a tilted axis with exact rates and pure gravity: the estimate is the
/// truth (relative to the start's heading) at every frame.
#[test]
fn exact_rates_and_gravity_give_the_true_attitude() {
    let dt = 0.005;
    let start = multiply(about([1.0, 0.0, 0.0], 20.0), about([0.0, 1.0, 0.0], 5.0));
    let rate_dps: [f64; 3] = [15.0, -40.0, 90.0];
    let mut truth = start;
    let mut filter = filter(&SixDConfig::default(), dt);
    filter.reset(gravity_in_body(truth));
    let mut worst: f64 = 0.0;
    let mut heading = Vec::new();
    for _ in 0..4000 {
        truth = multiply(truth, exp_rotation(rate_dps.map(|r| r.to_radians() * dt)));
        let e = filter.step(dt, rate_dps, gravity_in_body(truth), false);
        let error = EarthError::of(truth, e.q);
        worst = worst.max(error.inclination_deg);
        heading.push(error.heading_deg);
        assert!(!e.rest);
    }
    assert!(worst < 1e-6, "worst inclination error {worst} deg");
    // The heading is relative to the start's: its offset stays what it was.
    let spread = heading
        .iter()
        .fold(0.0f64, |m, h| m.max((h - heading[0]).abs()));
    assert!(spread < 1e-6, "heading offset moved by {spread} deg");
}

/// A horizontal gyro bias on a body rocking about a vertical axis (never still): gravity
/// teaches it, and the tilt error it leaves shrinks to a fraction of what it is without.
#[test]
fn gravity_in_motion_learns_the_horizontal_bias() {
    let dt = 0.01;
    let bias_dps = [0.3, -0.2, 0.0];
    let run = |config: &SixDConfig| {
        let mut filter = filter(config, dt);
        let mut truth = about([1.0, 0.0, 0.0], 3.0);
        filter.reset(gravity_in_body(truth));
        let mut tilt_late: f64 = 0.0;
        let mut last = None;
        let steps = 100_000; // 1000 s
        for k in 0..steps {
            let t = k as f64 * dt;
            let yaw_rate = 30.0 * (0.5 * t).sin();
            let rate = [0.0, 0.0, yaw_rate];
            truth = multiply(truth, exp_rotation(rate.map(|r: f64| r.to_radians() * dt)));
            let measured = [0, 1, 2].map(|i| rate[i] + bias_dps[i]);
            let e = filter.step(dt, measured, gravity_in_body(truth), false);
            if k > steps * 9 / 10 {
                let [r, p, _] = rpy_deg(e.q);
                let [tr, tp, _] = rpy_deg(truth);
                tilt_late = tilt_late.max((r - tr).abs().max((p - tp).abs()));
            }
            last = Some(e);
        }
        (tilt_late, last.unwrap())
    };
    let (with, e) = run(&SixDConfig::default());
    let (without, _) = run(&SixDConfig {
        motion_bias: false,
        ..SixDConfig::default()
    });
    for (learnt, true_bias) in e.bias_dps.iter().zip(bias_dps).take(2) {
        assert!((learnt - true_bias).abs() < 0.02, "bias {:?}", e.bias_dps);
    }
    assert!(
        without > 0.3,
        "without the bias term the tilt lags by bias * tau: {without}"
    );
    assert!(with < without / 10.0, "with {with}, without {without}");
}

#[test]
fn forces_without_a_direction_are_skipped_and_nothing_is_nan() {
    let mut filter = filter(&SixDConfig::default(), 0.01);
    filter.reset([0.0, 0.0, G]);
    for f in [[f64::NAN, 0.0, G], [0.0; 3], [f64::INFINITY, 1.0, 1.0]] {
        let e = filter.step(0.01, [1.0, 2.0, 3.0], f, false);
        assert!(!e.accel_used);
        assert!(e.q.iter().all(|v| v.is_finite()));
    }
    let e = filter.step(0.01, [f64::NAN, 0.0, 0.0], [0.0, 0.0, G], false);
    assert!(e.q.iter().all(|v| v.is_finite()) && e.accel_used);
    // Upside down: the correction is defined.
    filter.reset([0.0, 0.0, -G]);
    let e = filter.step(0.01, [0.0; 3], [0.0, 0.0, -G], false);
    assert!(e.q.iter().all(|v| v.is_finite()));
    assert!(rpy_deg(e.q)[0].abs() > 179.0);
}

#[test]
fn the_toml_names_the_key_at_fault() {
    let e = from_toml_str::<Box<dyn AttitudeConfig>>("type = \"6d\"\ntau_acc_s = 0\n", "a.toml")
        .unwrap_err();
    assert!(e.to_string().contains("tau_acc_s"), "{e}");
    let e =
        from_toml_str::<Box<dyn AttitudeConfig>>("type = \"6d\"\ntau = 3\n", "a.toml").unwrap_err();
    assert!(e.to_string().contains("tau"), "{e}");
    let ok =
        from_toml_str::<Box<dyn AttitudeConfig>>("type = \"6d\"\nrest_min_s = 2.0\n", "a.toml");
    assert!(ok.is_ok());
    // A time constant the sample period cannot carry.
    let e = SixDConfig {
        tau_acc_s: 0.001,
        ..SixDConfig::default()
    }
    .build(0.01)
    .err()
    .unwrap();
    assert!(
        e.to_string().contains("tau_acc_s") && e.to_string().contains("Nyquist"),
        "{e}"
    );
}

/// A flip faster than the gyros' range (2500 deg/s about x for 0.1 s, read as 2000: the
/// rates' integral ends 50 deg short), then rest: told that the rates were clipped, the
/// filter re-acquires the tilt from gravity within a second, learns no bias from it, and
/// hands back to the slow correction at the rest; not told, it is still far off then.
#[test]
fn after_clipped_rates_the_tilt_is_reacquired_from_gravity_by_the_rest() {
    let dt = 0.01;
    let run = |told: bool| {
        let mut filter = filter(&SixDConfig::default(), dt);
        let mut truth = about([0.0, 1.0, 0.0], 10.0);
        filter.reset(gravity_in_body(truth));
        for _ in 0..100 {
            filter.step(dt, [0.0; 3], gravity_in_body(truth), false);
        }
        for _ in 0..10 {
            truth = multiply(truth, about([1.0, 0.0, 0.0], 2500.0 * dt));
            let e = filter.step(dt, [2000.0, 0.0, 0.0], gravity_in_body(truth), told);
            assert_eq!(e.recovering, told);
        }
        let mut at_rest = Vec::new();
        for _ in 0..1000 {
            at_rest.push(filter.step(dt, [0.0; 3], gravity_in_body(truth), false));
        }
        let tilt = |e: &AttitudeEstimate| EarthError::of(truth, e.q).inclination_deg;
        (at_rest.iter().map(tilt).collect::<Vec<_>>(), at_rest)
    };
    let (tilt, estimates) = run(true);
    let (untold, _) = run(false);
    // 1 s into the rest: the fast correction (0.1 s) has taken the 50 deg out.
    assert!(tilt[99] < 0.01, "told: {} deg after 1 s", tilt[99]);
    assert!(untold[99] > 10.0, "not told: {} deg after 1 s", untold[99]);
    // It re-acquires until the rest detector sees a rest, then stops; the tilt stays.
    let first_rest = estimates.iter().position(|e| e.rest).unwrap();
    assert!(estimates[..first_rest].iter().all(|e| e.recovering));
    assert!(estimates[first_rest..].iter().all(|e| !e.recovering));
    assert!(tilt[first_rest..].iter().all(|&t| t < 0.01), "{tilt:?}");
    // No bias was learnt from the repair.
    assert!(
        estimates[first_rest - 1]
            .bias_dps
            .iter()
            .all(|b| b.abs() < 1e-12),
        "{:?}",
        estimates[first_rest - 1].bias_dps
    );
}

/// A platform that never rests after its rates clipped returns to the slow correction
/// `recovery_max_s` after the last clipped frame.
#[test]
fn without_a_rest_the_reacquisition_ends_after_its_longest() {
    let dt = 0.01;
    let config = SixDConfig {
        recovery_max_s: 2.0,
        ..SixDConfig::default()
    };
    let mut filter = filter(&config, dt);
    filter.reset([0.0, 0.0, G]);
    let mut recovering = Vec::new();
    for k in 0..500 {
        let clipped = k == 100 || k == 150;
        recovering.push(
            filter
                .step(dt, [0.0, 0.0, 30.0], [0.0, 0.0, G], clipped)
                .recovering,
        );
    }
    let first = recovering.iter().position(|&r| r).unwrap();
    let last = recovering.iter().rposition(|&r| r).unwrap();
    assert_eq!(first, 100);
    // 2 s after frame 150 (floating-point sums of dt decide the last frame within one).
    assert!((349..=351).contains(&last), "last {last}");
    assert!(recovering[first..=last].iter().all(|&r| r));
}
