//! The Kalman filter against filterpy (golden file), against theory (1/sqrt(n) noise,
//! Bayard-Ploen's negative drift correlation, the steady-state gain), and its error messages.

use raig_core::config::{BuildContext, FilterConfig, from_toml_str};
use raig_core::{Frame, InitialConditions, RateFilter, ResetError};
use raig_filters::kalman::steady_state_gain_t;
use raig_filters::{
    CorrelationSpec, GainMode, KalmanFilter, KalmanFilterConfig, KalmanModel, KalmanParams,
    MeanFilter,
};
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;
use rand_distr::{Distribution, StandardNormal};

fn frame(rates: &[f64]) -> Frame<'_> {
    Frame {
        time_s: 0.0,
        rates_dps: rates,
        truth_rate_dps: None,
        truth_heading_deg: None,
    }
}

fn params(q_rate: f64, q_bias: f64, rho: f64, gain: GainMode) -> KalmanParams {
    KalmanParams {
        sigma_dps: None,
        q_rate_dps2_per_s: q_rate,
        q_bias_dps2_per_s: q_bias,
        p_rate_dps2: 1e4,
        p_bias_dps2: Some(1e-6),
        noise_correlation: CorrelationSpec::Uniform { rho },
        drift_correlation: CorrelationSpec::Uniform { rho },
        gain,
        freeze_tolerance: 1e-9,
    }
}

/// filterpy's `KalmanFilter` (same F = I, H, Q, R, x0, P0; file written by
/// `cargo xtask bench kalman --update-golden`) and raig agree to 1e-9 in every rate.
#[test]
fn time_varying_filter_matches_filterpy_golden_file() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/kalman-filterpy-golden.json"
    );
    let golden: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let model: KalmanModel = serde_json::from_value(golden["model"].clone()).unwrap();
    let readings: Vec<Vec<f64>> = serde_json::from_value(golden["readings"].clone()).unwrap();
    let expected: Vec<f64> = serde_json::from_value(golden["filterpy_rates"].clone()).unwrap();
    assert_eq!(model.n_gyros, 8);
    assert_eq!(readings.len(), expected.len());
    assert!(readings.len() >= 100);
    let mut filter = KalmanFilter::new(
        params(0.0, 0.0, 0.0, GainMode::TimeVarying),
        model.n_gyros,
        model.dt_s,
    );
    filter.reset_from_model(&model).unwrap();
    let mut worst = 0.0f64;
    for (z, want) in readings.iter().zip(&expected) {
        let got = filter.step(&frame(z), model.dt_s).rate_dps;
        worst = worst.max((got - want).abs() / want.abs().max(1.0));
    }
    assert!(worst <= 1e-9, "largest relative difference {worst:e}");
}

/// Run the time-varying filter on zero data until its gain stops changing; the result equals
/// the gain solved from the Riccati equation.
#[test]
fn steady_state_gain_equals_the_converged_time_varying_gain() {
    for (n, rho) in [(1usize, 0.0), (4, -0.1), (6, 0.3)] {
        let dt = 0.01;
        let mut filter = KalmanFilter::new(params(1.0, 1e-3, rho, GainMode::TimeVarying), n, dt);
        filter
            .reset(&InitialConditions::zero_bias(n, 0.05, dt))
            .unwrap();
        let zeros = vec![0.0; n];
        let mut previous = filter.gain_transposed().clone();
        let mut converged = false;
        for _ in 0..200_000 {
            filter.step(&frame(&zeros), dt);
            let k = filter.gain_transposed();
            let change = (k - &previous).norm_max();
            if change <= 1e-15 * k.norm_max() {
                converged = true;
                break;
            }
            previous = k.clone();
        }
        assert!(converged, "n = {n}: the time-varying gain did not settle");
        let model = filter.model().unwrap();
        let d = n + 1;
        let q = faer::Mat::from_fn(d, d, |i, j| model.q_per_s[i * d + j]);
        let r = faer::Mat::from_fn(n, n, |i, j| model.r[i * n + j]);
        let steady = steady_state_gain_t(&q, &r, dt).unwrap();
        let diff = (&steady - filter.gain_transposed()).norm_max();
        assert!(
            diff <= 1e-9 * steady.norm_max(),
            "n = {n}, rho = {rho}: gains differ by {diff:e}"
        );
        // The steady-state filter gives the same estimates as the converged one from here on.
        let mut steady_filter =
            KalmanFilter::new(params(1.0, 1e-3, rho, GainMode::SteadyState), n, dt);
        steady_filter
            .reset(&InitialConditions::zero_bias(n, 0.05, dt))
            .unwrap();
        let k0 = steady_filter.gain_transposed();
        assert!((k0 - &steady).norm_max() == 0.0);
    }
}

