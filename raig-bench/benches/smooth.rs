//! Criterion benches of the RAIG filter's offline passes (`cargo bench -p raig-bench --bench
//! smooth`): the forward pass that records the tape, fixed-interval and fixed-lag smoothing
//! and Viterbi, per frame, at n = 72 gyros and window 128 on the default grid, with the
//! zero-velocity and the learned motion model; and, printed first, the memory of
//! fixed-interval smoothing over an hour at 100 Hz.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use raig_core::{InitialConditions, MotionModel, RateFilter, RateGrid, Smoothing};
use raig_filters::WindowedForward;
use raig_filters::smooth::{bias_reestimation_bytes, fixed_interval_work_bytes};
use raig_models::{GaussianNoise, LearnedMotion, PrefilterWindow, RandomWalkBias, ZeroVelocity};

mod common;
use common::frames;

type Filter<M> = WindowedForward<GaussianNoise, RandomWalkBias, M, PrefilterWindow>;

fn filter<M: MotionModel>(n: usize, motion: M) -> Filter<M> {
    let mut filter = WindowedForward::new(
        RateGrid::default(),
        GaussianNoise::new(n, None),
        RandomWalkBias::new(n, 1.0, 5.0),
        motion,
        PrefilterWindow { len: 128 },
    );
    filter.enable_smoothing().unwrap();
    filter
        .reset(&InitialConditions::zero_bias(n, 0.04, 0.01))
        .unwrap();
    filter
}

/// The memory of fixed-interval smoothing over one hour at 100 Hz (360,000 frames of 72
/// gyros): the tape the forward pass keeps and the pass's working buffers, and the process's
/// peak resident size around it.
fn memory_of_an_hour() {
    let n = 72;
    let data = frames(n, 4000);
    let mut f = filter(n, ZeroVelocity { peak: 10.0 });
    let before = peak_rss_kib();
    let frames_per_hour = 360_000;
    for k in 0..frames_per_hour {
        f.step_full(
            &data[k % data.len()],
            &raig_core::StepContext::new(0.0, 0.01),
        );
    }
    let smoothed = f.smoothed(Smoothing::FixedInterval).unwrap();
    let tape = f.diagnostics()["smoothing_tape_bytes"];
    // One round of bias re-estimation (the default) on top of the pass's own buffers.
    let work =
        (fixed_interval_work_bytes(128) + bias_reestimation_bytes(frames_per_hour, 128)) as f64;
    let output = (smoothed.capacity() * size_of::<raig_core::RateEstimate>()) as f64;
    println!(
        "fixed-interval smoothing, 1 h at 100 Hz ({frames_per_hour} frames, n = {n}, window 128): \
         tape {:.1} MB + pass and bias re-estimation buffers {:.2} MB + estimates {:.1} MB = {:.1} MB \
         (peak resident size grew by {:.1} MB)",
        tape / 1e6,
        work / 1e6,
        output / 1e6,
        (tape + work + output) / 1e6,
        peak_rss_kib().saturating_sub(before) as f64 * 1024.0 / 1e6,
    );
}

/// The process's peak resident size (Linux `VmHWM`), KiB; 0 where unknown.
fn peak_rss_kib() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse().ok())
        })
        .unwrap_or(0)
}

fn passes_for<M: MotionModel>(c: &mut Criterion, name: &str, motion: impl Fn() -> M) {
    let n = 72;
    let steps = 20_000;
    let data = frames(n, steps);
    let mut group = c.benchmark_group(format!("hmm passes, {name}, n = 72, window 128"));
    group.throughput(Throughput::Elements(steps as u64));
    group.sample_size(10);
    group.bench_function("forward with tape", |b| {
        b.iter(|| {
            let mut f = filter(n, motion());
            for z in &data {
                std::hint::black_box(f.step_full(z, &raig_core::StepContext::new(0.0, 0.01)));
            }
        })
    });
    let mut f = filter(n, motion());
    for z in &data {
        f.step_full(z, &raig_core::StepContext::new(0.0, 0.01));
    }
    for smoothing in ["fixed-interval", "lag:1s", "viterbi"] {
        let mode: Smoothing = smoothing.parse().unwrap();
        group.bench_function(smoothing, |b| {
            b.iter(|| std::hint::black_box(f.smoothed(mode).unwrap()))
        });
    }
    group.finish();
}

fn passes(c: &mut Criterion) {
    memory_of_an_hour();
    passes_for(c, "zero-velocity", || ZeroVelocity { peak: 10.0 });
    let model = LearnedMotion::train(
        &common::servo_truth(3600.0),
        0.01,
        RateGrid::default(),
        1.0,
        2.0,
        "bench servo truth",
    )
    .unwrap();
    passes_for(c, "learned", || model.clone());
}

criterion_group!(benches, passes);
criterion_main!(benches);
