//! Criterion bench of the overlapping Allan deviation at octave taus on 25 h of 100 Hz data
//! (9 million samples), the case `cargo xtask bench allan` compares with allantools.

use criterion::{Criterion, criterion_group, criterion_main};
use raig_models::allan::{AllanCurve, Deviation, ONE_SIGMA, Phase, TauSet};

fn oadev_octave_9m(c: &mut Criterion) {
    // A deterministic white-plus-walk series (an LCG keeps the bench free of RNG crates).
    let mut state: u64 = 42;
    let mut walk = 0.0;
    let rates: Vec<f64> = (0..9_000_000)
        .map(|_| {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let u = (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
            walk += 1e-5 * u;
            0.1 * u + walk
        })
        .collect();
    let mut group = c.benchmark_group("allan");
    group.sample_size(10);
    group.bench_function("oadev octave, 9M samples", |b| {
        b.iter(|| {
            let phase = Phase::from_rates(&rates, 0.01).expect("finite data");
            AllanCurve::compute(&phase, Deviation::Oadev, &TauSet::Octave, ONE_SIGMA)
                .expect("long enough")
        })
    });
    group.finish();
}

criterion_group!(benches, oadev_octave_9m);
criterion_main!(benches);
