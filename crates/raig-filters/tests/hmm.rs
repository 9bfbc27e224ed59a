//! Exactness of the windowed forward algorithm: with a full-grid window on a small grid it
//! equals a plain dense forward algorithm written here independently; posteriors sum to 1; with
//! the uninformative model and Gaussian noise the MAP is the mean of the gyros; bad configs
//! name their key.

use raig_core::config::{BuildContext, FilterConfig, from_toml_str};
use raig_core::{Frame, InitialConditions, RateFilter, RateGrid};
use raig_filters::{HmmFilterConfig, WindowedForward};
use raig_models::{
    CalibratedBias, FullGrid, GaussianNoise, PrefilterWindow, Uninformative, ZeroVelocity,
};

/// Deterministic readings: a slow sine plus pseudo-noise, per gyro.
fn readings(steps: usize, n: usize) -> Vec<Vec<f64>> {
    let mut state: u64 = 99;
    (0..steps)
        .map(|k| {
            (0..n)
                .map(|_| {
                    state = state
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    let u = (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
                    0.3 * (k as f64 * 0.05).sin() + 0.2 * u
                })
                .collect()
        })
        .collect()
}

/// The dense forward recursion over every state, from the definitions.
fn dense_forward(grid: &RateGrid, peak: f64, sigma: f64, data: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let n_states = grid.len();
    let zero = grid.zero_index().unwrap();
    let transition = |from: usize, to: usize| -> f64 {
        if from == zero {
            let gamma = n_states as f64 - 1.0 + peak;
            if to == zero {
                peak / gamma
            } else {
                1.0 / gamma
            }
        } else {
            1.0 / n_states as f64
        }
    };
    let mut belief: Vec<f64> = vec![1.0 / n_states as f64; n_states];
    let mut out = Vec::new();
    for (k, z) in data.iter().enumerate() {
        let mut next = vec![0.0; n_states];
        for (to, value) in next.iter_mut().enumerate() {
            let prior: f64 = if k == 0 {
                1.0 / n_states as f64
            } else {
                (0..n_states)
                    .map(|from| belief[from] * transition(from, to))
                    .sum()
            };
            let x = grid.rate_dps(to);
            let loglik: f64 = z
                .iter()
                .map(|zi| -(zi - x).powi(2) / (2.0 * sigma * sigma))
                .sum();
            *value = prior * loglik.exp();
        }
        let total: f64 = next.iter().sum();
        next.iter_mut().for_each(|v| *v /= total);
        out.push(next.clone());
        belief = next;
    }
    out
}

#[test]
fn full_grid_window_equals_the_dense_forward_algorithm() {
    let grid = RateGrid::symmetric(1.0, 1.0 / 32.0).unwrap();
    let (n, sigma) = (4, 0.2);
    let data = readings(150, n);
    let mut filter = WindowedForward::new(
        grid,
        GaussianNoise::new(n, Some(sigma)),
        CalibratedBias::new(n),
        ZeroVelocity { peak: 10.0 },
        FullGrid,
    );
    filter
        .reset(&InitialConditions::zero_bias(n, sigma, 0.01))
        .unwrap();
    let expected = dense_forward(&grid, 10.0, sigma, &data);
    for (k, z) in data.iter().enumerate() {
        filter.step_full(z, 0.01);
        let post = filter.posterior();
        assert_eq!(post.len(), grid.len());
        let sum: f64 = post.iter().sum();
        assert!(
            (sum - 1.0).abs() < 1e-12,
            "step {k}: posterior sums to {sum}"
        );
        for (j, (a, b)) in post.iter().zip(&expected[k]).enumerate() {
            assert!(
                (a - b).abs() < 1e-12,
                "step {k}, state {j}: {a} vs dense {b}"
            );
        }
    }
}

#[test]
fn uninformative_map_is_the_mean_of_the_gyros() {
    let grid = RateGrid::default();
    let n = 8;
    let data = readings(500, n);
    let mut filter = WindowedForward::new(
        grid,
        GaussianNoise::new(n, Some(0.1)),
        CalibratedBias::new(n),
        Uninformative,
        PrefilterWindow { len: 128 },
    );
    filter
        .reset(&InitialConditions::zero_bias(n, 0.1, 0.01))
        .unwrap();
    for z in &data {
        let out = filter.step_full(z, 0.01);
        let mean = z.iter().sum::<f64>() / n as f64;
        assert!(
            (out.map_dps - mean).abs() <= grid.step_dps(),
            "MAP {} vs mean {mean}",
            out.map_dps
        );
        assert!(out.map_dps.is_finite() && out.std_dps.is_finite());
        let sum: f64 = filter.posterior().iter().sum();
        assert!((sum - 1.0).abs() < 1e-12);
    }
}

#[test]
fn wild_readings_never_produce_nan() {
    let config = HmmFilterConfig::default();
    let mut filter = config.build(&BuildContext::new(3, 0.01)).unwrap();
    filter
        .reset(&InitialConditions::zero_bias(3, 0.05, 0.01))
        .unwrap();
    let frames = [
        [0.0, 0.01, -0.01],
        [400.0, 400.0, 400.0],
        [1e6, -1e6, 3.0],
        [0.0, 0.0, 0.0],
    ];
    for (k, rates) in frames.iter().enumerate() {
        let frame = Frame {
            time_s: k as f64 * 0.01,
            rates_dps: rates,
            truth_rate_dps: None,
            truth_heading_deg: None,
        };
        let est = filter.step(&frame, 0.01);
        assert!(
            est.rate_dps.is_finite() && est.rate_std_dps.unwrap().is_finite(),
            "step {k}: {est:?}"
        );
    }
    // The paper's models spread mass over the whole grid, so a window never loses all of it.
    assert_eq!(filter.diagnostics()["reinitialisations"], 0.0);
}

/// A model that keeps the rate exactly where it was (an identity transition): a window that
/// jumps away from the previous one receives no mass at all.
struct StayPut;

impl raig_core::MotionModel for StayPut {
    fn propagate(
        &self,
        _grid: &RateGrid,
        from: raig_core::WindowSpan,
        prior: &[f64],
        to: raig_core::WindowSpan,
        out: &mut [f64],
        _scratch: &mut [f64],
    ) {
        out.fill(0.0);
        for index in from.overlap(&to) {
            out[index - to.start] = prior[index - from.start];
        }
    }
}

#[test]
fn vanished_mass_reinitialises_from_the_observation_and_is_counted() {
    let grid = RateGrid::default();
    let mut filter = WindowedForward::new(
        grid,
        GaussianNoise::new(2, Some(0.05)),
        CalibratedBias::new(2),
        StayPut,
        PrefilterWindow { len: 64 },
    );
    filter
        .reset(&InitialConditions::zero_bias(2, 0.05, 0.01))
        .unwrap();
    filter.step_full(&[0.0, 0.0], 0.01);
    let jumped = filter.step_full(&[50.0, 50.0], 0.01);
    assert!(jumped.reinitialised);
    assert!((jumped.map_dps - 50.0).abs() <= grid.step_dps());
    assert_eq!(jumped.dropped_fraction, 1.0);
    let stays = filter.step_full(&[50.0, 50.01], 0.01);
    assert!(!stays.reinitialised && stays.map_dps.is_finite());
    assert_eq!(filter.diagnostics()["reinitialisations"], 1.0);
}

#[test]
fn bad_configs_name_the_key() {
    let cases = [
        (
            "type = \"hmm\"\n[window]\ntype = \"prefilter\"\nlen = 2000000\n",
            "window.len",
        ),
        (
            "type = \"hmm\"\n[noise]\ntype = \"gaussian\"\nsigma_dps = -1.0\n",
            "noise.sigma_dps",
        ),
        (
            "type = \"hmm\"\n[noise]\ntype = \"gaussian\"\nsigma_dps = 0.0\n",
            "noise.sigma_dps",
        ),
        (
            "type = \"hmm\"\n[bias]\ntype = \"random-walk\"\nsigma_b_dps_per_s = 0.0\n",
            "bias.sigma_b_dps_per_s",
        ),
        (
            "type = \"hmm\"\n[motion]\ntype = \"zero-velocity\"\npeak = -3.0\n",
            "motion.peak",
        ),
        (
            "type = \"hmm\"\n[grid]\nmin_dps = -1.0\nstep_dps = 0.0\nlen = 10\n",
            "step_dps",
        ),
    ];
    for (text, key) in cases {
        let result = from_toml_str::<Box<dyn FilterConfig>>(text, "f.toml")
            .and_then(|c| c.build(&BuildContext::new(4, 0.01)).map(|_| ()));
        let err = result.unwrap_err().to_string();
        assert!(err.contains(key), "{text}: {err}");
    }
    let err = from_toml_str::<Box<dyn FilterConfig>>(
        "type = \"hmm\"\n[motion]\ntype = \"teleport\"\n",
        "f.toml",
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("teleport"), "{err}");
}

/// Gaussian noise that hides its quadratic form, so the filter weights the window state by
/// state (the path every user model without a quadratic form takes).
struct Opaque(GaussianNoise);

impl raig_core::NoiseModel for Opaque {
    fn reset(&mut self, init: &InitialConditions) {
        self.0.reset(init);
    }
    fn add_log_likelihood(
        &self,
        grid: &RateGrid,
        span: raig_core::WindowSpan,
        rates_dps: &[f64],
        biases_dps: &[f64],
        active: &[bool],
        out: &mut [f64],
    ) {
        self.0
            .add_log_likelihood(grid, span, rates_dps, biases_dps, active, out);
    }
}

/// The quadratic fast path (a few exponentials per window) equals the state-by-state path:
/// same MAP, posteriors to 1e-12, step log-likelihoods to 1e-9, over moves and stills.
#[test]
fn quadratic_fast_path_equals_the_state_by_state_path() {
    let n = 12;
    let grid = RateGrid::default();
    let mut data = readings(600, n);
    for (k, frame) in data.iter_mut().enumerate() {
        let rate = if (k / 100) % 2 == 1 { 25.0 } else { 0.0 };
        frame.iter_mut().for_each(|z| *z += rate);
    }
    let init = InitialConditions::zero_bias(n, 0.1, 0.01);
    let mut fast = WindowedForward::new(
        grid,
        GaussianNoise::new(n, None),
        raig_models::RandomWalkBias::new(n, 1.0, 5.0),
        ZeroVelocity { peak: 10.0 },
        PrefilterWindow { len: 128 },
    );
    let mut slow = WindowedForward::new(
        grid,
        Opaque(GaussianNoise::new(n, None)),
        raig_models::RandomWalkBias::new(n, 1.0, 5.0),
        ZeroVelocity { peak: 10.0 },
        PrefilterWindow { len: 128 },
    );
    fast.reset(&init).unwrap();
    slow.reset(&init).unwrap();
    for (k, z) in data.iter().enumerate() {
        let a = fast.step_full(z, 0.01);
        let b = slow.step_full(z, 0.01);
        assert_eq!(a.map_dps, b.map_dps, "step {k}");
        assert_eq!(a.span, b.span, "step {k}");
        for (j, (p, q)) in fast.posterior().iter().zip(slow.posterior()).enumerate() {
            assert!((p - q).abs() < 1e-12, "step {k}, state {j}: {p} vs {q}");
        }
        assert!(
            (a.log_likelihood - b.log_likelihood).abs() <= 1e-9 * b.log_likelihood.abs().max(1.0),
            "step {k}: {} vs {}",
            a.log_likelihood,
            b.log_likelihood
        );
    }
}
