//! Tests of raig's Allan-family deviations against published reference values (NIST SP 1065),
//! of the noise-term read-off and fit on synthetic data with known terms, and of bad inputs.

use raig_models::allan::deviation::uniform_sample_period;
use raig_models::allan::{
    AllanCurve, AllanError, Deviation, ONE_SIGMA, Phase, TauSet, allan_curves, noise_report,
};
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};

fn dev_at(data: &[f64], deviation: Deviation, m: usize) -> f64 {
    let phase = Phase::from_rates(data, 1.0).unwrap();
    phase.deviation(deviation, m).unwrap().0
}

fn assert_rel(actual: f64, expected: f64, what: &str) {
    let rel = (actual - expected).abs() / expected.abs();
    assert!(
        rel < 1e-6,
        "{what}: {actual} vs published {expected} (relative error {rel:e})"
    );
}

/// NIST SP 1065, section 12.1: the NBS 9-point frequency data set.
#[test]
fn nbs_nine_point_set() {
    let y = [
        892.0, 809.0, 823.0, 798.0, 671.0, 644.0, 883.0, 903.0, 677.0,
    ];
    assert_rel(dev_at(&y, Deviation::Adev, 1), 91.22945, "ADEV tau=1");
    assert_rel(dev_at(&y, Deviation::Oadev, 1), 91.22945, "OADEV tau=1");
    assert_rel(dev_at(&y, Deviation::Mdev, 1), 91.22945, "MDEV tau=1");
    assert_rel(dev_at(&y, Deviation::Adev, 2), 115.8082, "ADEV tau=2");
    assert_rel(dev_at(&y, Deviation::Oadev, 2), 85.95287, "OADEV tau=2");
    assert_rel(dev_at(&y, Deviation::Mdev, 2), 74.78849, "MDEV tau=2");
    assert_rel(dev_at(&y, Deviation::Hdev, 1), 70.80608, "HDEV tau=1");
    assert_rel(dev_at(&y, Deviation::Ohdev, 1), 70.80608, "OHDEV tau=1");
}

/// NIST SP 1065, section 12.2: the NBS 1000-point pseudo-random set.
#[test]
fn nbs_thousand_point_set() {
    let mut n: u64 = 1_234_567_890;
    let y: Vec<f64> = (0..1000)
        .map(|_| {
            let v = n as f64 / 2_147_483_647.0;
            n = (16_807 * n) % 2_147_483_647;
            v
        })
        .collect();
    assert_rel(dev_at(&y, Deviation::Oadev, 1), 2.922319e-01, "OADEV tau=1");
    assert_rel(
        dev_at(&y, Deviation::Oadev, 10),
        9.159953e-02,
        "OADEV tau=10",
    );
    assert_rel(
        dev_at(&y, Deviation::Oadev, 100),
        3.241343e-02,
        "OADEV tau=100",
    );
    assert_rel(dev_at(&y, Deviation::Mdev, 10), 6.172376e-02, "MDEV tau=10");
    // The same values through the batched sweep that curves use.
    let phase = Phase::from_rates(&y, 1.0).unwrap();
    let batch = phase.deviations(Deviation::Oadev, &[100, 1, 10]);
    assert_eq!(batch.iter().map(|v| v.0).collect::<Vec<_>>(), [1, 10, 100]);
    assert_rel(batch[0].1, 2.922319e-01, "batched OADEV tau=1");
    assert_rel(batch[1].1, 9.159953e-02, "batched OADEV tau=10");
    assert_rel(batch[2].1, 3.241343e-02, "batched OADEV tau=100");
    assert_rel(
        dev_at(&y, Deviation::Ohdev, 10),
        9.581083e-02,
        "OHDEV tau=10",
    );
}

/// A record long enough for both paths of the batched overlapping ADEV: the blocked sweep
/// (factors below 65536 or not multiples of it) and the column pass (multiples of 65536).
fn long_record(samples: usize, seed: u64) -> Vec<f64> {
    let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut walk = 0.0;
    (0..samples)
        .map(|_| {
            let w: f64 = StandardNormal.sample(&mut rng);
            let v: f64 = StandardNormal.sample(&mut rng);
            walk += 1e-3 * v;
            0.3 + 0.05 * w + walk
        })
        .collect()
}

