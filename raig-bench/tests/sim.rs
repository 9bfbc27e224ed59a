//! Acceptance tests of the simulated testbed, measured with raig's own Allan deviation and
//! evaluation protocol: the paper's Fig. 5 noise figures, Fig. 6's 1/sqrt(n) averaging, Fig. 4's
//! block correlation and Fig. 8's flattening of the mean filter beyond n = 10; plus determinism
//! and subset consistency.

use std::sync::OnceLock;

use raig_bench::protocol::{Protocol, mean_and_standard_error, run_cases};
use raig_core::{RateSampling, Recording, Seconds};
use raig_filters::MeanFilterConfig;
use raig_models::allan::{correlation_matrix, virtual_gyro_scaling};
use raig_sim::{SimConfig, simulate};

/// The paper's protocol: 10-minute runs after a 30-s calibration, on interval-mean data.
fn ten_minute_runs(runs: usize, seed: u64) -> Protocol {
    Protocol {
        period_s: 600.0,
        calibration_s: 30.0,
        runs,
        seed,
        sampling: RateSampling::IntervalMean,
        segments: raig_bench::protocol::SegmentChoice::Random,
        gyro_subsets: raig_bench::protocol::SubsetChoice::Random,
    }
}

/// Three hours of the servo preset (default seed), simulated once and shared by the servo tests.
fn servo_3h() -> &'static Recording {
    static RECORDING: OnceLock<Recording> = OnceLock::new();
    RECORDING.get_or_init(|| {
        let mut config = SimConfig::preset("paper-servo").unwrap();
        config.duration = Seconds(3.0 * 3600.0);
        simulate(config).unwrap()
    })
}

fn columns(rec: &Recording) -> Vec<Vec<f64>> {
    (0..rec.n_gyros())
        .map(|g| rec.gyro_rates_dps(g).collect())
        .collect()
}

/// Fig. 8: mean-filter heading error after 10 minutes against n on the servo preset.
#[test]
fn mean_filter_flattens_beyond_ten_gyros() {
    let rec = servo_3h();
    let protocol = ten_minute_runs(300, 7);
    let filter = MeanFilterConfig::default();
    let mut errors = Vec::new();
    for n in [1, 10, 72] {
        let results = run_cases(rec, &filter, &protocol, n).unwrap();
        let (mean, se) = mean_and_standard_error(&results);
        eprintln!("n = {n:2}: mean |heading error| after 10 min {mean:.3} +- {se:.3} deg");
        errors.push(mean);
    }
    let (e1, e10, e72) = (errors[0], errors[1], errors[2]);
    assert!(
        e1 / e10 >= 1.5,
        "n 1 -> 10 improves {:.2}x (needs >= 1.5x)",
        e1 / e10
    );
    assert!(
        e10 / e72 < 1.25,
        "n 10 -> 72 improves {:.2}x (needs < 1.25x)",
        e10 / e72
    );
}