/// The freeze switch stops updating the covariance once the gain has converged.
#[test]
fn freeze_mode_freezes_once_converged() {
    let n = 3;
    let dt = 0.01;
    let mut filter = KalmanFilter::new(params(1.0, 1e-3, 0.0, GainMode::Freeze), n, dt);
    filter
        .reset(&InitialConditions::zero_bias(n, 0.05, dt))
        .unwrap();
    let zeros = vec![0.0; n];
    for _ in 0..20_000 {
        filter.step(&frame(&zeros), dt);
    }
    let frozen = filter.diagnostics()["frozen_at_step"];
    assert!(frozen > 10.0 && frozen < 20_000.0, "{frozen}");
}

fn normal(rng: &mut Xoshiro256PlusPlus) -> f64 {
    StandardNormal.sample(rng)
}

/// n identical, uncorrelated gyros on a still platform with white noise only: the standard
/// deviation of the estimate falls as 1/sqrt(n), within 5%.
#[test]
fn noise_falls_as_one_over_sqrt_n() {
    let sigma = 0.1;
    let dt = 0.01;
    let steps = 40_000;
    let spread = |n: usize| -> f64 {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(n as u64);
        let mut filter = KalmanFilter::new(params(1e4, 1e-12, 0.0, GainMode::TimeVarying), n, dt);
        filter
            .reset(&InitialConditions::zero_bias(n, sigma, dt))
            .unwrap();
        let mut z = vec![0.0; n];
        let mut sum_sq = 0.0;
        for k in 0..steps {
            z.iter_mut().for_each(|v| *v = sigma * normal(&mut rng));
            let rate = filter.step(&frame(&z), dt).rate_dps;
            if k >= 100 {
                sum_sq += rate * rate;
            }
        }
        (sum_sq / (steps - 100) as f64).sqrt()
    };
    let single = spread(1);
    approx::assert_relative_eq!(single, sigma, max_relative = 0.02);
    for n in [2usize, 4, 9, 16] {
        let ratio = spread(n) / single;
        let expected = 1.0 / (n as f64).sqrt();
        eprintln!("n = {n}: noise ratio {ratio:.4}, 1/sqrt(n) = {expected:.4}");
        assert!(
            (ratio / expected - 1.0).abs() < 0.05,
            "n = {n}: ratio {ratio:.4}, 1/sqrt(n) = {expected:.4}"
        );
    }
}

/// Heading drift of a still platform whose biases random-walk with correlation `rho_true`,
/// filtered by the Kalman filter with drift correlation `rho_model` (or, for `None`, by the
/// mean filter); RMS over `runs` of the heading after `seconds`.
fn drift_rms(n: usize, rho_true: f64, rho_model: Option<f64>, runs: usize, seconds: f64) -> f64 {
    let dt = 0.01;
    let q_bias = 1e-4;
    let sigma = 0.02;
    let steps = (seconds / dt) as usize;
    // Cholesky factor of the uniform correlation, for correlated increments.
    let c = faer::Mat::from_fn(n, n, |i, j| if i == j { 1.0 } else { rho_true });
    let l = c.as_ref().llt(faer::Side::Lower).unwrap().L().to_owned();
    let mut total = 0.0;
    for run in 0..runs {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1000 + run as u64);
        let mut filter: Box<dyn RateFilter> = match rho_model {
            Some(rho) => {
                let mut p = params(1e4, q_bias, rho, GainMode::TimeVarying);
                p.noise_correlation = CorrelationSpec::Uniform { rho: 0.0 };
                Box::new(KalmanFilter::new(p, n, dt))
            }
            None => Box::new(MeanFilter::new(n)),
        };
        filter
            .reset(&InitialConditions::zero_bias(n, sigma, dt))
            .unwrap();
        let mut bias = vec![0.0; n];
        let mut xi = vec![0.0; n];
        let mut z = vec![0.0; n];
        let mut heading = 0.0;
        for _ in 0..steps {
            xi.iter_mut().for_each(|v| *v = normal(&mut rng));
            for i in 0..n {
                let step: f64 = (0..=i).map(|j| l[(i, j)] * xi[j]).sum();
                bias[i] += (q_bias * dt).sqrt() * step;
                z[i] = bias[i] + sigma * normal(&mut rng);
            }
            heading += filter.step(&frame(&z), dt).rate_dps * dt;
        }
        total += heading * heading;
    }
    (total / runs as f64).sqrt()
}

