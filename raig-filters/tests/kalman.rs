//! The Kalman filter against filterpy (golden file), against theory (1/sqrt(n) noise,
//! Bayard-Ploen's negative drift correlation, the steady-state gain), and its error messages.

use raig_core::config::{BuildContext, FilterConfig, from_toml_str};
use raig_core::{Frame, InitialConditions, RateFilter, ResetError};
use raig_filters::kalman::steady_state_gain_t;
use raig_filters::{
    CorrelationSpec, GainMode, KalmanAlgorithm, KalmanFilter, KalmanFilterConfig, KalmanModel,
    KalmanParams, MeanFilter, NoiseLevel,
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
        inputs: &[],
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
        noise_level: NoiseLevel::PerGyro,
        gain,
        freeze_tolerance: 1e-9,
        algorithm: KalmanAlgorithm::Auto,
    }
}

/// filterpy's `KalmanFilter` (same F = I, H, Q, R, x0, P0; files written by
/// `cargo xtask bench kalman --update-golden`) and raig agree to 1e-9 in every rate: per-gyro
/// noise levels (dense, the only algorithm that applies) and pooled ones (structured, chosen by
/// `auto`, and dense).
#[test]
fn time_varying_filter_matches_filterpy_golden_files() {
    use KalmanAlgorithm::{Dense, Structured};
    for (file, auto, algorithms) in [
        ("kalman-filterpy-golden.json", Dense, vec![Dense]),
        (
            "kalman-filterpy-golden-structured.json",
            Structured,
            vec![Structured, Dense],
        ),
    ] {
        let path = format!("{}/tests/data/{file}", env!("CARGO_MANIFEST_DIR"));
        let golden: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
        let model: KalmanModel = serde_json::from_value(golden["model"].clone()).unwrap();
        let readings: Vec<Vec<f64>> = serde_json::from_value(golden["readings"].clone()).unwrap();
        let expected: Vec<f64> = serde_json::from_value(golden["filterpy_rates"].clone()).unwrap();
        assert_eq!(model.n_gyros, 8);
        assert_eq!(readings.len(), expected.len());
        assert!(readings.len() >= 100);
        for algorithm in algorithms {
            let mut filter = KalmanFilter::new(
                params(0.0, 0.0, 0.0, GainMode::TimeVarying),
                model.n_gyros,
                model.dt_s,
            );
            filter.reset_from_model(&model).unwrap();
            // `auto` picks the algorithm the file is for.
            assert_eq!(filter.algorithm().0, auto, "{file}");
            let mut filter = KalmanFilter::new(
                KalmanParams {
                    algorithm,
                    ..params(0.0, 0.0, 0.0, GainMode::TimeVarying)
                },
                model.n_gyros,
                model.dt_s,
            );
            filter.reset_from_model(&model).unwrap();
            let mut worst = 0.0f64;
            for (z, want) in readings.iter().zip(&expected) {
                let got = filter.step(&frame(z), model.dt_s).rate_dps;
                worst = worst.max((got - want).abs() / want.abs().max(1.0));
            }
            assert_eq!(filter.algorithm().0, algorithm);
            assert!(
                worst <= 1e-9,
                "{file}, {algorithm:?}: largest relative difference {worst:e}"
            );
        }
    }
}

/// Step `filter` on zero readings until its gain changes by at most `tolerance` (relative,
/// largest entry) or `max_steps` pass: whether it settled, its gain, and its model's `Q` per
/// second and `R` as matrices.
fn settled_gain(
    filter: &mut KalmanFilter,
    n: usize,
    dt: f64,
    tolerance: f64,
    max_steps: usize,
) -> (bool, faer::Mat<f64>, faer::Mat<f64>, faer::Mat<f64>) {
    let zeros = vec![0.0; n];
    let mut previous = filter.gain_transposed();
    let mut converged = false;
    for _ in 0..max_steps {
        filter.step(&frame(&zeros), dt);
        let k = filter.gain_transposed();
        if (&k - &previous).norm_max() <= tolerance * k.norm_max() {
            converged = true;
            break;
        }
        previous = k;
    }
    let model = filter.model().unwrap();
    let d = n + 1;
    let q = faer::Mat::from_fn(d, d, |i, j| model.q_per_s[i * d + j]);
    let r = faer::Mat::from_fn(n, n, |i, j| model.r[i * n + j]);
    (converged, filter.gain_transposed(), q, r)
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
        let (converged, converged_gain, q, r) = settled_gain(&mut filter, n, dt, 1e-15, 200_000);
        assert!(converged, "n = {n}: the time-varying gain did not settle");
        let steady = steady_state_gain_t(&q, &r, dt).unwrap();
        let diff = (&steady - &converged_gain).norm_max();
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
        assert!((&k0 - &steady).norm_max() == 0.0);
    }
}

