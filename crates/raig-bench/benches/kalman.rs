//! Criterion benches of one Kalman-filter step at n = 72 gyros (73 states, 72 measurements)
//! (`cargo bench -p raig-bench --bench kalman`): time-varying (Joseph form, diagonal and full
//! R) and steady-state.

use criterion::{Criterion, criterion_group, criterion_main};
use raig_core::{Frame, InitialConditions, RateFilter};
use raig_filters::{
    CorrelationSpec, GainMode, KalmanAlgorithm, KalmanFilter, KalmanParams, NoiseLevel,
};

mod common;
use common::frames;

fn params(gain: GainMode, rho: f64) -> KalmanParams {
    KalmanParams {
        sigma_dps: None,
        q_rate_dps2_per_s: 1e4,
        q_bias_dps2_per_s: 1.2e-8,
        p_rate_dps2: 1e4,
        p_bias_dps2: Some(1e-4),
        noise_correlation: CorrelationSpec::Uniform { rho },
        drift_correlation: CorrelationSpec::Uniform { rho },
        noise_level: NoiseLevel::PerGyro,
        gain,
        freeze_tolerance: 1e-9,
        algorithm: KalmanAlgorithm::Auto,
    }
}

fn bench_step(c: &mut Criterion, label: &str, gain: GainMode, rho: f64) {
    let n = 72;
    let data = frames(n, 4000);
    let mut filter = KalmanFilter::new(params(gain, rho), n, 0.01);
    filter
        .reset(&InitialConditions::zero_bias(n, 0.04, 0.01))
        .unwrap();
    let mut k = 0;
    c.bench_function(label, |b| {
        b.iter(|| {
            k = (k + 1) % data.len();
            let frame = Frame {
                time_s: 0.0,
                rates_dps: &data[k],
                truth_rate_dps: None,
                truth_heading_deg: None,
            };
            std::hint::black_box(filter.step(&frame, 0.01))
        })
    });
}

fn steps(c: &mut Criterion) {
    bench_step(
        c,
        "kalman time-varying step, n = 72, R diagonal",
        GainMode::TimeVarying,
        0.0,
    );
    bench_step(
        c,
        "kalman time-varying step, n = 72, R full (rho = -0.01)",
        GainMode::TimeVarying,
        -0.01,
    );
    bench_step(
        c,
        "kalman steady-state step, n = 72",
        GainMode::SteadyState,
        -0.01,
    );
}

criterion_group!(benches, steps);
criterion_main!(benches);
