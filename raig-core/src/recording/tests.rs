//! The recording's unit tests: frames as views into one buffer, the invariants, extending,
//! the median step and the clipping level.

use super::*;
use proptest::prelude::*;

fn names(n: usize) -> Vec<String> {
    (0..n).map(|i| format!("g{i:02}")).collect()
}

proptest! {
    /// The median step is the selection's, with few distinct steps (counted) or many
    /// (selected), NaN and negative steps included.
    #[test]
    fn the_median_step_is_the_selected_one(
        steps in proptest::collection::vec(
            prop_oneof![
                6 => prop_oneof![Just(0.01), Just(0.010000000000000009), Just(0.009999999999999787)],
                1 => -1.0f64..1.0,
                1 => Just(f64::NAN),
                1 => Just(-0.0),
            ],
            0..300,
        ),
        spread in any::<bool>(),
    ) {
        let mut time_s = vec![0.0];
        for (k, step) in steps.iter().enumerate() {
            let step = if spread { step + k as f64 * 1e-9 } else { *step };
            time_s.push(time_s[k] + step);
        }
        let reference = (time_s.len() >= 2).then(|| {
            let mut d: Vec<f64> = time_s.windows(2).map(|w| w[1] - w[0]).collect();
            let mid = d.len() / 2;
            *d.select_nth_unstable_by(mid, f64::total_cmp).1
        });
        prop_assert_eq!(
            median_step_s(&time_s).map(f64::to_bits),
            reference.map(f64::to_bits)
        );
    }

    /// Counting two stretches that share their boundary time and merging them counts
    /// the whole: the same median as [`median_step_s`] wherever the times are cut.
    #[test]
    fn merged_step_counts_give_the_median_of_the_whole(
        steps in proptest::collection::vec(
            prop_oneof![
                6 => prop_oneof![Just(0.01), Just(0.010000000000000009), Just(0.009999999999999787)],
                1 => -1.0f64..1.0,
                1 => Just(f64::NAN),
            ],
            1..200,
        ),
        cut in 0.0f64..1.0,
    ) {
        let mut time_s = vec![0.0];
        for (k, step) in steps.iter().enumerate() {
            time_s.push(time_s[k] + step);
        }
        let k = ((time_s.len() - 1) as f64 * cut) as usize;
        let merged = StepCounts::of(&time_s[..=k])
            .zip(StepCounts::of(&time_s[k..]))
            .and_then(|(a, b)| a.merge(&b));
        let whole = StepCounts::of(&time_s);
        prop_assert_eq!(merged.is_some(), whole.is_some());
        if let Some(merged) = merged {
            prop_assert_eq!(merged.steps(), time_s.len() - 1);
            prop_assert_eq!(
                merged.median_s().map(f64::to_bits),
                median_step_s(&time_s).map(f64::to_bits)
            );
        }
    }

    /// Appending a run of frames at once is pushing them one by one: the same recording
    /// and the same first error (bad times, non-finite values, truth columns present or
    /// not, too short or too long columns).
    #[test]
    fn extending_is_pushing_frame_by_frame(
        before in 0usize..3,
        times in proptest::collection::vec(prop_oneof![8 => 0.0f64..1.0, 1 => Just(f64::NAN)], 0..12),
        rate_extra in -1i32..2,
        bad_rate in proptest::option::of(0usize..24),
        truth in 0u8..4,
        truth_extra in -1i32..2,
        had_truth in any::<bool>(),
    ) {
        let n = 2;
        let mut time_s: Vec<f64> = Vec::new();
        let mut t = 10.0;
        for dt in &times {
            t += dt;
            time_s.push(if dt.is_nan() { f64::NAN } else { t });
        }
        let frames = time_s.len();
        let mut rates: Vec<f64> = (0..(frames * n) as i32 + rate_extra).map(|i| i as f64).collect();
        if let Some(i) = bad_rate && i < rates.len() {
            rates[i] = f64::INFINITY;
        }
        let column: Option<Vec<f64>> = (truth & 1 == 1).then(|| {
            (0..(frames as i32 + truth_extra).max(0)).map(|i| i as f64).collect()
        });
        let heading: Option<Vec<f64>> = (truth & 2 == 2).then(|| vec![1.0; frames]);
        let mut start = Recording::new(names(n), Metadata::default()).unwrap();
        for k in 0..before {
            start
                .push_frame(k as f64, &[0.0, 0.0], had_truth.then_some(0.0), None)
                .unwrap();
        }
        let mut pushed = start.clone();
        let expected = (|| {
            for k in 0..frames {
                let from = (k * n).min(rates.len());
                pushed.push_frame(
                    time_s[k],
                    &rates[from..((k + 1) * n).min(rates.len())],
                    column.as_ref().and_then(|v| v.get(k).copied()),
                    heading.as_ref().and_then(|v| v.get(k).copied()),
                )?;
            }
            Ok::<(), RecordingError>(())
        })();
        let mut extended = start.clone();
        let got = extended.extend_frames(&time_s, &rates, column.as_deref(), heading.as_deref());
        match expected {
            Err(e) => prop_assert_eq!(got.unwrap_err().to_string(), e.to_string()),
            // Pushing frame by frame ignores what is left over; extending reports it.
            Ok(()) if rates.len() > frames * n
                || column.as_ref().is_some_and(|v| v.len() > frames) => prop_assert!(got.is_err()),
            Ok(()) => prop_assert!(got.is_ok(), "{got:?}"),
        }
        prop_assert_eq!(
            format!("{:?}", extended.time_s()),
            format!("{:?}", pushed.time_s())
        );
        prop_assert_eq!(
            format!("{:?}", (extended.rates_dps(), extended.truth_rate_dps(), extended.truth_heading_deg())),
            format!("{:?}", (pushed.rates_dps(), pushed.truth_rate_dps(), pushed.truth_heading_deg()))
        );
    }
}

