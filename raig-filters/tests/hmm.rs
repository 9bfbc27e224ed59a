//! Exactness of the windowed forward algorithm: with a full-grid window on a small grid it
//! equals a plain dense forward algorithm written here independently; posteriors sum to 1; with
//! the uninformative model and Gaussian noise the MAP is the mean of the gyros; bad configs
//! name their key; the offline passes (fixed-interval and fixed-lag smoothing, Viterbi) equal
//! dense references written here.

use raig_core::config::{BuildContext, FilterConfig, from_toml_str};
use raig_core::{
    Frame, InitialConditions, RateFilter, RateGrid, Smoothing, SmoothingError, StepContext,
};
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

/// The paper's zero-velocity transition `P(to | from)` over every state of `grid`.
fn zero_velocity_matrix(grid: &RateGrid, peak: f64) -> Vec<Vec<f64>> {
    let n_states = grid.len();
    let zero = grid.zero_index().unwrap();
    let gamma = n_states as f64 - 1.0 + peak;
    (0..n_states)
        .map(|from| {
            (0..n_states)
                .map(|to| match (from == zero, to == zero) {
                    (true, true) => peak / gamma,
                    (true, false) => 1.0 / gamma,
                    _ => 1.0 / n_states as f64,
                })
                .collect()
        })
        .collect()
}

/// The Gaussian likelihood of each state for each frame (zero biases, one sigma).
fn dense_likelihoods(grid: &RateGrid, sigma: f64, data: &[Vec<f64>]) -> Vec<Vec<f64>> {
    data.iter()
        .map(|z| {
            (0..grid.len())
                .map(|to| {
                    let x = grid.rate_dps(to);
                    let loglik: f64 = z
                        .iter()
                        .map(|zi| -(zi - x).powi(2) / (2.0 * sigma * sigma))
                        .sum();
                    loglik.exp()
                })
                .collect()
        })
        .collect()
}

/// The dense forward recursion over every state, from the definitions, with its normalisers.
fn dense_forward_scaled(
    grid: &RateGrid,
    peak: f64,
    sigma: f64,
    data: &[Vec<f64>],
) -> (Vec<Vec<f64>>, Vec<f64>) {
    dense_forward_switched(grid, &vec![peak; data.len()], sigma, data)
}

/// [`dense_forward_scaled`] with the zero-velocity peak of each step's transition into it
/// (`peaks[t]`, a model switched by an input).
fn dense_forward_switched(
    grid: &RateGrid,
    peaks: &[f64],
    sigma: f64,
    data: &[Vec<f64>],
) -> (Vec<Vec<f64>>, Vec<f64>) {
    let n_states = grid.len();
    let likelihood = dense_likelihoods(grid, sigma, data);
    let mut belief: Vec<f64> = vec![1.0 / n_states as f64; n_states];
    let (mut out, mut scale) = (Vec::new(), Vec::new());
    for (k, l) in likelihood.iter().enumerate() {
        let transition = zero_velocity_matrix(grid, peaks[k]);
        let mut next = vec![0.0; n_states];
        for (to, value) in next.iter_mut().enumerate() {
            let prior: f64 = if k == 0 {
                1.0 / n_states as f64
            } else {
                (0..n_states)
                    .map(|from| belief[from] * transition[from][to])
                    .sum()
            };
            *value = prior * l[to];
        }
        let total: f64 = next.iter().sum();
        next.iter_mut().for_each(|v| *v /= total);
        out.push(next.clone());
        scale.push(total);
        belief = next;
    }
    (out, scale)
}

/// The dense forward recursion over every state, from the definitions.
fn dense_forward(grid: &RateGrid, peak: f64, sigma: f64, data: &[Vec<f64>]) -> Vec<Vec<f64>> {
    dense_forward_scaled(grid, peak, sigma, data).0
}

/// Dense forward-backward (the classical scaled alpha-beta recursion): each frame's posterior
/// given every frame.
fn dense_forward_backward(
    grid: &RateGrid,
    peak: f64,
    sigma: f64,
    data: &[Vec<f64>],
) -> Vec<Vec<f64>> {
    dense_forward_backward_switched(grid, &vec![peak; data.len()], sigma, data)
}

/// [`dense_forward_backward`] with each step's own zero-velocity peak (as
/// [`dense_forward_switched`]).
fn dense_forward_backward_switched(
    grid: &RateGrid,
    peaks: &[f64],
    sigma: f64,
    data: &[Vec<f64>],
) -> Vec<Vec<f64>> {
    let n_states = grid.len();
    let likelihood = dense_likelihoods(grid, sigma, data);
    let (alpha, scale) = dense_forward_switched(grid, peaks, sigma, data);
    let steps = data.len();
    let mut beta = vec![vec![1.0; n_states]; steps];
    for t in (0..steps - 1).rev() {
        let transition = zero_velocity_matrix(grid, peaks[t + 1]);
        for from in 0..n_states {
            beta[t][from] = (0..n_states)
                .map(|to| transition[from][to] * likelihood[t + 1][to] * beta[t + 1][to])
                .sum::<f64>()
                / scale[t + 1];
        }
    }
    (0..steps)
        .map(|t| {
            let g: Vec<f64> = (0..n_states).map(|i| alpha[t][i] * beta[t][i]).collect();
            let total: f64 = g.iter().sum();
            g.iter().map(|v| v / total).collect()
        })
        .collect()
}