/// Fig. 5 and Fig. 6 on 6 hours of the static preset: per-gyro ARW and bias stability, their
/// scaling with n, and the Fig. 4 block signs on one board.
#[test]
fn static_preset_reproduces_figs_4_5_and_6() {
    let mut config = SimConfig::preset("paper-static").unwrap();
    config.duration = Seconds(6.0 * 3600.0);
    let rec = simulate(config).unwrap();
    let series = columns(&rec);
    let tau0 = raig_models::allan::deviation::uniform_sample_period(
        rec.time_s(),
        raig_models::allan::deviation::DEFAULT_JITTER_TOLERANCE,
    )
    .unwrap();

    // Fig. 5: mean ARW (OADEV at 1 s) and bias stability (its minimum), and where the
    // minimum of the mean curve (Fig. 5's population) falls: the report's own computation.
    let fig5 = raig_bench::reproduce::fig5(&series, tau0, rec.duration_s()).unwrap();
    let (arw, stability, tau_min) = (
        fig5.arw_deg_per_sqrt_h,
        fig5.bias_stability_deg_per_h,
        fig5.tau_at_minimum_s,
    );
    eprintln!(
        "72 gyros, 6 h: mean ARW {arw:.4} deg/sqrt(h), mean bias stability {stability:.3} deg/h, minimum of the mean curve at {tau_min:.1} s"
    );
    assert!((arw - 0.23).abs() <= 0.02, "ARW {arw}");
    assert!((stability - 5.8).abs() <= 0.6, "bias stability {stability}");
    assert!((10.0..=100.0).contains(&tau_min), "minimum at {tau_min} s");

    // Fig. 6: ARW of the mean of n random gyros within 10% of 1/sqrt(n).
    let ns = [1, 2, 4, 8, 16, 32, 72];
    let rows = virtual_gyro_scaling(&series, tau0, &ns, 8, 3).unwrap();
    for row in &rows {
        let ratio = row.arw_deg_per_sqrt_h / row.arw_ideal_deg_per_sqrt_h;
        eprintln!(
            "n = {:2}: ARW {:.4} deg/sqrt(h) ({ratio:.3} of 1/sqrt(n)), bias stability {:.3} deg/h",
            row.n, row.arw_deg_per_sqrt_h, row.bias_stability_deg_per_h
        );
        assert!(
            (ratio - 1.0).abs() <= 0.10,
            "n = {}: ARW at {ratio} of 1/sqrt(n)",
            row.n
        );
    }

    // Fig. 4: on board 1, gyros facing the same way correlate positively, the rotated block
    // (gyros 9-16) negatively with the others.
    let names: Vec<String> = rec.gyro_names()[..24].to_vec();
    let matrix = correlation_matrix(&names, &series[..24], tau0, 10.0).unwrap();
    let rotated = |i: usize| (8..16).contains(&i);
    let (mut same, mut cross, mut ns_same, mut ns_cross) = (0.0, 0.0, 0, 0);
    let mut cross_negative = 0;
    for i in 0..24 {
        for j in 0..24 {
            if i == j {
                continue;
            }
            let c = matrix.get(i, j);
            if rotated(i) == rotated(j) {
                same += c;
                ns_same += 1;
            } else {
                cross += c;
                ns_cross += 1;
                if c < 0.0 {
                    cross_negative += 1;
                }
            }
        }
    }
    let (same, cross) = (same / ns_same as f64, cross / ns_cross as f64);
    eprintln!(
        "board 1: mean correlation within orientation {same:.3}, across {cross:.3} ({cross_negative}/{ns_cross} negative)"
    );
    assert!(
        same > 0.0 && cross < 0.0,
        "block signs: same {same}, across {cross}"
    );
    assert!(
        same < 0.3 && cross > -0.3,
        "magnitudes stay small, as in the paper"
    );
    assert!(
        cross_negative * 10 >= ns_cross * 8,
        "most cross-block pairs negative"
    );
}

/// The same seed gives the same recording; gyro i does not depend on how many are simulated.
#[test]
fn simulation_is_deterministic_and_subset_consistent() {
    let mut config = SimConfig::preset("paper-servo").unwrap();
    config.duration = Seconds(120.0);
    config.n_gyros = 72;
    let full = simulate(config.clone()).unwrap();
    let again = simulate(config.clone()).unwrap();
    assert_eq!(full, again, "bit-identical for a seed");
    config.n_gyros = 10;
    let ten = simulate(config.clone()).unwrap();
    let first_ten: Vec<usize> = (0..10).collect();
    let expected = full.select_gyros(&first_ten).unwrap();
    assert_eq!(
        ten.rates_dps(),
        expected.rates_dps(),
        "a 10-gyro run equals the first 10 of 72"
    );
    assert_eq!(ten.truth_heading_deg(), expected.truth_heading_deg());
    // A different thread count gives the same bits.
    let one_thread = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let serial = one_thread.install(|| simulate(config.clone()).unwrap());
    assert_eq!(serial.rates_dps(), ten.rates_dps());
    config.seed += 1;
    let other = simulate(config).unwrap();
    assert_ne!(other.rates_dps(), ten.rates_dps());
}

