//! The invariant "a filter step never allocates", checked with allocation-counter's counting
//! allocator (a dev-dependency only) for every built-in filter, after `reset`, over many steps.

use raig_core::config::{BuildContext, FilterConfig};
use raig_core::{Frame, InitialConditions};

#[test]
fn no_filter_step_allocates() {
    let n = 24;
    let configs: Vec<(&str, Box<dyn FilterConfig>)> = vec![
        ("mean", Box::new(raig_filters::MeanFilterConfig::default())),
        ("hmm", Box::new(raig_filters::HmmFilterConfig::default())),
        (
            "hmm-still",
            Box::new(raig_filters::HmmFilterConfig {
                motion: Box::new(raig_models::StillOrMovingConfig::default()),
                ..raig_filters::HmmFilterConfig::default()
            }),
        ),
        (
            "kalman",
            Box::new(raig_filters::KalmanFilterConfig::uniform(-0.01)),
        ),
        (
            "kalman-dense",
            Box::new(raig_filters::KalmanFilterConfig {
                algorithm: raig_filters::KalmanAlgorithm::Dense,
                ..raig_filters::KalmanFilterConfig::uniform(-0.01)
            }),
        ),
        (
            "kalman-structured-empirical",
            Box::new(raig_filters::KalmanFilterConfig {
                algorithm: raig_filters::KalmanAlgorithm::Structured,
                noise_level: raig_filters::NoiseLevel::Pooled,
                correlation: raig_filters::CorrelationSpec::Empirical,
                ..raig_filters::KalmanFilterConfig::default()
            }),
        ),
        (
            "kalman-steady",
            Box::new(raig_filters::KalmanFilterConfig {
                gain: raig_filters::GainMode::SteadyState,
                ..raig_filters::KalmanFilterConfig::default()
            }),
        ),
        ("olc", Box::new(raig_filters::OlcFilterConfig::default())),
        (
            "zupt-mean",
            Box::new(raig_filters::ZuptMeanConfig::default()),
        ),
    ];
    let mut state = 11u64;
    let mut noise = move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 0.1
    };
    let init = InitialConditions {
        residuals_dps: (0..200 * n).map(|_| noise()).collect(),
        ..InitialConditions::zero_bias(n, 0.03, 0.01)
    };
    let frames: Vec<Vec<f64>> = (0..300)
        .map(|k| {
            let rate = if (k / 50) % 2 == 0 { 0.0 } else { 15.0 };
            (0..n).map(|_| rate + noise()).collect()
        })
        .collect();
    fn frame(z: &[f64]) -> Frame<'_> {
        Frame {
            time_s: 0.0,
            rates_dps: z,
            truth_rate_dps: None,
            truth_heading_deg: None,
            inputs: &[],
        }
    }
    // The counter sees allocations at all.
    let probe = allocation_counter::measure(|| {
        std::hint::black_box(vec![1u8; 10]);
    });
    assert!(probe.count_total > 0);
    for (name, config) in configs {
        let mut filter = config.build(&BuildContext::new(n, 0.01)).unwrap();
        filter.reset(&init).unwrap();
        // Warm up (lazily sized buffers may be made on the first step).
        let _ = filter.step(&frame(&frames[0]), 0.01);
        let mut sum = 0.0;
        let info = allocation_counter::measure(|| {
            for z in &frames[1..] {
                sum += filter.step(&frame(z), 0.01).rate_dps;
            }
        });
        assert!(sum.is_finite());
        assert_eq!(
            info.count_total, 0,
            "{name}: {} allocations in 299 steps",
            info.count_total
        );
    }
}
