//! Criterion benches of one RAIG-filter step at n = 72 gyros, window 128, on the default grid
//! (`cargo bench -p raig-bench --bench hmm`): the zero-velocity model (target 1 us) and the
//! learned model (target 5 us), trained here on a servo-like truth of still dwells and
//! constant-acceleration moves.

use criterion::{Criterion, criterion_group, criterion_main};
use raig_core::{InitialConditions, RateFilter, RateGrid};
use raig_filters::WindowedForward;
use raig_models::{GaussianNoise, LearnedMotion, PrefilterWindow, RandomWalkBias, ZeroVelocity};

mod common;
use common::frames;

fn step_zero_velocity(c: &mut Criterion) {
    let n = 72;
    let data = frames(n, 4000);
    let mut filter = WindowedForward::new(
        RateGrid::default(),
        GaussianNoise::new(n, None),
        RandomWalkBias::new(n, 1.0, 5.0),
        ZeroVelocity { peak: 10.0 },
        PrefilterWindow { len: 128 },
    );
    filter
        .reset(&InitialConditions::zero_bias(n, 0.04, 0.01))
        .unwrap();
    let mut k = 0;
    c.bench_function("hmm step, zero-velocity, n = 72, window 128", |b| {
        b.iter(|| {
            k = (k + 1) % data.len();
            std::hint::black_box(
                filter.step_full(&data[k], &raig_core::StepContext::new(0.0, 0.01)),
            )
        })
    });
}

fn step_learned(c: &mut Criterion) {
    let n = 72;
    let data = frames(n, 4000);
    let model = LearnedMotion::train(
        &common::servo_truth(3600.0),
        0.01,
        RateGrid::default(),
        1.0,
        2.0,
        "bench servo truth",
    )
    .unwrap();
    let mut filter = WindowedForward::new(
        RateGrid::default(),
        GaussianNoise::new(n, None),
        RandomWalkBias::new(n, 1.0, 5.0),
        model,
        PrefilterWindow { len: 128 },
    );
    filter
        .reset(&InitialConditions::zero_bias(n, 0.04, 0.01))
        .unwrap();
    let mut k = 0;
    c.bench_function("hmm step, learned, n = 72, window 128", |b| {
        b.iter(|| {
            k = (k + 1) % data.len();
            std::hint::black_box(
                filter.step_full(&data[k], &raig_core::StepContext::new(0.0, 0.01)),
            )
        })
    });
}

criterion_group!(benches, step_zero_velocity, step_learned);
criterion_main!(benches);