/// The batched sweep gives what the one-factor-at-a-time sum gives, for octave, dense and
/// irregular factor sets, term counts included.
#[test]
fn batched_oadev_equals_one_factor_at_a_time() {
    let y = long_record(300_000, 7);
    let phase = Phase::from_rates(&y, 0.01).unwrap();
    let octave = TauSet::Octave.factors(phase.max_factor(Deviation::Oadev));
    assert!(octave.contains(&65_536) && octave.contains(&131_072));
    let mut dense: Vec<usize> = (1..=300).collect();
    dense.extend([1023, 1024, 1025, 65_535, 65_536, 65_537, 131_072, 149_999]);
    let decade = TauSet::Decade.factors(phase.max_factor(Deviation::Oadev));
    for factors in [octave, dense, decade] {
        let batch = phase.deviations(Deviation::Oadev, &factors);
        assert_eq!(batch.len(), factors.len());
        for ((m, dev, n), &want_m) in batch.into_iter().zip(&factors) {
            assert_eq!(m, want_m);
            let (one, n_one) = phase.deviation(Deviation::Oadev, m).unwrap();
            assert_eq!(n, n_one, "m = {m}");
            assert!(
                (dev - one).abs() <= 1e-12 * one,
                "m = {m}: batched {dev} vs one at a time {one}"
            );
        }
    }
    // A factor without terms is left out, not reported as NaN.
    let beyond = phase.deviations(Deviation::Oadev, &[2, 150_001, 200_000]);
    assert_eq!(beyond.iter().map(|v| v.0).collect::<Vec<_>>(), [2]);
}

/// Angles formed in place equal the copied ones bit for bit, and neither they nor the batched
/// deviations depend on the number of threads.
#[test]
fn in_place_angles_and_batched_sums_do_not_depend_on_threads() {
    let y = long_record(200_000, 11);
    let factors = TauSet::Octave.factors(100_000);
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                let phase = Phase::from_rates_vec(y.clone(), 0.01).unwrap();
                let devs: Vec<u64> = phase
                    .deviations(Deviation::Oadev, &factors)
                    .iter()
                    .map(|v| v.1.to_bits())
                    .collect();
                (phase, devs)
            })
    };
    let (one, devs_one) = run(1);
    let (two, devs_two) = run(2);
    assert_eq!(one, two);
    assert_eq!(devs_one, devs_two);
    assert_eq!(one, Phase::from_rates(&y, 0.01).unwrap());
    assert_eq!(one.len(), y.len() + 1);
    let err = Phase::from_rates_vec(vec![0.0, 1.0, f64::INFINITY, f64::NAN], 0.01).unwrap_err();
    assert!(
        matches!(err, AllanError::NonFinite { index: 2, .. }),
        "{err}"
    );
    assert_eq!(
        Phase::from_rates_vec(Vec::new(), 0.01).unwrap_err(),
        AllanError::Empty
    );
}

/// Angles in, or rates in: the same curve.
#[test]
fn angle_and_rate_inputs_agree() {
    let rates: Vec<f64> = (0..500).map(|i| ((i * 7919) % 101) as f64 * 0.01).collect();
    let mut angle = vec![0.0];
    for r in &rates {
        angle.push(angle.last().unwrap() + r * 0.1);
    }
    let a = Phase::from_angles(angle, 0.1).unwrap();
    let b = Phase::from_rates(&rates, 0.1).unwrap();
    for d in Deviation::ALL {
        for m in [1, 3, 10, 40] {
            let (x, nx) = a.deviation(d, m).unwrap();
            let (y, ny) = b.deviation(d, m).unwrap();
            assert_eq!(nx, ny);
            assert!((x - y).abs() <= 1e-9 * y, "{d} m={m}: {x} vs {y}");
        }
    }
}

#[test]
fn tau_sets() {
    assert_eq!(TauSet::Octave.factors(20), vec![1, 2, 4, 8, 16]);
    assert_eq!(
        TauSet::Decade.factors(250),
        vec![1, 2, 4, 10, 20, 40, 100, 200]
    );
    assert_eq!(TauSet::All.factors(4), vec![1, 2, 3, 4]);
    assert_eq!(
        TauSet::LogPerDecade(4).factors(100),
        vec![1, 2, 3, 6, 10, 18, 32, 56, 100]
    );
    assert_eq!(
        "log:10".parse::<TauSet>().unwrap(),
        TauSet::LogPerDecade(10)
    );
    assert!("log:0".parse::<TauSet>().is_err());
    assert!("weekly".parse::<TauSet>().unwrap_err().contains("octave"));
}

