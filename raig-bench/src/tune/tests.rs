//! The tuner's unit tests: a value near a bound is reported at it.

use super::*;

#[test]
fn a_value_within_one_percent_of_a_bound_is_reported_at_it() {
    // Positive bounds are searched on a log scale: 1 to 1000 spans ln 1000 = 6.91, so
    // within 1% of the top is above 1000 / 1000^0.01 = 933.3.
    let b = Bound::new(1.0, 1000.0);
    assert_eq!(b.near_bound(987.96), Some(BoundSide::High));
    assert_eq!(b.near_bound(930.0), None);
    assert_eq!(b.near_bound(1.06), Some(BoundSide::Low));
    assert_eq!(b.near_bound(58.0), None);
    // A bound at or below zero: a linear scale.
    let b = Bound::new(0.0, 2.0);
    assert_eq!(b.near_bound(0.019), Some(BoundSide::Low));
    assert_eq!(b.near_bound(0.021), None);
    assert_eq!(b.near_bound(1.99), Some(BoundSide::High));
    let p = TunedParameter {
        key: "motion.peak".into(),
        low: 1.0,
        high: 1000.0,
        start: 10.0,
        tuned: 987.96,
        near_bound: Bound::new(1.0, 1000.0).near_bound(987.96),
    };
    let warning = p.bound_warning().unwrap();
    assert!(
        warning.starts_with("motion.peak ended at 987.960000, within 1% of its high bound 1000")
            && warning.contains("widen `motion.peak`"),
        "{warning}"
    );
    let inside = TunedParameter {
        tuned: 58.0,
        near_bound: None,
        ..p.clone()
    };
    assert_eq!(inside.bound_warning(), None);
    // The report's JSON names the side in lower case.
    let json = serde_json::to_value(&p).unwrap();
    assert_eq!(json["near_bound"], "high");
    assert!(
        serde_json::to_value(&inside)
            .unwrap()
            .get("near_bound")
            .is_none()
    );
}
