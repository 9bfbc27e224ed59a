//! Criterion benches of one Kalman-filter step at n = 72 gyros (73 states, 72 measurements)
//! (`cargo bench -p raig-bench --bench kalman`): time-varying dense (Joseph form, diagonal and
//! full R), time-varying structured (uniform and empirical correlation: the same filter in
//! O(n)), and steady-state; without the fault monitor, as filterpy runs it.

use criterion::{Criterion, criterion_group, criterion_main};
use raig_core::{Frame, InitialConditions, RateFilter};
use raig_filters::{
    CorrelationSpec, GainMode, KalmanAlgorithm, KalmanFilter, KalmanParams, NoiseLevel,
};

mod common;
use common::{frames, uniform};

fn params(
    gain: GainMode,
    correlation: CorrelationSpec,
    algorithm: KalmanAlgorithm,
) -> KalmanParams {
    KalmanParams {
        sigma_dps: None,
        q_rate_dps2_per_s: 1e4,
        q_bias_dps2_per_s: 1.2e-8,
        p_rate_dps2: 1e4,
        p_bias_dps2: None,
        noise_level: NoiseLevel::Pooled,
        noise_correlation: correlation.clone(),
        drift_correlation: correlation,
        gain,
        freeze_tolerance: 1e-9,
        algorithm,
    }
}

fn bench_step(c: &mut Criterion, label: &str, params: KalmanParams) {
    let n = 72;
    let data = frames(n, 4000);
    let mut filter = KalmanFilter::new(params.clone(), n, 0.01);
    // A calibration of 2000 frames of pseudo-noise, for the empirical correlation.
    let mut next = uniform(9);
    let init = InitialConditions {
        residuals_dps: (0..2000 * n).map(|_| 0.12 * (next() - 0.5)).collect(),
        ..InitialConditions::zero_bias(n, 0.04, 0.01)
    };
    filter.reset(&init).unwrap();
    if params.gain != GainMode::SteadyState {
        assert_eq!(filter.algorithm().0, params.algorithm, "{label}");
    }
    let mut k = 0;
    c.bench_function(label, |b| {
        b.iter(|| {
            k = (k + 1) % data.len();
            let frame = Frame {
                time_s: 0.0,
                rates_dps: &data[k],
                truth_rate_dps: None,
                truth_heading_deg: None,
                inputs: &[],
            };
            std::hint::black_box(filter.step(&frame, 0.01))
        })
    });
}

fn steps(c: &mut Criterion) {
    let uniform = |rho| CorrelationSpec::Uniform { rho };
    use GainMode::{SteadyState, TimeVarying};
    use KalmanAlgorithm::{Dense, Structured};
    bench_step(
        c,
        "kalman time-varying step, n = 72, dense, R diagonal",
        params(TimeVarying, uniform(0.0), Dense),
    );
    bench_step(
        c,
        "kalman time-varying step, n = 72, dense, R full (rho = -0.01)",
        params(TimeVarying, uniform(-0.01), Dense),
    );
    bench_step(
        c,
        "kalman time-varying step, n = 72, structured, rho = -0.01",
        params(TimeVarying, uniform(-0.01), Structured),
    );
    bench_step(
        c,
        "kalman time-varying step, n = 72, structured, empirical C",
        params(TimeVarying, CorrelationSpec::Empirical, Structured),
    );
    bench_step(
        c,
        "kalman steady-state step, n = 72",
        params(SteadyState, uniform(-0.01), Dense),
    );
}

criterion_group!(benches, steps);
criterion_main!(benches);
