//! The fuzz harness for a bounded time in CI (20 s; `cargo xtask fuzz --minutes N` runs it for
//! longer): mutated CSV and TOML inputs and arbitrary frames give errors, never panics, and no
//! filter emits a non-finite rate.

use std::time::Duration;

#[test]
fn fuzzed_inputs_never_panic_and_filters_stay_finite() {
    let report = raig_fuzz::run(Duration::from_secs(20), 20261216);
    println!("{} inputs, {:?} per target", report.total(), report.cases);
    assert!(report.cases.iter().all(|c| *c > 100), "{:?}", report.cases);
    assert!(report.failures.is_empty(), "{:#?}", report.failures);
}

/// The cases a 30-minute run from seed 36 found (`cargo xtask fuzz --minutes 30 --seed 36`):
/// frames whose gain regression learnt a tiny positive gain, which the mean and zero-rate-gated
/// filters divided by until their estimates overflowed. Each replays finite now.
#[test]
fn the_cases_a_long_run_found_stay_finite() {
    for case in [2385233, 2896273, 5919813, 9586688, 9899593, 24957493] {
        let report = raig_fuzz::replay(36, case);
        assert_eq!(report.total(), 1, "case {case}");
        assert!(
            report.failures.is_empty(),
            "case {case}: {:#?}",
            report.failures
        );
    }
}