#[test]
fn taus_with_fewer_than_two_terms_are_skipped_and_listed() {
    let y: Vec<f64> = (0..20).map(|i| (i % 3) as f64).collect();
    let phase = Phase::from_rates(&y, 1.0).unwrap();
    let curve = AllanCurve::compute(
        &phase,
        Deviation::Adev,
        &TauSet::Factors(vec![1, 5, 9, 10]),
        ONE_SIGMA,
    )
    .unwrap();
    assert!(curve.points.iter().all(|p| p.n_terms >= 2));
    assert_eq!(
        curve.points.iter().map(|p| p.m).collect::<Vec<_>>(),
        vec![1, 5]
    );
    assert_eq!(curve.skipped, vec![(9, 1), (10, 1)]);
    for p in &curve.points {
        assert!(p.dev_dps.is_finite() && p.lo_dps.is_finite() && p.hi_dps.is_finite());
        assert!(p.lo_dps <= p.dev_dps && p.dev_dps <= p.hi_dps);
    }
}

#[test]
fn bad_inputs_are_refused() {
    assert_eq!(Phase::from_rates(&[], 1.0).unwrap_err(), AllanError::Empty);
    let err = Phase::from_rates(&[1.0, f64::NAN, 2.0], 1.0).unwrap_err();
    assert!(
        matches!(err, AllanError::NonFinite { index: 1, .. }),
        "{err}"
    );
    assert!(err.to_string().contains("sample 1"));
    assert!(matches!(
        Phase::from_rates(&[1.0; 10], 0.0).unwrap_err(),
        AllanError::BadPeriod(_)
    ));
    let one = Phase::from_rates(&[1.0], 1.0).unwrap();
    let err = AllanCurve::compute(&one, Deviation::Oadev, &TauSet::Octave, ONE_SIGMA).unwrap_err();
    assert!(err.to_string().contains("too few"), "{err}");
    let mut t: Vec<f64> = (0..100).map(|i| i as f64 * 0.01).collect();
    assert!((uniform_sample_period(&t, 0.05).unwrap() - 0.01).abs() < 1e-12);
    t[50] += 0.004; // a 40% jitter on two steps
    let err = uniform_sample_period(&t, 0.05).unwrap_err();
    assert!(
        matches!(err, AllanError::NonUniform { index: 50, .. }),
        "{err}"
    );
    assert!(err.to_string().contains("not uniform"));
}

/// Overlapping ADEV of white rate noise is sigma / sqrt(m) in expectation; over 200,000 samples
/// the estimate is within a few percent (the one-sigma interval must cover it most of the time).
#[test]
fn white_noise_gives_inverse_sqrt_tau() {
    let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(11);
    let sigma = 0.05;
    let y: Vec<f64> = (0..200_000)
        .map(|_| {
            let z: f64 = StandardNormal.sample(&mut rng);
            sigma * z
        })
        .collect();
    let phase = Phase::from_rates(&y, 0.01).unwrap();
    let curve = AllanCurve::compute(&phase, Deviation::Oadev, &TauSet::Octave, ONE_SIGMA).unwrap();
    let mut covered = 0;
    let checked: Vec<_> = curve.points.iter().filter(|p| p.m <= 1024).collect();
    for p in &checked {
        let expected = sigma / (p.m as f64).sqrt();
        assert!(
            (p.dev_dps / expected - 1.0).abs() < 0.1,
            "m={} {} vs {expected}",
            p.m,
            p.dev_dps
        );
        assert_eq!(p.alpha, 0, "white FM identified at m={}", p.m);
        if p.lo_dps <= expected && expected <= p.hi_dps {
            covered += 1;
        }
    }
    assert!(
        covered * 10 >= checked.len() * 5,
        "one-sigma intervals covered {covered}/{}",
        checked.len()
    );
}

/// Synthetic gyro: white rate noise (ARW N), a sum of Gauss-Markov processes (a flat floor,
/// the bias instability) and a rate random walk (K). The analytic Allan variance of this
/// generator gives the "known" bias instability (its floor / 0.664).
struct SyntheticGyro {
    tau0_s: f64,
    arw_deg_per_sqrt_s: f64,
    rrw_deg_per_s_per_sqrt_s: f64,
    /// (correlation time s, standard deviation deg/s) of each Gauss-Markov process.
    markov: Vec<(f64, f64)>,
}

impl SyntheticGyro {
    fn generate(&self, n: usize, seed: u64) -> Vec<f64> {
        let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(seed);
        let mut normal = move || -> f64 { StandardNormal.sample(&mut rng) };
        let white_sigma = self.arw_deg_per_sqrt_s / self.tau0_s.sqrt();
        let rw_step = self.rrw_deg_per_s_per_sqrt_s * self.tau0_s.sqrt();
        let coeffs: Vec<(f64, f64)> = self
            .markov
            .iter()
            .map(|&(t, s)| {
                let phi = (-self.tau0_s / t).exp();
                (phi, s * (1.0 - phi * phi).sqrt())
            })
            .collect();
        let mut states: Vec<f64> = self.markov.iter().map(|&(_, s)| s * normal()).collect();
        let mut walk = 0.0;
        (0..n)
            .map(|_| {
                walk += rw_step * normal();
                let mut gm = 0.0;
                for (state, &(phi, q)) in states.iter_mut().zip(&coeffs) {
                    *state = phi * *state + q * normal();
                    gm += *state;
                }
                white_sigma * normal() + gm + walk
            })
            .collect()
    }