#[test]
fn frames_are_views_into_one_buffer() {
    let mut rec = Recording::new(names(3), Metadata::default()).unwrap();
    for k in 0..5 {
        let t = k as f64 * 0.01;
        rec.push_frame(t, &[k as f64, 10.0 + k as f64, 20.0], Some(1.0), None)
            .unwrap();
    }
    assert_eq!(rec.len(), 5);
    let f = rec.frame(2);
    assert_eq!(f.rates_dps, &[2.0, 12.0, 20.0]);
    assert_eq!(f.truth_rate_dps, Some(1.0));
    assert_eq!(f.truth_heading_deg, None);
    assert_eq!(
        rec.gyro_rates_dps(1).collect::<Vec<_>>(),
        vec![10.0, 11.0, 12.0, 13.0, 14.0]
    );
    approx::assert_relative_eq!(rec.sample_rate_hz().unwrap(), 100.0, max_relative = 1e-9);
    approx::assert_relative_eq!(rec.duration_s(), 0.04, max_relative = 1e-12);
    let sub = rec.select_gyros(&[2, 0]).unwrap();
    assert_eq!(sub.frame(3).rates_dps, &[20.0, 3.0]);
    assert_eq!(sub.gyro_names(), &["g02".to_string(), "g00".to_string()]);
    let both = rec.subset(1..4, &[2, 1]).unwrap();
    assert_eq!(both.len(), 3);
    assert_eq!(both.frame(0).rates_dps, &[21.0 - 1.0, 11.0]);
    assert_eq!(both.frame(2).truth_rate_dps, Some(1.0));
    assert!(rec.subset(0..9, &[0]).is_err() && rec.subset(0..2, &[3]).is_err());
    let part = rec.slice(1..3).unwrap();
    assert_eq!(part.len(), 2);
    assert_eq!(part.frame(0).rates_dps, rec.frame(1).rates_dps);
    assert_eq!(rec.index_after(0.02), 2);
}

#[test]
fn invariants_are_enforced() {
    assert_eq!(
        Recording::new(vec![], Metadata::default()).unwrap_err(),
        RecordingError::NoGyros
    );
    let mut rec = Recording::new(names(2), Metadata::default()).unwrap();
    rec.push_frame(0.0, &[0.0, 0.0], None, None).unwrap();
    let err = rec.push_frame(0.0, &[0.0, 0.0], None, None).unwrap_err();
    assert!(matches!(
        err,
        RecordingError::NonIncreasingTime { frame: 1, .. }
    ));
    let err = rec.push_frame(1.0, &[0.0], None, None).unwrap_err();
    assert!(matches!(err, RecordingError::GyroCount { found: 1, .. }));
    let err = rec
        .push_frame(1.0, &[0.0, f64::NAN], None, None)
        .unwrap_err();
    assert!(err.to_string().contains("g01"), "{err}");
    let err = rec
        .push_frame(1.0, &[0.0, 0.0], Some(2.0), None)
        .unwrap_err();
    assert!(matches!(err, RecordingError::TruthPresence { .. }));
    assert!(rec.select_gyros(&[5]).is_err());
    assert!(rec.slice(0..9).is_err());
    assert_eq!(rec.len(), 1, "failed pushes leave the recording unchanged");
}

proptest::proptest! {
    /// The clipping read-off agrees with its definition (the largest absolute reading,
    /// held by one gyro on two consecutive frames and reached at least three times), and
    /// the largest absolute reading with its own, on readings drawn from a few levels so
    /// that ties and plateaus are common (and over several of the scan's 64-reading
    /// blocks).
    #[test]
    fn clipping_level_follows_its_definition(
        n in 1usize..4,
        levels in proptest::collection::vec(-3i32..=3, 1..400),
    ) {
        let mut rec = Recording::new(names(n), Metadata::default()).unwrap();
        for (k, frame) in levels.chunks_exact(n).enumerate() {
            let rates: Vec<f64> = frame.iter().map(|l| *l as f64 * 0.5).collect();
            rec.push_frame(k as f64 * 0.01, &rates, None, None).unwrap();
        }
        let abs = |k: usize, g: usize| rec.frame(k).rates_dps[g].abs();
        let top = (0..rec.len())
            .flat_map(|k| (0..n).map(move |g| (k, g)))
            .map(|(k, g)| abs(k, g))
            .fold(0.0f64, f64::max);
        let count = (0..rec.len())
            .flat_map(|k| (0..n).map(move |g| (k, g)))
            .filter(|&(k, g)| abs(k, g) == top)
            .count();
        let plateau = (1..rec.len())
            .any(|k| (0..n).any(|g| abs(k, g) == top && abs(k - 1, g) == top));
        let expected = (top > 0.0 && plateau && count >= 3).then_some(top);
        proptest::prop_assert_eq!(rec.clipping_level_dps(), expected);
        proptest::prop_assert_eq!(rec.max_abs_rate_dps(), (!rec.is_empty()).then_some(top));
    }
}