/// The steady-state gain in the regime of real arrays, where the rate's process noise is many
/// orders above the biases' (q_rate 1e4 (deg/s)^2/s against 1e-4 and 1e-6, n = 24 and 72): it
/// equals the gain the structured time-varying recursion converges to, to 1e-12 (solved in the
/// gyros' own coordinates it was off by 5e-9 and 4e-7), and one ulp more in one gyro's noise
/// variance moves it by less than 1e-12 (it moved it by 1e-7).
#[test]
fn the_steady_state_gain_is_well_conditioned_for_many_gyros_and_a_fast_rate() {
    for (n, q_bias) in [(24usize, 1e-4), (72, 1e-6)] {
        let dt = 0.016;
        let mut p = params(1e4, q_bias, -0.01, GainMode::TimeVarying);
        p.algorithm = KalmanAlgorithm::Structured;
        let mut filter = KalmanFilter::new(p, n, dt);
        filter
            .reset(&InitialConditions::zero_bias(n, 0.1, dt))
            .unwrap();
        let (converged, converged_gain, q, r) = settled_gain(&mut filter, n, dt, 1e-16, 100_000);
        assert!(converged, "n = {n}: the time-varying gain did not settle");
        let steady = steady_state_gain_t(&q, &r, dt).unwrap();
        let diff = (&steady - &converged_gain).norm_max() / converged_gain.norm_max();
        assert!(
            diff <= 1e-12,
            "n = {n}: gains differ by {diff:e} (relative)"
        );
        let mut r_up = r.clone();
        r_up[(1, 1)] = f64::from_bits(r_up[(1, 1)].to_bits() + 1);
        let moved = steady_state_gain_t(&q, &r_up, dt).unwrap();
        let change = (&moved - &steady).norm_max() / steady.norm_max();
        assert!(
            change <= 1e-12,
            "n = {n}: one ulp of R moved the gain by {change:e}"
        );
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

#[path = "support/structured_vs_dense.rs"]
mod structured_vs_dense;
use structured_vs_dense::{kalman_from_toml, structured_vs_dense};

/// Readings of a turning array: a sinusoidal rate, the biases of [`identical_gyros`] and
/// white noise.
fn turning_readings(n: usize, frames: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    (0..frames)
        .map(|k| {
            let rate = 30.0 * (k as f64 * 0.01).sin();
            (0..n)
                .map(|i| rate + 0.02 * (i as f64 - 1.5) + 0.05 * normal(&mut rng))
                .collect()
        })
        .collect()
}

/// Initial conditions with distinct biases and one noise level.
fn identical_gyros(n: usize) -> InitialConditions {
    InitialConditions {
        biases_dps: (0..n).map(|i| 0.02 * (i as f64 - 1.5)).collect(),
        ..InitialConditions::zero_bias(n, 0.05, 0.01)
    }
}

/// The structured recursion equals the dense Joseph form to 1e-9 (rate relative to 1 deg/s,
/// rate variance relative, and the full covariance at the end) at every one of 3000 steps of
/// uneven length, for n = 1, 2, 8, 72 and uniform correlations 0, -0.01 and 0.3, with the
/// default bias prior (R / frames), one `p_bias`, and the freeze mode. `p_rate = 1`: with the
/// default 1e4 the dense form itself is off by 2e-9 at n = 72 (next test).
#[test]
fn structured_equals_dense_for_uniform_correlations() {
    for n in [1usize, 2, 8, 72] {
        let readings = turning_readings(n, 3000, n as u64);
        for rho in [0.0, -0.01, 0.3] {
            if n > 1 && rho <= -1.0 / (n as f64 - 1.0) {
                continue;
            }
            for extra in ["", "p_bias_dps2 = 1e-4", "gain = \"freeze\""] {
                let config = format!(
                    "{extra}\np_rate = 1.0\nnoise_level = \"pooled\"\ncorrelation = {{ type = \"uniform\", rho = {rho} }}\nq_bias = 1e-6\nq_rate = 100.0"
                );
                let a = structured_vs_dense(&config, &identical_gyros(n), &readings, 0.01);
                assert_eq!(a.steps, 3000);
                assert!(
                    a.rate <= 1e-9 && a.variance <= 1e-9 && a.covariance <= 1e-9,
                    "n = {n}, rho = {rho}, {extra:?}: {a:?}"
                );
            }
        }
    }
}

/// Noise and drift with one empirical correlation (correlated calibration residuals) and the
/// default prior: structured equals dense as above.
#[test]
fn structured_equals_dense_for_an_empirical_correlation() {
    let n = 8;
    let frames = 400;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(11);
    let mut residuals = Vec::with_capacity(frames * n);
    for _ in 0..frames {
        let common = normal(&mut rng);
        for i in 0..n {
            residuals.push(0.05 * (normal(&mut rng) + 0.1 * (i as f64) * common));
        }
    }
    let init = InitialConditions {
        residuals_dps: residuals,
        ..identical_gyros(n)
    };
    let config = "noise_level = \"pooled\"\ncorrelation = { type = \"empirical\" }\nq_bias = 1e-6";
    let a = structured_vs_dense(config, &init, &turning_readings(n, 3000, 5), 0.01);
    assert!(
        a.rate <= 1e-9 && a.variance <= 1e-9 && a.covariance <= 1e-9,
        "{a:?}"
    );
}

/// With the default uninformative rate prior (`p_rate = 1e4 (deg/s)^2`) at n = 72, the first
/// update's rate has a closed form (uncorrelated gyros: inverse-variance weighting of
/// `z_k - b_k` with variance `p_bias + sigma^2`, against the prior). The structured recursion
/// gives it to 1e-14; the dense form's Cholesky factor of `S = p_rate 1 1^T + ...`
/// (condition number about `n p_rate / sigma^2 = 3e8`) loses about eight digits, which is why
/// the equivalence tests above use `p_rate = 1`.
#[test]
fn structured_is_exact_where_the_dense_form_loses_digits() {
    let n = 72;
    let readings = turning_readings(n, 1, n as u64);
    let init = identical_gyros(n);
    let dt = 0.01;
    let (p_rate, p_bias, sigma2) = (1e4 + 100.0 * dt, 1e-4 + 1e-6 * dt, 0.05f64 * 0.05);
    let weighted: f64 = (0..n)
        .map(|k| (readings[0][k] - init.biases_dps[k]) / (p_bias + sigma2))
        .sum();
    let exact = weighted / (1.0 / p_rate + n as f64 / (p_bias + sigma2));
    let mut errors = Vec::new();
    let config = "p_bias_dps2 = 1e-4\nnoise_level = \"pooled\"\nq_bias = 1e-6\nq_rate = 100.0\nfaults = { enabled = false }";
    for algorithm in [KalmanAlgorithm::Dense, KalmanAlgorithm::Structured] {
        let mut filter = kalman_from_toml(config, algorithm, &init);
        let rate = filter.step(&frame(&readings[0]), dt).rate_dps;
        errors.push((rate - exact).abs() / exact.abs());
    }
    let (dense, structured) = (errors[0], errors[1]);
    assert!(structured <= 1e-14, "structured: {structured:e}");
    assert!(dense <= 1e-7, "dense: {dense:e}");
    assert!(
        structured < dense,
        "dense {dense:e}, structured {structured:e}"
    );
}

/// Whether a covariance is symmetric to `symmetry` of its largest eigenvalue and positive
/// semi-definite to 1e-12 of it.
fn symmetric_psd(p: &faer::Mat<f64>, symmetry: f64) -> bool {
    let d = p.nrows();
    let eigen = p
        .as_ref()
        .self_adjoint_eigenvalues(faer::Side::Lower)
        .unwrap();
    let largest = eigen.iter().fold(0.0f64, |a, e| a.max(e.abs()));
    let asymmetry = (0..d)
        .flat_map(|i| (0..d).map(move |j| (i, j)))
        .map(|(i, j)| (p[(i, j)] - p[(j, i)]).abs())
        .fold(0.0f64, f64::max);
    let smallest = eigen.iter().fold(f64::INFINITY, |a, e| a.min(*e));
    asymmetry <= symmetry * largest && smallest >= -1e-12 * largest
}

/// 10^7 steps of uneven length (the default uninformative rate prior and random walks, rho =
/// -0.01): the structured covariance stays positive semi-definite at every step and its dense
/// form exactly symmetric and positive semi-definite at every millionth, as the dense Joseph
/// form stays positive semi-definite (n = 2, both run; its asymmetry, which it does not
/// remove, grows to about 1e-11 of its largest eigenvalue per million steps, so it is held to
/// 1e-9); the two rate variances still agree to 1e-9 at the end.
#[test]
fn covariances_stay_positive_semi_definite_over_ten_million_steps() {
    for (n, with_dense) in [(2usize, true), (72, false)] {
        let config = "noise_level = \"pooled\"\ncorrelation = { type = \"uniform\", rho = -0.01 }\nfaults = { enabled = false }";
        let make = |algorithm| kalman_from_toml(config, algorithm, &identical_gyros(n));
        let mut structured = make(KalmanAlgorithm::Structured);
        let mut dense = with_dense.then(|| make(KalmanAlgorithm::Dense));
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
        let mut z = vec![0.0; n];
        for k in 1..=10_000_000u64 {
            for v in z.iter_mut() {
                *v = 0.05 * normal(&mut rng);
            }
            let dt = if k % 7 == 0 { 0.02 } else { 0.01 };
            let rate = structured.step(&frame(&z), dt).rate_dps;
            assert!(rate.is_finite());
            assert!(
                structured.structured().unwrap().is_positive_semi_definite(),
                "n = {n}, step {k}"
            );
            if let Some(dense) = dense.as_mut() {
                dense.step(&frame(&z), dt);
            }
            if k % 1_000_000 == 0 {
                assert!(
                    symmetric_psd(&structured.covariance(), 0.0),
                    "n = {n}, step {k}"
                );
                if let Some(dense) = &dense {
                    assert!(symmetric_psd(&dense.covariance(), 1e-9), "dense, step {k}");
                }
            }
        }
        if let Some(dense) = &dense {
            let (a, b) = (dense.rate_variance(), structured.rate_variance());
            assert!((a - b).abs() <= 1e-9 * a, "rate variances {a} and {b}");
        }
    }
}

/// `algorithm = "structured"` on a model without the structure is refused, naming the key;
/// `auto` runs such a model dense and says why.
#[test]
fn structured_refusals_name_the_key() {
    let cases = [
        ("gain = \"steady-state\"\nnoise_level = \"pooled\"", "gain"),
        (
            "noise_level = \"pooled\"\ndrift_correlation = { type = \"uniform\", rho = 0.2 }",
            "drift_correlation",
        ),
        (
            "noise_level = \"pooled\"\nnoise_correlation = { type = \"uniform\", rho = 0.2 }",
            "noise_correlation",
        ),
        ("", "noise_level"),
        (
            "noise_level = \"pooled\"\ncorrelation = { type = \"empirical\" }\np_bias = 1e-4",
            "p_bias_dps2",
        ),
    ];
    for (keys, needle) in cases {
        let text = format!("type = \"kalman\"\nalgorithm = \"structured\"\n{keys}\n");
        let err = build(&text, 4)
            .err()
            .unwrap_or_else(|| panic!("{text} built"));
        assert!(
            err.contains(needle) && err.contains("structured"),
            "{text}: {err}"
        );
        let auto = text.replace("structured", "auto");
        assert!(build(&auto, 4).is_ok(), "{auto}");
    }
    // An empirical correlation that is singular (two gyros read the same noise).
    let n = 3;
    let mut init = identical_gyros(n);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(8);
    for _ in 0..200 {
        let (a, b) = (normal(&mut rng), normal(&mut rng));
        init.residuals_dps.extend([0.05 * a, 0.05 * a, 0.05 * b]);
    }
    let text = "type = \"kalman\"\nalgorithm = \"structured\"\nnoise_level = \"pooled\"\ncorrelation = { type = \"empirical\" }\n";
    let err = build(text, n)
        .unwrap()
        .reset(&init)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("not positive definite") && err.contains("`correlation`"),
        "{err}"
    );
    // A per-gyro noise level under `auto`: dense, with the reason.
    let mut filter = KalmanFilter::new(
        KalmanFilterConfig::default()
            .params(&BuildContext::new(2, 0.01))
            .unwrap(),
        2,
        0.01,
    );
    let mut per_gyro = identical_gyros(2);
    per_gyro.noise_std_dps = vec![0.05, 0.07];
    filter.reset(&per_gyro).unwrap();
    let (algorithm, why) = filter.algorithm();
    assert_eq!(algorithm, KalmanAlgorithm::Dense);
    assert!(why.unwrap().contains("not proportional to R"), "{why:?}");
    // An explicit structured request on such initial conditions is refused at reset.
    let mut explicit = KalmanFilterConfig {
        sigma_dps: None,
        noise_level: NoiseLevel::Pooled,
        algorithm: KalmanAlgorithm::Structured,
        ..KalmanFilterConfig::default()
    };
    explicit.p_bias_dps2 = None;
    let mut filter = KalmanFilter::new(
        explicit.params(&BuildContext::new(2, 0.01)).unwrap(),
        2,
        0.01,
    );
    filter.reset(&per_gyro).unwrap();
    assert_eq!(filter.algorithm().0, KalmanAlgorithm::Structured);
    let model = KalmanModel {
        r: vec![0.0025, 0.0, 0.0, 0.0049],
        ..filter.model().unwrap().clone()
    };
    let err = filter.reset_from_model(&model).unwrap_err().to_string();
    assert!(err.contains("algorithm = \"structured\""), "{err}");
}

/// A gyro that jumps by 3 deg/s half-way is left out by the fault monitor; the structured run
/// then continues dense from that step (the covariance carried over), and its rates stay
/// equal to a dense run's to 1e-9.
#[test]
fn a_left_out_gyro_switches_the_structured_run_to_dense() {
    let n = 8;
    let mut readings = turning_readings(n, 4000, 21);
    for z in &mut readings[2000..] {
        z[3] += 3.0;
    }
    let config =
        "p_rate = 1.0\nnoise_level = \"pooled\"\ncorrelation = { type = \"uniform\", rho = -0.01 }";
    let init = identical_gyros(n);
    let mut dense = kalman_from_toml(config, KalmanAlgorithm::Dense, &init);
    let mut auto = kalman_from_toml(config, KalmanAlgorithm::Auto, &init);
    let mut worst = 0.0f64;
    for z in &readings {
        let a = dense.step(&frame(z), 0.01).rate_dps;
        let b = auto.step(&frame(z), 0.01).rate_dps;
        worst = worst.max((a - b).abs() / a.abs().max(1.0));
    }
    let diagnostics = auto.diagnostics();
    let from = diagnostics.get("dense_from_step").copied();
    assert!(
        from.is_some_and(|k| k > 2000.0 && k < 2200.0),
        "{diagnostics:?}"
    );
    assert_eq!(auto.algorithm().0, KalmanAlgorithm::Dense);
    assert!(worst <= 1e-9, "{worst:e}");
}
