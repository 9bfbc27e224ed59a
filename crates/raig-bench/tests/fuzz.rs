//! The fuzz harness for a bounded time in CI (20 s; `cargo xtask fuzz --minutes N` runs it for
//! longer): mutated CSV and TOML inputs and arbitrary frames give errors, never panics, and no
//! filter emits a non-finite rate.

use std::time::Duration;

#[test]
fn fuzzed_inputs_never_panic_and_filters_stay_finite() {
    let report = raig_bench::fuzz::run(Duration::from_secs(20), 20261216);
    println!("{} inputs, {:?} per target", report.total(), report.cases);
    assert!(report.cases.iter().all(|c| *c > 100), "{:?}", report.cases);
    assert!(report.failures.is_empty(), "{:#?}", report.failures);
}