    /// Analytic Allan variance at tau (continuous-time approximation).
    fn avar(&self, tau: f64) -> f64 {
        let white = self.arw_deg_per_sqrt_s.powi(2) / tau;
        let rrw = self.rrw_deg_per_s_per_sqrt_s.powi(2) * tau / 3.0;
        let gm: f64 = self
            .markov
            .iter()
            .map(|&(t, s)| {
                let x = tau / t;
                2.0 * s * s * t / tau
                    * (1.0 - (3.0 - 4.0 * (-x).exp() + (-2.0 * x).exp()) / (2.0 * x))
            })
            .sum();
        white + rrw + gm
    }
}

#[test]
fn noise_terms_are_recovered_within_ten_percent() {
    let gyro = SyntheticGyro {
        tau0_s: 0.1,
        arw_deg_per_sqrt_s: 0.004,
        rrw_deg_per_s_per_sqrt_s: 5.0e-5,
        markov: vec![(3.0, 0.0012), (30.0, 0.0011)],
    };
    // The known floor: the analytic curve's minimum over log-spaced taus.
    let floor = (0..400)
        .map(|k| 10f64.powf(-1.0 + k as f64 * 0.015))
        .map(|tau| gyro.avar(tau).sqrt())
        .fold(f64::INFINITY, f64::min);
    let known_b = floor / 0.664_282_470_267_960_1 * 3600.0;
    let known_n = gyro.arw_deg_per_sqrt_s * 60.0;
    let known_k = gyro.rrw_deg_per_s_per_sqrt_s * 3600.0 * 60.0;
    let series: Vec<Vec<f64>> = (0..4).map(|seed| gyro.generate(4_000_000, seed)).collect();
    let curves = allan_curves(
        &series,
        gyro.tau0_s,
        Deviation::Oadev,
        &TauSet::LogPerDecade(8),
        ONE_SIGMA,
    )
    .unwrap();
    for (seed, curve) in curves.iter().enumerate() {
        let report = noise_report(curve).unwrap();
        let n = report.arw_deg_per_sqrt_h.as_ref().unwrap().value;
        let k = report.rrw_deg_per_h_per_sqrt_h.as_ref().unwrap().value;
        let b = report.bias_instability_deg_per_h.value;
        eprintln!(
            "seed {seed}: N {n:.4} (known {known_n:.4}) K {k:.3} (known {known_k:.3}) B {b:.3} (known {known_b:.3})"
        );
        assert!(
            (n / known_n - 1.0).abs() < 0.10,
            "seed {seed}: ARW {n} vs {known_n}"
        );
        assert!(
            (k / known_k - 1.0).abs() < 0.10,
            "seed {seed}: RRW {k} vs {known_k}"
        );
        assert!(
            (b / known_b - 1.0).abs() < 0.10,
            "seed {seed}: B {b} vs {known_b}"
        );
        let fit = report.fit.as_ref().unwrap();
        assert!(
            (fit.arw_deg_per_sqrt_h / known_n - 1.0).abs() < 0.10,
            "seed {seed}: fitted ARW {}",
            fit.arw_deg_per_sqrt_h
        );
        assert!(
            (fit.bias_instability_deg_per_h / known_b - 1.0).abs() < 0.10,
            "seed {seed}: fitted B {}",
            fit.bias_instability_deg_per_h
        );
        // On a record this long the fit cannot tell rate random walk from rate ramp apart at
        // the longest taus (few terms there, so little weight), so check the fitted curve itself
        // against the generator's up to 100 s, where the five-term shape holds (the two Gauss-Markov
        // processes make a curved floor the model can only approximate further out).
        for tau in [0.1, 1.0, 10.0, 100.0] {
            let (fitted, known) = (fit.sigma_dps(tau), gyro.avar(tau).sqrt());
            assert!(
                (fitted / known - 1.0).abs() < 0.10,
                "seed {seed}: fitted sigma({tau}) {fitted} vs {known}"
            );
        }
        // Kalibr units: deg/sqrt(s) -> rad/s/sqrt(Hz).
        let density = fit.arw_deg_per_sqrt_h / 60.0 * std::f64::consts::PI / 180.0;
        assert!((report.kalibr.gyroscope_noise_density - density).abs() < 1e-15);
        assert!((report.kalibr.update_rate - 10.0).abs() < 1e-12);
    }
}