/// Bayard and Ploen: with independent drift, n gyros cut the drift by 1/sqrt(n); as the drift
/// correlation approaches -1/(n-1) (for n = 2, -1) and the filter models it, the drift falls
/// far below 1/sqrt(n). 40 runs of 100 s; the tolerances cover the Monte-Carlo spread
/// (about 11% for 40 runs).
#[test]
fn negative_drift_correlation_beats_sqrt_n() {
    let runs = 40;
    let seconds = 100.0;
    let single = drift_rms(1, 0.0, None, runs, seconds);
    let independent = drift_rms(2, 0.0, Some(0.0), runs, seconds) / single;
    assert!(
        (independent / std::f64::consts::FRAC_1_SQRT_2 - 1.0).abs() < 0.25,
        "independent drift: ratio {independent:.3}, 1/sqrt(2) = 0.707"
    );
    let anti = drift_rms(2, -0.99, Some(-0.99), runs, seconds) / single;
    eprintln!(
        "drift after {seconds} s over {runs} runs, relative to one gyro: independent {independent:.3}, rho = -0.99 {anti:.3} (1/sqrt(2) = 0.707)"
    );
    assert!(
        anti < 0.25 * std::f64::consts::FRAC_1_SQRT_2,
        "rho = -0.99: ratio {anti:.3}, expected far below 1/sqrt(2)"
    );
}

fn build(config_toml: &str, n: usize) -> Result<Box<dyn RateFilter>, String> {
    let config: Box<dyn FilterConfig> =
        from_toml_str(config_toml, "k.toml").map_err(|e| e.to_string())?;
    config
        .build(&BuildContext::new(n, 0.01))
        .map_err(|e| e.to_string())
}

#[test]
fn bad_parameters_get_errors_naming_the_key() {
    let cases = [
        (
            "type = \"kalman\"\nq_bias_dps2_per_s = -1.0\n",
            4,
            "q_bias_dps2_per_s",
        ),
        (
            "type = \"kalman\"\nq_rate_dps2_per_s = 0.0\n",
            4,
            "q_rate_dps2_per_s",
        ),
        ("type = \"kalman\"\np_rate_dps2 = -3.0\n", 4, "p_rate_dps2"),
        ("type = \"kalman\"\nsigma_dps = 0.0\n", 4, "sigma_dps"),
        (
            "type = \"kalman\"\ncorrelation = { type = \"uniform\", rho = -0.3 }\n",
            5,
            "correlation.rho",
        ),
        (
            "type = \"kalman\"\nnoise_correlation = { type = \"uniform\", rho = 1.0 }\n",
            3,
            "noise_correlation.rho",
        ),
        (
            "type = \"kalman\"\n[motion]\ntype = \"zero-velocity\"\n",
            3,
            "zero-velocity",
        ),
        ("type = \"kalman\"\ngain = \"sometimes\"\n", 3, "sometimes"),
        ("type = \"kalman\"\nrho = 0.1\n", 3, "rho"),
    ];
    for (text, n, needle) in cases {
        let err = build(text, n)
            .err()
            .unwrap_or_else(|| panic!("{text} built"));
        assert!(err.contains(needle), "{text}: {err}");
    }
    // The boundary itself: -1/(n-1) is refused, just inside is accepted.
    assert!(
        build(
            "type = \"kalman\"\ncorrelation = { type = \"uniform\", rho = -0.25 }\n",
            5
        )
        .is_err()
    );
    assert!(
        build(
            "type = \"kalman\"\ncorrelation = { type = \"uniform\", rho = -0.2499 }\n",
            5
        )
        .is_ok()
    );
}

