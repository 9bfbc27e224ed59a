//! The scoring measures' unit tests: exact zeros for a perfect estimate in another frame,
//! known errors recovered, holds found where the data rests, and the errors' texts.

use super::*;

fn about(axis: [f64; 3], deg: f64) -> Quaternion {
    let h = deg.to_radians() / 2.0;
    let n = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
    [
        h.cos(),
        axis[0] / n * h.sin(),
        axis[1] / n * h.sin(),
        axis[2] / n * h.sin(),
    ]
}

/// A truth that turns about changing axes: body to earth at sample k.
fn truth(samples: usize) -> Vec<Quaternion> {
    (0..samples)
        .map(|k| {
            let t = k as f64 * 0.01;
            multiply(
                about([0.2, -0.3, 1.0], 40.0 * t),
                about([1.0, 0.5, 0.0], 25.0 * (3.0 * t).sin()),
            )
        })
        .collect()
}

#[test]
fn times_join_exactly_and_a_foreign_time_is_named() {
    let recording = [0.0, 0.01, 0.02, 0.03, 0.04];
    assert_eq!(
        join_times(&[0.02, 0.03, 0.04], &recording).unwrap(),
        vec![2, 3, 4]
    );
    let e = join_times(&[0.02, 0.025], &recording)
        .unwrap_err()
        .to_string();
    assert!(e.contains("row 1 (t = 0.025 s)"), "{e}");
}

#[test]
fn a_perfect_estimate_in_its_own_frame_scores_zero_once_aligned() {
    let truth = truth(500);
    let time_s: Vec<f64> = (0..500).map(|k| k as f64 * 0.01).collect();
    // raig's frame: the body at some earlier instant, tilted and turned against the earth.
    let frame = about([0.3, 1.0, -0.2], 63.0);
    let estimate: Vec<Quaternion> = truth
        .iter()
        .map(|q| multiply(conjugate(frame), *q))
        .collect();
    let moving: Vec<bool> = (0..500).map(|k| k >= 100).collect();
    let s = score_orientation(&estimate, &truth, Some(&moving), Align::Full, &time_s).unwrap();
    assert_eq!(s.samples, 400);
    assert_eq!(s.aligned_at_s, 1.0);
    assert!(s.rmse_total_deg < 1e-9, "{s:?}");
    // Not aligned, the frame's own rotation is the error, every sample.
    let s = score_orientation(&estimate, &truth, Some(&moving), Align::None, &time_s).unwrap();
    assert!((s.rmse_total_deg - 63.0).abs() < 1e-9, "{s:?}");
    // A frame that differs from the earth's about the vertical only: heading alignment
    // suffices.
    let turned = about([0.0, 0.0, 1.0], -35.0);
    let estimate: Vec<Quaternion> = truth.iter().map(|q| multiply(turned, *q)).collect();
    let s = score_orientation(&estimate, &truth, None, Align::Heading, &time_s).unwrap();
    assert!(s.rmse_total_deg < 1e-9, "{s:?}");
}

#[test]
fn a_heading_error_after_the_start_is_heading_and_a_tilt_is_inclination() {
    let truth = truth(300);
    let time_s: Vec<f64> = (0..300).map(|k| k as f64 * 0.01).collect();
    // From sample 100 on, the estimate is off by 4 deg about the earth's vertical.
    let estimate: Vec<Quaternion> = truth
        .iter()
        .enumerate()
        .map(|(k, q)| {
            if k < 100 {
                *q
            } else {
                multiply(about([0.0, 0.0, 1.0], 4.0), *q)
            }
        })
        .collect();
    let s = score_orientation(&estimate, &truth, None, Align::Full, &time_s).unwrap();
    let rms = (200.0f64 * 16.0 / 300.0).sqrt();
    assert!((s.rmse_heading_deg - rms).abs() < 1e-9, "{s:?}");
    assert!(s.rmse_inclination_deg < 1e-9, "{s:?}");
    assert!(
        (s.mean_abs_heading_deg - 4.0 * 200.0 / 300.0).abs() < 1e-9,
        "{s:?}"
    );
    // Tracking lost (NaN) on some samples: they are not scored.
    let mut lost = truth.clone();
    for q in &mut lost[150..160] {
        *q = [f64::NAN; 4];
    }
    let s = score_orientation(&estimate, &lost, None, Align::Full, &time_s).unwrap();
    assert_eq!(s.samples, 290);
    let none = score_orientation(&estimate, &truth, Some(&[false; 300]), Align::Full, &time_s);
    assert!(
        none.unwrap_err()
            .to_string()
            .contains("no sample in motion")
    );
}

