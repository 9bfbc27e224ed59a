//! Every filter learns its array's shape once (gyro count and sample period, from the build
//! context, or at the first reset of a filter made directly) and every later `reset` refuses
//! initial conditions of another shape with the typed `ResetError` the trait promises.

use raig_core::config::{BuildContext, FilterConfig};
use raig_core::{InitialConditions, ResetError};
use raig_filters::{
    CorrelationSpec, GainMode, HmmFilterConfig, KalmanFilterConfig, MeanFilter, MeanFilterConfig,
    OlcFilterConfig, ZuptMeanConfig,
};

/// Initial conditions for `n` gyros at `dt` with 400 frames of calibration residuals.
fn init(n: usize, dt: f64) -> InitialConditions {
    let mut state = 0x9E37_79B9_7F4A_7C15_u64;
    let residuals = (0..400 * n)
        .map(|_| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            0.1 * ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5)
        })
        .collect();
    InitialConditions {
        biases_dps: vec![0.1; n],
        noise_std_dps: vec![0.03; n],
        sample_period_s: dt,
        residuals_dps: residuals,
    }
}

fn configs() -> Vec<(&'static str, Box<dyn FilterConfig>)> {
    vec![
        ("mean", Box::new(MeanFilterConfig::default())),
        ("hmm", Box::new(HmmFilterConfig::default())),
        ("kalman", Box::new(KalmanFilterConfig::default())),
        (
            "kalman-empirical",
            Box::new(KalmanFilterConfig {
                correlation: CorrelationSpec::Empirical,
                ..KalmanFilterConfig::default()
            }),
        ),
        (
            "kalman-steady",
            Box::new(KalmanFilterConfig {
                gain: GainMode::SteadyState,
                ..KalmanFilterConfig::default()
            }),
        ),
        ("olc", Box::new(OlcFilterConfig::default())),
        ("zupt-mean", Box::new(ZuptMeanConfig::default())),
    ]
}

#[test]
fn every_built_filter_refuses_another_gyro_count_or_sample_period() {
    for (name, config) in configs() {
        let mut filter = config.build(&BuildContext::new(3, 0.01)).unwrap();
        filter
            .reset(&init(3, 0.01))
            .unwrap_or_else(|e| panic!("{name}: the matching shape was refused: {e}"));
        match filter.reset(&init(4, 0.01)) {
            Err(ResetError::GyroCount { expected, found }) => {
                assert_eq!((expected, found), (3, 4), "{name}");
            }
            other => panic!("{name}: 4 gyros into a 3-gyro filter gave {other:?}"),
        }
        match filter.reset(&init(3, 0.02)) {
            Err(ResetError::SamplePeriod {
                expected_s,
                found_s,
            }) => assert_eq!((expected_s, found_s), (0.01, 0.02), "{name}"),
            other => panic!("{name}: a 0.02-s calibration into a 0.01-s filter gave {other:?}"),
        }
        // A refused reset leaves the filter usable with the right shape.
        filter.reset(&init(3, 0.01)).unwrap();
        let rates = [0.1, 0.12, 0.08];
        let frame = raig_core::Frame {
            time_s: 0.0,
            rates_dps: &rates,
            truth_rate_dps: None,
            truth_heading_deg: None,
            inputs: &[],
        };
        assert!(filter.step(&frame, 0.01).rate_dps.is_finite(), "{name}");
    }
}

#[test]
fn a_filter_made_directly_learns_its_shape_at_the_first_reset() {
    let mut filter = MeanFilter::new(3);
    raig_core::RateFilter::reset(&mut filter, &init(3, 0.01)).unwrap();
    let err = raig_core::RateFilter::reset(&mut filter, &init(2, 0.01)).unwrap_err();
    assert!(
        matches!(
            err,
            ResetError::GyroCount {
                expected: 3,
                found: 2
            }
        ),
        "{err:?}"
    );
    let err = raig_core::RateFilter::reset(&mut filter, &init(3, 0.005)).unwrap_err();
    assert!(err.to_string().contains("0.005"), "{err}");
}
