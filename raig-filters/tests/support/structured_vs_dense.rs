//! The structured-against-dense Kalman comparison: one helper, included by path into the test
//! crates of raig-filters (synthetic arrays) and raig-cli (real and simulated calibrations).

use raig_core::config::{BuildContext, FilterConfig};
use raig_core::{Frame, InitialConditions, RateFilter};
use raig_filters::{KalmanAlgorithm, KalmanFilter, KalmanFilterConfig};

/// The largest differences found between the two algorithms over a run.
#[derive(Debug, Default)]
pub struct Agreement {
    /// Largest `|rate_s - rate_d| / max(|rate_d|, 1 deg/s)`.
    pub rate: f64,
    /// Largest `|var_s - var_d| / var_d` of the rate variance.
    pub variance: f64,
    /// Largest difference of the full covariances at the end, relative to its largest entry.
    pub covariance: f64,
    /// Steps compared.
    pub steps: usize,
}

/// The Kalman filter of `config_toml` (the keys of a `type = "kalman"` table, without `type`)
/// with `algorithm`, reset to `init` (its fault monitor as the config says).
pub fn kalman_from_toml(
    config_toml: &str,
    algorithm: KalmanAlgorithm,
    init: &InitialConditions,
) -> KalmanFilter {
    let n = init.n_gyros();
    let mut config: KalmanFilterConfig =
        toml::from_str(config_toml).expect("a kalman config table");
    config.validate().expect("a valid config");
    config.algorithm = algorithm;
    let params = config
        .params(&BuildContext::new(n, init.sample_period_s))
        .expect("valid parameters");
    let mut filter = KalmanFilter::new(params, n, init.sample_period_s)
        .with_faults(raig_filters::FaultMonitor::new(config.faults.clone(), None));
    filter.reset(init).expect("the filter starts");
    filter
}

/// Run the Kalman filter of `config_toml` (the keys of a `type = "kalman"` table, without `type`, `algorithm` and `faults`) with
/// `algorithm = "dense"` and `"structured"` side by side over `readings` (one `Vec` of rates
/// per frame, steps of `dt_s`, every third one 1.5 times longer) and compare them at every
/// step. Panics if the structured algorithm refuses the model.
pub fn structured_vs_dense(
    config_toml: &str,
    init: &InitialConditions,
    readings: &[Vec<f64>],
    dt_s: f64,
) -> Agreement {
    // The algorithms alone: no fault monitor (a left-out gyro sends a structured run dense,
    // which `a_left_out_gyro_switches_the_structured_run_to_dense` checks).
    let config_toml = format!("{config_toml}\nfaults = {{ enabled = false }}");
    let mut dense = kalman_from_toml(&config_toml, KalmanAlgorithm::Dense, init);
    let mut structured = kalman_from_toml(&config_toml, KalmanAlgorithm::Structured, init);
    assert_eq!(dense.algorithm().0, KalmanAlgorithm::Dense);
    assert_eq!(structured.algorithm().0, KalmanAlgorithm::Structured);
    let mut agreement = Agreement::default();
    for (k, z) in readings.iter().enumerate() {
        let frame = Frame {
            time_s: 0.0,
            rates_dps: z,
            truth_rate_dps: None,
            truth_heading_deg: None,
            inputs: &[],
        };
        let dt = if k % 3 == 2 { 1.5 * dt_s } else { dt_s };
        let d = dense.step(&frame, dt).rate_dps;
        let s = structured.step(&frame, dt).rate_dps;
        agreement.rate = agreement.rate.max((s - d).abs() / d.abs().max(1.0));
        let (vd, vs) = (dense.rate_variance(), structured.rate_variance());
        agreement.variance = agreement.variance.max((vs - vd).abs() / vd);
        agreement.steps += 1;
    }
    let (pd, ps) = (dense.covariance(), structured.covariance());
    agreement.covariance = (&pd - &ps).norm_max() / pd.norm_max();
    assert_eq!(structured.algorithm().0, KalmanAlgorithm::Structured);
    agreement
}