/// Two holds with a rotation between them: the holds are found where the data rests, a
/// perfect estimate has no gravity error, and one off by 5 deg about a body axis square to
/// the gravity after the move (body y, after 90 deg about x) has 5 deg.
#[test]
fn gravity_consistency_finds_the_holds_and_the_error_of_the_move() {
    let dt = 0.01;
    let n = 900;
    let time_s: Vec<f64> = (0..n).map(|k| k as f64 * dt).collect();
    // Still 0-3 s, a 2-s turn of 90 deg about body x, still 5-9 s.
    let angle = |t: f64| 90.0 * ((t - 3.0) / 2.0).clamp(0.0, 1.0);
    let orientation: Vec<Quaternion> = time_s
        .iter()
        .map(|&t| about([1.0, 0.0, 0.0], angle(t)))
        .collect();
    let rate = |t: f64| if (3.0..5.0).contains(&t) { 45.0 } else { 0.0 };
    let gyro: Vec<[f64; 3]> = time_s.iter().map(|&t| [rate(t), 0.0, 0.0]).collect();
    // Gravity in the body: the earth's up (0, 0, 1) seen from the body.
    let accel: Vec<[f64; 3]> = orientation
        .iter()
        .map(|q| rotate(conjugate(*q), [0.0, 0.0, 1.0]))
        .collect();
    let thresholds = HoldThresholds::default();
    let holds = find_holds(&time_s, &gyro, &accel, &thresholds);
    assert_eq!(holds.len(), 2, "{holds:?}");
    assert_eq!((holds[0].start_s, holds[0].end_s), (0.0, 2.99));
    assert_eq!((holds[1].start_s, holds[1].end_s), (5.0, 8.99));
    let rows: Vec<usize> = (0..n).collect();
    let perfect = score_gravity(&holds, &rows, &orientation, thresholds, &[]).unwrap();
    assert_eq!(perfect.moves.len(), 1);
    assert!(perfect.mean_error_deg < 1e-9, "{perfect:?}");
    let off: Vec<Quaternion> = orientation
        .iter()
        .enumerate()
        .map(|(k, q)| {
            if time_s[k] >= 4.0 {
                multiply(*q, about([0.0, 0.0, 1.0], 5.0))
            } else {
                *q
            }
        })
        .collect();
    let s = score_gravity(&holds, &rows, &off, thresholds, &[]).unwrap();
    assert!((s.mean_error_deg - 5.0).abs() < 1e-9, "{s:?}");
    assert_eq!(s.saturated_moves, 0);
    // A gyro at full scale during the move (45 deg/s against a 45.2 deg/s full scale, within
    // its 1% margin): the move is reported, saturated, and there is nothing left to average;
    // a saturated sample inside a hold does not count against the move.
    let largest: Vec<f64> = gyro.iter().map(|g| g[0].abs()).collect();
    let saturated = saturated_samples(&largest, 45.2);
    assert!(saturated[350] && !saturated[100]);
    let e = score_gravity(&holds, &rows, &off, thresholds, &saturated).unwrap_err();
    assert!(e.to_string().contains("every one of the 1 moves"), "{e}");
    let mut in_hold = vec![false; n];
    in_hold[100] = true;
    let s = score_gravity(&holds, &rows, &off, thresholds, &in_hold).unwrap();
    assert!(!s.moves[0].saturated && s.saturated_moves == 0, "{s:?}");
    // An estimate that covers one hold only cannot be scored.
    let e = score_gravity(&holds, &rows[..400], &off[..400], thresholds, &[]).unwrap_err();
    assert!(
        e.to_string()
            .contains("1 hold(s) within the estimate (2 in the recording)"),
        "{e}"
    );
}

#[test]
fn heading_errors_are_relative_to_the_first_sample() {
    let truth = [10.0, 12.0, 20.0, f64::NAN, 30.0];
    let estimate = [0.0, 2.5, 9.0, 11.0, 21.0];
    let s = score_heading(&estimate, &truth).unwrap();
    // Errors 0, 0.5, -1, (skipped), 1.
    assert_eq!(s.samples, 4);
    assert!((s.mean_abs_deg - 2.5 / 4.0).abs() < 1e-12);
    assert!((s.rmse_deg - (2.25f64 / 4.0).sqrt()).abs() < 1e-12);
    assert_eq!(s.final_deg, 1.0);
}