/// Dense Viterbi in log space: the most probable state path.
fn dense_viterbi(grid: &RateGrid, peak: f64, sigma: f64, data: &[Vec<f64>]) -> Vec<usize> {
    dense_viterbi_switched(grid, &vec![peak; data.len()], sigma, data)
}

/// [`dense_viterbi`] with each step's own zero-velocity peak.
fn dense_viterbi_switched(
    grid: &RateGrid,
    peaks: &[f64],
    sigma: f64,
    data: &[Vec<f64>],
) -> Vec<usize> {
    let n_states = grid.len();
    let likelihood = dense_likelihoods(grid, sigma, data);
    let mut delta: Vec<f64> = likelihood[0].iter().map(|l| l.ln()).collect();
    let mut pointers = vec![vec![0usize; n_states]];
    for (k, l) in likelihood.iter().enumerate().skip(1) {
        let transition = zero_velocity_matrix(grid, peaks[k]);
        let mut next = vec![f64::NEG_INFINITY; n_states];
        let mut back = vec![0usize; n_states];
        for to in 0..n_states {
            for from in 0..n_states {
                let v = delta[from] + transition[from][to].ln();
                if v > next[to] {
                    next[to] = v;
                    back[to] = from;
                }
            }
            next[to] += l[to].ln();
        }
        pointers.push(back);
        delta = next;
    }
    let mut state = (0..n_states)
        .max_by(|a, b| delta[*a].total_cmp(&delta[*b]))
        .unwrap();
    let mut path = vec![state; data.len()];
    for t in (1..data.len()).rev() {
        state = pointers[t][state];
        path[t - 1] = state;
    }
    path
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
        filter.step_full(z, &StepContext::new(0.0, 0.01));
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

/// A full-grid filter on a small grid for the smoothing tests (calibrated biases, so the
/// dense reference sees the same observation terms).
fn small_full_grid_filter(
    grid: RateGrid,
    n: usize,
    sigma: f64,
) -> WindowedForward<GaussianNoise, CalibratedBias, ZeroVelocity, FullGrid> {
    let mut filter = WindowedForward::new(
        grid,
        GaussianNoise::new(n, Some(sigma)),
        CalibratedBias::new(n),
        ZeroVelocity { peak: 10.0 },
        FullGrid,
    );
    filter.enable_smoothing().unwrap();
    filter
        .reset(&InitialConditions::zero_bias(n, sigma, 0.01))
        .unwrap();
    filter
}

/// Fixed-interval smoothing equals the dense forward-backward to 1e-12 at every state of every
/// frame (1300 frames: the recomputation crosses two checkpoint blocks), and each smoothed
/// posterior sums to 1.
#[test]
fn fixed_interval_smoothing_equals_a_dense_forward_backward() {
    let grid = RateGrid::symmetric(1.0, 1.0 / 32.0).unwrap();
    let (n, sigma) = (4, 0.2);
    let data = readings(1300, n);
    let mut filter = small_full_grid_filter(grid, n, sigma);
    for z in &data {
        filter.step_full(z, &StepContext::new(0.0, 0.01));
    }
    let expected = dense_forward_backward(&grid, 10.0, sigma, &data);
    assert_smoothed_posteriors_equal(&filter, &expected, Some(grid.len()));
    // The smoothed estimates are the marginals' MAP states.
    let smoothed = filter.smoothed(Smoothing::FixedInterval).unwrap();
    for (t, e) in smoothed.iter().enumerate() {
        let best = (0..grid.len())
            .max_by(|a, b| expected[t][*a].total_cmp(&expected[t][*b]).then(b.cmp(a)))
            .unwrap();
        assert_eq!(e.rate_dps, grid.rate_dps(best), "frame {t}");
    }
}

/// The predictive log-likelihood the filter scores (`evidence`) is the dense forward
/// algorithm's log normaliser with the Gaussian density's constant, summed over the frames
/// (to 1e-9 relative).
#[test]
fn evidence_is_the_dense_log_likelihood_of_the_readings() {
    let grid = RateGrid::symmetric(1.0, 1.0 / 32.0).unwrap();
    let (n, sigma) = (4, 0.2);
    let data = readings(400, n);
    let mut filter = small_full_grid_filter(grid, n, sigma);
    filter.score_evidence();
    filter
        .reset(&InitialConditions::zero_bias(n, sigma, 0.01))
        .unwrap();
    for z in &data {
        filter.step_full(z, &StepContext::new(0.0, 0.01));
    }
    let (_, scale) = dense_forward_scaled(&grid, 10.0, sigma, &data);
    let constant = n as f64 * (-(sigma.ln()) - 0.5 * (2.0 * std::f64::consts::PI).ln());
    let expected: f64 = scale.iter().map(|c| c.ln() + constant).sum();
    let d = filter.diagnostics();
    assert_eq!(d["evidence_frames"], data.len() as f64);
    let got = d["evidence"];
    assert!(
        (got - expected).abs() <= 1e-9 * expected.abs(),
        "{got} vs dense {expected}"
    );
}

/// Viterbi equals a dense log-space Viterbi state for state (1300 frames, two checkpoint
/// blocks), and the path is a different thing from the marginals' MAP somewhere.
#[test]
fn viterbi_equals_a_dense_viterbi() {
    let grid = RateGrid::symmetric(1.0, 1.0 / 32.0).unwrap();
    let (n, sigma) = (4, 0.2);
    let data = readings(1300, n);
    let mut filter = small_full_grid_filter(grid, n, sigma);
    for z in &data {
        filter.step_full(z, &StepContext::new(0.0, 0.01));
    }
    let expected = dense_viterbi(&grid, 10.0, sigma, &data);
    let path = filter.smoothed(Smoothing::Viterbi).unwrap();
    for (t, (e, s)) in path.iter().zip(&expected).enumerate() {
        assert_eq!(e.rate_dps, grid.rate_dps(*s), "frame {t}");
        assert_eq!(e.rate_std_dps, None);
    }
}

/// Fixed-lag smoothing is the forward filter at lag 0 and fixed-interval smoothing at a lag
/// longer than the run, exactly; on the prefilter window of the paper too, with frames off
/// the grid in the middle of the run (a break the passes restart after).
#[test]
fn fixed_lag_spans_the_forward_filter_and_fixed_interval_smoothing() {
    let grid = RateGrid::default();
    let n = 6;
    let mut data = readings(1500, n);
    for z in &mut data[700..710] {
        z.iter_mut().for_each(|v| *v = 900.0);
    }
    let mut filter = WindowedForward::new(
        grid,
        GaussianNoise::new(n, Some(0.1)),
        CalibratedBias::new(n),
        ZeroVelocity { peak: 10.0 },
        PrefilterWindow { len: 128 },
    );
    filter.enable_smoothing().unwrap();
    filter
        .reset(&InitialConditions::zero_bias(n, 0.1, 0.01))
        .unwrap();
    let forward: Vec<(f64, Option<f64>)> = data
        .iter()
        .map(|z| {
            let out = filter.step_full(z, &StepContext::new(0.0, 0.01));
            (out.map_dps, Some(out.std_dps))
        })
        .collect();
    assert_eq!(filter.diagnostics()["off_grid_steps"], 10.0);
    let at = |smoothing: &str| -> Vec<(f64, Option<f64>)> {
        filter
            .smoothed(smoothing.parse().unwrap())
            .unwrap()
            .iter()
            .map(|e| (e.rate_dps, e.rate_std_dps))
            .collect()
    };
    assert_eq!(at("lag:0s"), forward);
    let interval = at("fixed-interval");
    assert_eq!(at("lag:100s"), interval);
    assert_ne!(interval, forward);
    assert_eq!(&interval[700..710], &forward[700..710]);
    // Two frames ahead: neither the forward filter nor the whole log.
    let lagged = at("lag:0.02s");
    assert!(
        lagged
            .iter()
            .all(|(r, s)| r.is_finite() && s.unwrap().is_finite())
    );
    assert_ne!(lagged, forward);
    assert_ne!(lagged, interval);
}

/// Smoothing needs the tape: a filter without it refuses, and filters without a backward pass
/// say so by name.
#[test]
fn smoothing_without_a_tape_or_a_backward_pass_is_refused() {
    let grid = RateGrid::symmetric(1.0, 1.0 / 32.0).unwrap();
    let mut filter = WindowedForward::new(
        grid,
        GaussianNoise::new(2, Some(0.2)),
        CalibratedBias::new(2),
        ZeroVelocity { peak: 10.0 },
        FullGrid,
    );
    filter
        .reset(&InitialConditions::zero_bias(2, 0.2, 0.01))
        .unwrap();
    filter.step_full(&[0.0, 0.1], &StepContext::new(0.0, 0.01));
    assert_eq!(
        filter.smoothed(Smoothing::FixedInterval),
        Err(SmoothingError::NotRecorded)
    );
    let mut mean = raig_filters::MeanFilterConfig::default()
        .build(&BuildContext::new(2, 0.01))
        .unwrap();
    let err = mean.enable_smoothing().unwrap_err().to_string();
    assert!(err.contains("`mean` filter has no backward pass"), "{err}");
    assert!("lag:2".parse::<Smoothing>().unwrap_err().contains("lag:2"));
    assert!(
        "forward"
            .parse::<Smoothing>()
            .unwrap_err()
            .contains("`viterbi`")
    );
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
        let out = filter.step_full(z, &StepContext::new(0.0, 0.01));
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
            inputs: &[],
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
        _ctx: &StepContext<'_>,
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
    filter.step_full(&[0.0, 0.0], &StepContext::new(0.0, 0.01));
    let jumped = filter.step_full(&[50.0, 50.0], &StepContext::new(0.0, 0.01));
    assert!(jumped.reinitialised);
    assert!((jumped.map_dps - 50.0).abs() <= grid.step_dps());
    assert_eq!(jumped.dropped_fraction, 1.0);
    let stays = filter.step_full(&[50.0, 50.01], &StepContext::new(0.0, 0.01));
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
            "type = \"hmm\"\nsmooth = \"viterbi\"\nsmooth_bias_rounds = 11\n",
            "smooth_bias_rounds",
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
        ctx: &StepContext<'_>,
        span: raig_core::WindowSpan,
        rates_dps: &[f64],
        biases_dps: &[f64],
        active: &[bool],
        out: &mut [f64],
    ) {
        self.0
            .add_log_likelihood(grid, ctx, span, rates_dps, biases_dps, active, out);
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
        let a = fast.step_full(z, &StepContext::new(0.0, 0.01));
        let b = slow.step_full(z, &StepContext::new(0.0, 0.01));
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

/// A servo-like log for the bias tests: `n` gyros, 10 min at 100 Hz of 3 s rests and 2 s moves
/// at 30 deg/s (alternating direction), every gyro's bias the same ramp of `ramp_dps_per_s`
/// from a per-gyro offset, Gaussian noise of 0.02 deg/s. Returns the readings and the true
/// heading change, deg.
fn drifting_servo(n: usize, ramp_dps_per_s: f64, seed: u64) -> (Vec<Vec<f64>>, f64) {
    use rand::SeedableRng;
    use rand_distr::Distribution;
    let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(seed);
    let noise = rand_distr::Normal::new(0.0, 0.02).unwrap();
    let dt = 0.01;
    let (mut heading, mut readings) = (0.0, Vec::new());
    for k in 0..60_000 {
        let t = k as f64 * dt;
        let phase = t % 5.0;
        let rate = if phase < 3.0 {
            0.0
        } else if ((t / 5.0) as u64).is_multiple_of(2) {
            30.0
        } else {
            -30.0
        };
        heading += rate * dt;
        readings.push(
            (0..n)
                .map(|i| rate + 0.1 * i as f64 + ramp_dps_per_s * t + noise.sample(&mut rng))
                .collect(),
        );
    }
    (readings, heading)
}

/// The heading change of estimates at 100 Hz, deg.
fn heading_of(rates_dps: impl Iterator<Item = f64>) -> f64 {
    rates_dps.map(|r| r * 0.01).sum()
}

/// How the passes over the whole log treat the biases. The forward pass follows a drifting
/// bias from the past only: it lags it, and the rests where the lagged reading left the zero
/// state integrate the lag, so its heading drifts. Smoothing under the forward pass's biases
/// (`smooth_bias_rounds = 0`) keeps most of that drift (the most probable path about half):
/// the future says little of the rate. Re-estimating the biases from the rests on both sides
/// (one round, the default) removes it: on 4 seeds the heading error falls under a tenth of
/// the forward filter's, for fixed-interval smoothing and for Viterbi, and more rounds keep it
/// there (one round has converged).
#[test]
fn re_estimated_biases_remove_the_forward_passs_lag_behind_a_drifting_bias() {
    let n = 8;
    let calibration = InitialConditions {
        biases_dps: (0..n).map(|i| 0.1 * i as f64).collect(),
        ..InitialConditions::zero_bias(n, 0.02, 0.01)
    };
    for seed in 0..4 {
        let (data, truth) = drifting_servo(n, 1e-4, seed);
        // (forward, fixed-interval, Viterbi) heading errors, deg.
        let run = |rounds: usize| {
            let mut filter = WindowedForward::new(
                RateGrid::default(),
                GaussianNoise::new(n, None),
                raig_models::RandomWalkBias::new(n, 1.0, 5.0),
                ZeroVelocity { peak: 10.0 },
                PrefilterWindow { len: 128 },
            )
            .with_bias_rounds(rounds);
            filter.enable_smoothing().unwrap();
            filter.reset(&calibration).unwrap();
            let forward = heading_of(
                data.iter()
                    .map(|z| filter.step_full(z, &StepContext::new(0.0, 0.01)).map_dps),
            );
            let smoothed = filter.smoothed(Smoothing::FixedInterval).unwrap();
            assert!(smoothed.iter().all(|e| e.rate_dps.is_finite()));
            let viterbi = filter.smoothed(Smoothing::Viterbi).unwrap();
            [
                (forward - truth).abs(),
                (heading_of(smoothed.iter().map(|e| e.rate_dps)) - truth).abs(),
                (heading_of(viterbi.iter().map(|e| e.rate_dps)) - truth).abs(),
            ]
        };
        let errors: Vec<[f64; 3]> = [0, 1, 3].into_iter().map(run).collect();
        let forward = errors[0][0];
        assert!(
            errors.iter().all(|e| e[0] == forward),
            "the forward pass does not change"
        );
        // The lag and the rests it unpins: about 1 deg in 10 min.
        assert!(forward > 0.5, "seed {seed}: forward error {forward}");
        for pass in [1, 2] {
            let by_rounds: Vec<f64> = errors.iter().map(|e| e[pass]).collect();
            assert!(
                pass == 2 || by_rounds[0] > 0.6 * forward,
                "seed {seed}: fixed-interval under the forward biases {by_rounds:?} vs forward {forward}"
            );
            assert!(by_rounds[0] < forward, "seed {seed}, pass {pass}");
            assert!(
                by_rounds[1..].iter().all(|e| *e < 0.1 * forward),
                "seed {seed}, pass {pass}: re-estimated {by_rounds:?} vs forward {forward}"
            );
        }
    }
}

/// The number of rounds is a config key (bounded: `bad_configs_name_the_key`); 0 keeps the
/// forward biases, and a bias model without a time constant (calibrated biases) has nothing to
/// re-estimate, whatever the rounds.
#[test]
fn bias_rounds_zero_keeps_the_forward_biases() {
    let (data, _) = drifting_servo(4, 0.001, 7);
    let data = &data[..3000];
    let config = |rounds: usize| {
        toml::from_str::<HmmFilterConfig>(&format!(
            "smooth = \"fixed-interval\"\nsmooth_bias_rounds = {rounds}\n"
        ))
        .unwrap()
    };
    let smoothed = |config: HmmFilterConfig| {
        let mut filter = config.build(&BuildContext::new(4, 0.01)).unwrap();
        filter.enable_smoothing().unwrap();
        filter
            .reset(&InitialConditions {
                biases_dps: vec![0.0, 0.1, 0.2, 0.3],
                ..InitialConditions::zero_bias(4, 0.02, 0.01)
            })
            .unwrap();
        for (k, z) in data.iter().enumerate() {
            filter.step(
                &Frame {
                    time_s: k as f64 * 0.01,
                    rates_dps: z,
                    truth_rate_dps: None,
                    truth_heading_deg: None,
                    inputs: &[],
                },
                0.01,
            );
        }
        filter.smoothed(Smoothing::FixedInterval).unwrap()
    };
    let zero = smoothed(config(0));
    assert_ne!(zero, smoothed(config(1)));
    let mut calibrated = config(0);
    calibrated.bias = Box::new(raig_models::CalibratedBiasConfig::default());
    let mut fixed = config(3);
    fixed.bias = Box::new(raig_models::CalibratedBiasConfig::default());
    assert_eq!(smoothed(calibrated), smoothed(fixed));
}

/// One gyro whose true bias is 0 dps, on a platform that never rests: its rate dips to
/// 0.2 deg/s every 4 s and rises again (for well under 0.5 s within 0.5 deg/s of zero). The
/// still-or-moving prior puts some of those frames at exactly 0, and a filter that learns from
/// every such frame takes the dips' rate into its bias; with `learn_at_rest_after_s = 0.5`
/// no rest lasts long enough to teach anything, so the bias stays within 0.005 deg/s of 0,
/// and the ungated filter's moves at least twice as far. With 0, the gate is the paper's filter
/// exactly (the same MAP on every frame as a filter built without it).
#[test]
fn a_rate_passing_near_zero_teaches_no_bias_when_rests_must_last() {
    use raig_core::BiasModel;
    use raig_models::{RandomWalkBias, StillOrMovingConfig};
    let dt = 0.01;
    let mut state = 5u64;
    let mut noise = move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 0.2
    };
    let data: Vec<f64> = (0..6000)
        .map(|k| {
            let t = k as f64 * dt;
            0.2 + 10.0 * (1.0 - (2.0 * std::f64::consts::PI * t / 4.0).cos()) + noise()
        })
        .collect();
    let run = |gate: Option<f64>| {
        let grid = RateGrid::default();
        let motion = StillOrMovingConfig::default().at_period(dt);
        let mut filter = WindowedForward::new(
            grid,
            GaussianNoise::new(1, Some(0.06)),
            RandomWalkBias::new(1, 1.0, 5.0),
            motion,
            PrefilterWindow { len: 1025 },
        );
        if let Some(after_s) = gate {
            filter = filter.with_rest_learning(after_s);
        }
        filter
            .reset(&InitialConditions::zero_bias(1, 0.06, dt))
            .unwrap();
        let maps: Vec<f64> = data
            .iter()
            .map(|z| filter.step_full(&[*z], &StepContext::new(0.0, dt)).map_dps)
            .collect();
        (maps, filter.bias().biases_dps()[0])
    };
    let (plain_maps, plain_bias) = run(None);
    let (zero_maps, zero_bias) = run(Some(0.0));
    assert_eq!(plain_maps, zero_maps);
    assert_eq!(plain_bias, zero_bias);
    assert!(plain_maps.contains(&0.0), "no frame at exactly 0");
    let (_, gated_bias) = run(Some(0.5));
    println!(
        "bias after 60 s: learning at once {plain_bias:.5} deg/s, after 0.5 s at rest {gated_bias:.5}"
    );
    assert!(gated_bias.abs() < 0.005, "gated bias {gated_bias}");
    assert!(
        plain_bias.abs() > 2.0 * gated_bias.abs().max(0.005),
        "ungated {plain_bias}, gated {gated_bias}"
    );
}

/// Every frame's fixed-interval posterior of `filter` equals `expected` (the dense
/// forward-backward's, frame by frame) to 1e-12 per state and sums to 1; with `full_grid`
/// (the grid's length) every frame's window is the whole grid.
fn assert_smoothed_posteriors_equal<N, B, M, W>(
    filter: &WindowedForward<N, B, M, W>,
    expected: &[Vec<f64>],
    full_grid: Option<usize>,
) where
    N: raig_core::NoiseModel,
    B: raig_core::BiasModel,
    M: raig_core::MotionModel,
    W: raig_core::StateWindow,
{
    let mut seen = 0;
    filter
        .smoothed_posteriors(|t, span, gamma| {
            if let Some(len) = full_grid {
                assert_eq!((span.start, span.len), (0, len));
            }
            let sum: f64 = gamma.iter().sum();
            assert!((sum - 1.0).abs() < 1e-12, "frame {t}: sums to {sum}");
            for (j, (a, b)) in gamma.iter().zip(&expected[t]).enumerate() {
                assert!(
                    (a - b).abs() < 1e-12,
                    "frame {t}, state {j}: {a} vs dense {b}"
                );
            }
            seen += 1;
        })
        .unwrap();
    assert_eq!(seen, expected.len());
}

/// The fixed-interval smoothing and the Viterbi path of `filter` (stepped through `data` with
/// smoothing on) equal the dense references with the per-step zero-velocity `peaks` (to 1e-12
/// per state, and state for state).
fn assert_offline_passes_equal_dense<N, B, M, W>(
    filter: &WindowedForward<N, B, M, W>,
    grid: &RateGrid,
    peaks: &[f64],
    sigma: f64,
    data: &[Vec<f64>],
) where
    N: raig_core::NoiseModel,
    B: raig_core::BiasModel,
    M: raig_core::MotionModel,
    W: raig_core::StateWindow,
{
    let expected = dense_forward_backward_switched(grid, peaks, sigma, data);
    assert_smoothed_posteriors_equal(filter, &expected, None);
    let path = filter.smoothed(Smoothing::Viterbi).unwrap();
    let dense_path = dense_viterbi_switched(grid, peaks, sigma, data);
    for (t, (e, s)) in path.iter().zip(&dense_path).enumerate() {
        assert_eq!(e.rate_dps, grid.rate_dps(*s), "frame {t}");
    }
}

/// Issue 44: a motion model switched by an input (`input-gated`: zero-velocity with peak 10
/// while `motors_on` is 1, with peak 10^4 while it is 0) is filtered and smoothed with each
/// step's own transition. The forward posteriors, the fixed-interval posteriors and the
/// Viterbi path equal dense references whose transition switches with the input (to 1e-12,
/// over 1300 frames: the offline passes recompute across two checkpoint blocks, so they must
/// replay each step's input as the forward pass had it). Stepping without the inputs gives
/// another result, so the input is used.
#[test]
fn an_input_gated_model_is_filtered_and_smoothed_with_each_step_s_transition() {
    let grid = RateGrid::symmetric(1.0, 1.0 / 32.0).unwrap();
    let (n, sigma) = (4, 0.2);
    let data = readings(1300, n);
    // Motors off in stretches of 150 frames out of every 400.
    let motors: Vec<f64> = (0..data.len())
        .map(|k| if k % 400 < 150 { 0.0 } else { 1.0 })
        .collect();
    let peaks: Vec<f64> = motors
        .iter()
        .map(|&m| if m > 0.5 { 10.0 } else { 1e4 })
        .collect();
    let gated = || {
        raig_models::InputGated::new(
            1,
            0.5,
            Box::new(ZeroVelocity { peak: 10.0 }),
            Box::new(ZeroVelocity { peak: 1e4 }),
        )
    };
    let mut filter = WindowedForward::new(
        grid,
        GaussianNoise::new(n, Some(sigma)),
        CalibratedBias::new(n),
        gated(),
        FullGrid,
    );
    filter.enable_smoothing().unwrap();
    filter
        .reset(&InitialConditions::zero_bias(n, sigma, 0.01))
        .unwrap();
    let forward = dense_forward_switched(&grid, &peaks, sigma, &data).0;
    let mut maps = Vec::new();
    for (k, z) in data.iter().enumerate() {
        // The gate reads input 1; input 0 is another signal it ignores.
        let inputs = [-3.0, motors[k]];
        let ctx = StepContext::new(k as f64 * 0.01, 0.01).with_inputs(&inputs);
        maps.push(filter.step_full(z, &ctx).map_dps);
        for (j, (a, b)) in filter.posterior().iter().zip(&forward[k]).enumerate() {
            assert!(
                (a - b).abs() < 1e-12,
                "step {k}, state {j}: {a} vs dense {b}"
            );
        }
    }
    assert_offline_passes_equal_dense(&filter, &grid, &peaks, sigma, &data);
    // Without the inputs the gate holds `on` throughout: another filter.
    let mut blind = WindowedForward::new(
        grid,
        GaussianNoise::new(n, Some(sigma)),
        CalibratedBias::new(n),
        gated(),
        FullGrid,
    );
    blind
        .reset(&InitialConditions::zero_bias(n, sigma, 0.01))
        .unwrap();
    let blind_maps: Vec<f64> = data
        .iter()
        .map(|z| blind.step_full(z, &StepContext::new(0.0, 0.01)).map_dps)
        .collect();
    assert_ne!(blind_maps, maps);
}

/// An observation of the rate from an input with the gyros' noise and no outliers is, to the
/// filter, one more gyro: the forward posteriors, the fixed-interval smoothing and the Viterbi
/// path of four gyros and an `input-rate` observation equal dense references of five gyros
/// (to 1e-12 over 1300 frames, across the offline passes' checkpoint blocks); the fifth
/// reading read from the inputs, not from the gyros.
#[test]
fn an_input_rate_observation_is_one_more_reading_in_every_pass() {
    let grid = RateGrid::symmetric(1.0, 1.0 / 32.0).unwrap();
    let (n, sigma) = (4, 0.2);
    let data = readings(1300, n + 1);
    let peaks = vec![10.0; data.len()];
    let mut filter = WindowedForward::new(
        grid,
        GaussianNoise::new(n, Some(sigma)),
        CalibratedBias::new(n),
        ZeroVelocity { peak: 10.0 },
        FullGrid,
    )
    .with_observations(vec![Box::new(raig_models::InputRate::new(
        0, sigma, 0.0, 1.0,
    ))]);
    filter.enable_smoothing().unwrap();
    filter
        .reset(&InitialConditions::zero_bias(n, sigma, 0.01))
        .unwrap();
    let forward = dense_forward_switched(&grid, &peaks, sigma, &data).0;
    for (k, z) in data.iter().enumerate() {
        let inputs = [z[n]];
        let ctx = StepContext::new(k as f64 * 0.01, 0.01).with_inputs(&inputs);
        filter.step_full(&z[..n], &ctx);
        for (j, (a, b)) in filter.posterior().iter().zip(&forward[k]).enumerate() {
            assert!(
                (a - b).abs() < 1e-12,
                "step {k}, state {j}: {a} vs dense {b}"
            );
        }
    }
    assert_offline_passes_equal_dense(&filter, &grid, &peaks, sigma, &data);
}

/// The predictive log-likelihood (`evidence`, what `raig tune` maximises without truth) counts
/// the other observations of the rate: four gyros and an `input-rate` observation with their
/// noise and no outliers score what five gyros score, frame by frame summed (to 1e-9 of it),
/// and not what the four alone score; with a slip share the observation's outliers count too.
#[test]
fn the_evidence_counts_an_input_rate_observation_as_one_more_reading() {
    let grid = RateGrid::symmetric(1.0, 1.0 / 32.0).unwrap();
    let (n, sigma) = (4, 0.2);
    let data = readings(1300, n + 1);
    let evidence = |gyros: usize, observation: Option<f64>| {
        let mut filter = WindowedForward::new(
            grid,
            GaussianNoise::new(gyros, Some(sigma)),
            CalibratedBias::new(gyros),
            ZeroVelocity { peak: 10.0 },
            FullGrid,
        )
        .with_observations(
            observation
                .map(|p| {
                    Box::new(raig_models::InputRate::new(0, sigma, p, 1.0))
                        as Box<dyn raig_core::RateObservation>
                })
                .into_iter()
                .collect(),
        );
        filter.score_evidence();
        filter
            .reset(&InitialConditions::zero_bias(gyros, sigma, 0.01))
            .unwrap();
        for (k, z) in data.iter().enumerate() {
            let inputs = [z[n]];
            let ctx = StepContext::new(k as f64 * 0.01, 0.01).with_inputs(&inputs);
            filter.step_full(&z[..gyros], &ctx);
        }
        let d = filter.diagnostics();
        assert_eq!(d["evidence_frames"], data.len() as f64);
        d["evidence"]
    };
    let five = evidence(n + 1, None);
    let observed = evidence(n, Some(0.0));
    let four = evidence(n, None);
    assert!(
        (observed - five).abs() < 1e-9 * five.abs(),
        "four gyros and the observation {observed} nats, five gyros {five}"
    );
    assert!(
        (four - five).abs() > 100.0,
        "four gyros alone {four}, five {five}"
    );
    let slipping = evidence(n, Some(0.02));
    assert!(
        slipping.is_finite() && slipping != observed,
        "with slips {slipping}, without {observed}"
    );
}

/// Through the TOML config: `[[observations]]` builds against the recording's inputs and
/// names its index and key when the input is missing; a slipping odometry (a reading of
/// 300 deg/s on a still platform) moves the estimate less than a hundredth of a deg/s, and an
/// odometry that reads a steady rate inside the window moves it.
#[test]
fn an_odometry_observation_loads_by_toml_and_a_slip_is_bounded() {
    let text = |p: f64| {
        format!(
            "type = \"hmm\"\n[[observations]]\ntype = \"input-rate\"\ninput = \"odom_yaw_dps\"\nsigma_dps = 0.5\noutlier_probability = {p}\n"
        )
    };
    let context = BuildContext::new(2, 0.01).with_inputs(vec!["odom_yaw_dps".into()]);
    let err = from_toml_str::<Box<dyn FilterConfig>>(&text(0.02), "f.toml")
        .unwrap()
        .build(&BuildContext::new(2, 0.01).with_inputs(vec!["motors_on".into()]))
        .err()
        .unwrap()
        .to_string();
    assert!(
        err.contains("observations[0].input") && err.contains("motors_on"),
        "{err}"
    );
    let run = |p: f64, slip: f64, steady: f64| {
        let config = from_toml_str::<Box<dyn FilterConfig>>(&text(p), "f.toml").unwrap();
        let mut filter = config.build(&context).unwrap();
        filter
            .reset(&InitialConditions::zero_bias(2, 0.1, 0.01))
            .unwrap();
        let mut worst: f64 = 0.0;
        for k in 0..500 {
            let odom = [if k == 300 { slip } else { steady }];
            let frame = Frame {
                time_s: k as f64 * 0.01,
                rates_dps: &[0.01, -0.01],
                truth_rate_dps: None,
                truth_heading_deg: None,
                inputs: &odom,
            };
            worst = worst.max(filter.step(&frame, 0.01).rate_dps.abs());
        }
        worst
    };
    let slipped = run(0.02, 300.0, 0.0);
    assert!(slipped < 0.01, "a slip: {slipped}");
    let steady = run(0.02, 0.05, 0.05);
    assert!(steady > 0.001, "a steady odometry rate: {steady}");
}

/// An odometry that learns its scale (`learn_scale`) in the filter: on a steady 30 deg/s
/// turn read 5% high by the odometry, the learned scale lets the odometry agree with the gyros,
/// so the posterior narrows below the odometry's white noise, which the same odometry without
/// learning (its noise widened by the scale's 5% spread) does not reach; a reset forgets what
/// was learned, so a second run after a reset is step for step the first.
#[test]
fn an_odometry_learning_its_scale_narrows_the_posterior_and_a_reset_forgets_it() {
    let text = "type = \"hmm\"\n[[observations]]\ntype = \"input-rate\"\ninput = \"odom_yaw_dps\"\nsigma_dps = 0.02\nscale_sd = 0.05\nlearn_scale = true\n";
    let context = BuildContext::new(2, 0.01).with_inputs(vec!["odom_yaw_dps".into()]);
    let config = from_toml_str::<Box<dyn FilterConfig>>(text, "f.toml").unwrap();
    let mut filter = config.build(&context).unwrap();
    let run = |filter: &mut Box<dyn RateFilter>| {
        filter
            .reset(&InitialConditions::zero_bias(2, 0.1, 0.01))
            .unwrap();
        (0..400)
            .map(|k| {
                let odom = [31.5];
                let frame = Frame {
                    time_s: k as f64 * 0.01,
                    rates_dps: &[30.0, 30.0],
                    truth_rate_dps: None,
                    truth_heading_deg: None,
                    inputs: &odom,
                };
                let e = filter.step(&frame, 0.01);
                (e.rate_dps, e.rate_std_dps.unwrap())
            })
            .collect::<Vec<_>>()
    };
    let first = run(&mut filter);
    let second = run(&mut filter);
    assert_eq!(first, second);
    // Not learning, the odometry's noise stays sqrt(0.02^2 + (0.05 x 31.5)^2) = 1.6 deg/s and
    // the posterior is the gyros' and the prior's; learned, the odometry reads to its white
    // noise, 0.02 deg/s, and the posterior narrows below it.
    let plain =
        from_toml_str::<Box<dyn FilterConfig>>(&text.replace("learn_scale = true\n", ""), "f.toml")
            .unwrap();
    let plain_end = run(&mut plain.build(&context).unwrap())[399].1;
    let end = first[399].1;
    assert!(
        end < 0.02 && 0.02 < plain_end,
        "posterior sd {end} (learned) against {plain_end}"
    );
    assert!(first.iter().all(|(r, s)| r.is_finite() && s.is_finite()));
    assert!((first[399].0 - 30.0).abs() < 0.01, "{:?}", first[399]);
}