/// The paper's main result on the simulated servo: the RAIG filter with the zero-velocity model
/// against the mean filter, 10-minute heading error over many seeds' worth of random runs.
#[test]
fn hmm_zero_velocity_beats_the_mean_filter_on_the_servo() {
    let rec = servo_3h();
    let protocol = ten_minute_runs(200, 11);
    // The learned model is trained on the truth of a separate recording (another seed).
    let mut training = SimConfig::preset("paper-servo").unwrap();
    training.duration = Seconds(3600.0);
    training.seed = 2;
    training.n_gyros = 1;
    let train = simulate(training).unwrap();
    let model = raig_models::LearnedMotion::train(
        train.truth_rate_dps().unwrap(),
        train.sample_period_s().unwrap(),
        raig_core::RateGrid::default(),
        1.0,
        2.0,
        "seed 2",
    )
    .unwrap();
    let path = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("servo-motion.json");
    std::fs::write(&path, model.to_json().unwrap()).unwrap();
    let learned = raig_filters::HmmFilterConfig {
        motion: Box::new(raig_models::LearnedMotionConfig { path }),
        ..raig_filters::HmmFilterConfig::default()
    };
    for n in [10, 72] {
        let mean = run_cases(rec, &MeanFilterConfig::default(), &protocol, n).unwrap();
        let hmm = run_cases(rec, &raig_filters::HmmFilterConfig::default(), &protocol, n).unwrap();
        let hmm_learned = run_cases(rec, &learned, &protocol, n).unwrap();
        let (m, m_se) = mean_and_standard_error(&mean);
        let (h, h_se) = mean_and_standard_error(&hmm);
        let (l, l_se) = mean_and_standard_error(&hmm_learned);
        let reduction = 1.0 - h / m;
        eprintln!(
            "n = {n:2}: mean filter {m:.3} +- {m_se:.3} deg, RAIG zero-velocity {h:.3} +- {h_se:.3} deg ({:.0}% lower), RAIG learned {l:.3} +- {l_se:.3} deg",
            100.0 * reduction
        );
        assert!(
            reduction >= 0.30,
            "n = {n}: RAIG only {:.0}% below the mean filter",
            100.0 * reduction
        );
        // The paper finds no gain from the learned model; on the simulated servo it is better
        // than the simple one (see the README). What is asserted is what holds: it beats the
        // mean filter too, and is no worse than the simple model.
        assert!(
            1.0 - l / m >= 0.30,
            "n = {n}: learned only {:.0}% below the mean filter",
            100.0 * (1.0 - l / m)
        );
        assert!(l <= 1.10 * h, "n = {n}: learned {l} worse than simple {h}");
    }
}

/// Issue 6 on the simulated servo: the three Kalman variants (rho = 0, rho = -0.01, the
/// empirical correlation) and the mean filter are within 15% of each other in 10-minute
/// heading error (the paper's finding), over 100 runs. The variants are the paper's
/// time-varying filter for identical gyros (pooled noise level), which runs structured, in
/// O(n) a step, at n = 10 and 72; the per-gyro steady-state filter is shown beside them.
#[test]
fn kalman_variants_match_the_mean_filter_on_the_servo() {
    use raig_filters::{CorrelationSpec, GainMode, KalmanFilterConfig, NoiseLevel};
    let rec = servo_3h();
    let protocol = ten_minute_runs(100, 13);
    for n in [10, 72] {
        let kalman = |correlation: CorrelationSpec| KalmanFilterConfig {
            correlation,
            noise_level: NoiseLevel::Pooled,
            ..KalmanFilterConfig::default()
        };
        let (mean, _) = mean_and_standard_error(
            &run_cases(rec, &MeanFilterConfig::default(), &protocol, n).unwrap(),
        );
        let mut errors = vec![("mean".to_string(), mean)];
        for (label, spec) in [
            ("kalman rho=0", CorrelationSpec::Uniform { rho: 0.0 }),
            ("kalman rho=-0.01", CorrelationSpec::Uniform { rho: -0.01 }),
            ("kalman empirical", CorrelationSpec::Empirical),
        ] {
            let results = run_cases(rec, &kalman(spec), &protocol, n).unwrap();
            assert!(
                results
                    .iter()
                    .all(|r| r.diagnostics.get("structured") == Some(&1.0)),
                "{label}: not structured"
            );
            let (e, _) = mean_and_standard_error(&results);
            errors.push((label.to_string(), e));
        }
        let (olc, _) = mean_and_standard_error(
            &run_cases(rec, &raig_filters::OlcFilterConfig::default(), &protocol, n).unwrap(),
        );
        let (zupt, _) = mean_and_standard_error(
            &run_cases(rec, &raig_filters::ZuptMeanConfig::default(), &protocol, n).unwrap(),
        );
        let steady = KalmanFilterConfig {
            gain: GainMode::SteadyState,
            ..KalmanFilterConfig::default()
        };
        let (s, _) = mean_and_standard_error(&run_cases(rec, &steady, &protocol, n).unwrap());
        eprintln!("n = {n:2}: kalman rho=0 per-gyro steady-state {s:.3} deg");
        let shown: Vec<String> = errors.iter().map(|(l, e)| format!("{l} {e:.3}")).collect();
        eprintln!(
            "n = {n:2}: {}; olc {olc:.3}, zupt-mean {zupt:.3} deg",
            shown.join(", ")
        );
        let lo = errors.iter().map(|e| e.1).fold(f64::INFINITY, f64::min);
        let hi = errors.iter().map(|e| e.1).fold(0.0, f64::max);
        assert!(
            hi <= 1.15 * lo,
            "n = {n}: spread {lo:.3}..{hi:.3} deg: {shown:?}"
        );
        assert!(olc.is_finite() && zupt.is_finite());
    }
}
