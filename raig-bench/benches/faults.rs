//! Criterion bench of the fault monitor's check of one frame at n = 72 gyros
//! (`cargo bench -p raig-bench --bench faults`): the cost every configured filter adds per
//! frame when fault handling is on (the default), and the counting-only check when it is off.

use criterion::{Criterion, criterion_group, criterion_main};
use raig_core::InitialConditions;
use raig_filters::{FaultConfig, FaultMonitor};

mod common;
use common::frames;

fn bench_check(c: &mut Criterion, label: &str, enabled: bool) {
    let n = 72;
    let data = frames(n, 4000);
    let biases = vec![0.0; n];
    let config = FaultConfig {
        enabled,
        ..FaultConfig::default()
    };
    let mut monitor = FaultMonitor::new(config, Some(2000.0));
    monitor.reset(&InitialConditions::zero_bias(n, 0.04, 0.01));
    let mut k = 0;
    c.bench_function(label, |b| {
        b.iter(|| {
            k = (k + 1) % data.len();
            std::hint::black_box(monitor.check(&data[k], &biases, 0.01))
        })
    });
}

fn checks(c: &mut Criterion) {
    bench_check(c, "fault monitor check, n = 72, enabled", true);
    bench_check(c, "fault monitor check, n = 72, disabled", false);
}

criterion_group!(benches, checks);
criterion_main!(benches);