#[test]
fn empirical_correlation_needs_enough_calibration_frames() {
    let n = 6;
    let mut filter = build(
        "type = \"kalman\"\ncorrelation = { type = \"empirical\" }\n",
        n,
    )
    .unwrap();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
    let mut init = InitialConditions::zero_bias(n, 0.05, 0.01);
    init.residuals_dps = (0..5 * n).map(|_| 0.05 * normal(&mut rng)).collect();
    let err = filter.reset(&init).unwrap_err();
    assert!(
        matches!(err, ResetError::TooFewFrames { found: 5, .. }),
        "{err}"
    );
    assert!(err.to_string().contains("calibration"), "{err}");
    init.residuals_dps = (0..500 * n).map(|_| 0.05 * normal(&mut rng)).collect();
    filter.reset(&init).unwrap();
    let z = vec![0.01; n];
    assert!(filter.step(&frame(&z), 0.01).rate_dps.is_finite());
    // A zero noise level from a constant calibration is refused, not divided by.
    let mut flat = InitialConditions::zero_bias(n, 0.0, 0.01);
    flat.residuals_dps = vec![0.0; 500 * n];
    let mut uniform = build("type = \"kalman\"\n", n).unwrap();
    let err = uniform.reset(&flat).unwrap_err();
    assert!(err.to_string().contains("sigma"), "{err}");
}

#[test]
fn config_round_trips_and_names_its_models() {
    let config: Box<dyn FilterConfig> = Box::new(KalmanFilterConfig::uniform(-0.01));
    let text = raig_core::config::to_toml_string(&config).unwrap();
    assert!(text.contains("type = \"kalman\""), "{text}");
    assert!(text.contains("rho = -0.01"), "{text}");
    let back: Box<dyn FilterConfig> = from_toml_str(&text, "<test>").unwrap();
    assert_eq!(raig_core::config::to_toml_string(&back).unwrap(), text);
}

/// `--set` overrides: plain keys find their table, `type` starts a kind afresh, ambiguity and
/// unknown keys are errors naming the key.
#[test]
fn overrides_reach_nested_keys_and_refuse_ambiguity() {
    use raig_core::config::{apply_overrides, to_toml_string};
    let base: Box<dyn FilterConfig> = Box::new(KalmanFilterConfig::default());
    let set = |items: &[&str]| {
        apply_overrides(
            &base,
            &items.iter().map(|s| s.to_string()).collect::<Vec<_>>(),
        )
    };
    let text =
        to_toml_string(&set(&["rho=-0.01", "q_bias=2e-8", "gain=steady-state"]).unwrap()).unwrap();
    assert!(text.contains("rho = -0.01"), "{text}");
    assert!(
        text.contains("q_bias_dps2_per_s = 2e-8") || text.contains("0.00000002"),
        "{text}"
    );
    assert!(text.contains("gain = \"steady-state\""), "{text}");
    let text = to_toml_string(&set(&["correlation.type=empirical"]).unwrap()).unwrap();
    assert!(text.contains("type = \"empirical\""), "{text}");
    assert!(!text.contains("rho"), "{text}");
    let err = set(&["wobble=1"]).unwrap_err().to_string();
    assert!(err.contains("wobble"), "{err}");
    let err = set(&["gain=sometimes"]).unwrap_err().to_string();
    assert!(err.contains("sometimes"), "{err}");
    let err = set(&["rho"]).unwrap_err().to_string();
    assert!(err.contains("key=value"), "{err}");
    let both: Box<dyn FilterConfig> = Box::new(KalmanFilterConfig {
        noise_correlation: Some(CorrelationSpec::Uniform { rho: 0.1 }),
        ..KalmanFilterConfig::default()
    });
    let err = apply_overrides(&both, &["rho=0.2".to_string()])
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("correlation.rho") && err.contains("noise_correlation.rho"),
        "{err}"
    );
    let err = apply_overrides(&both, &["correlation.rho=-2".to_string()])
        .unwrap_err()
        .to_string();
    assert!(err.contains("correlation.rho"), "{err}");
}
