//! Simulated faults across every filter: the paper's servo testbed (its own outlier gyros with
//! bias jumps included) plus, in each run, one gyro that sticks for 40 s and one that saturates
//! at half the run's peak rate. With fault handling on, each filter's mean final heading error
//! over the runs may rise by less than 20% over the same runs without the injected faults;
//! with it off, the test prints how much worse it gets (and checks that it is worse).

use raig_core::config::{BuildContext, FilterConfig};
use raig_core::{Metadata, RateSampling, Recording, Seconds};
use raig_filters::{
    Calibration, CalibrationConfig, CalibrationReference, FaultConfig, HmmFilterConfig,
    KalmanFilterConfig, MeanFilterConfig, OlcFilterConfig, ZuptMeanConfig, run_filter,
};
use raig_sim::{SimConfig, Simulator};

/// Runs per gyro count (the acceptance's 50).
const RUNS: u64 = 50;
/// Each run: 30 s calibration (against truth, as the experiments do) then 2 min of servo
/// motion; shorter than the paper's 10 min so that 600 filter runs fit in CI.
const CALIBRATION_S: f64 = 30.0;
const DURATION_S: f64 = 150.0;
/// The largest allowed rise of the mean error with fault handling on.
const TOLERANCE: f64 = 0.20;

fn filters(n: usize, faults: bool) -> Vec<(&'static str, Box<dyn FilterConfig>)> {
    let f = FaultConfig {
        enabled: faults,
        ..FaultConfig::default()
    };
    // The time-varying Kalman step costs ~100 us at n = 72; the steady-state gain is the same
    // model's limit and runs in CI time.
    let kalman = KalmanFilterConfig {
        gain: if n > 20 {
            raig_filters::GainMode::SteadyState
        } else {
            raig_filters::GainMode::TimeVarying
        },
        faults: f.clone(),
        ..KalmanFilterConfig::default()
    };
    vec![
        (
            "mean",
            Box::new(MeanFilterConfig {
                faults: f.clone(),
                ..MeanFilterConfig::default()
            }),
        ),
        (
            "hmm",
            Box::new(HmmFilterConfig {
                faults: f.clone(),
                ..HmmFilterConfig::default()
            }),
        ),
        ("kalman", Box::new(kalman)),
        (
            "olc",
            Box::new(OlcFilterConfig {
                faults: f.clone(),
                ..OlcFilterConfig::default()
            }),
        ),
        (
            "zupt-mean",
            Box::new(ZuptMeanConfig {
                faults: f,
                ..ZuptMeanConfig::default()
            }),
        ),
    ]
}

/// The run's recording with gyro 0 stuck from 60 s to 100 s and gyro 1 clipped at half the
/// run's peak |rate|.
fn inject(recording: &Recording) -> Recording {
    let n = recording.n_gyros();
    let truth = recording.truth_rate_dps().unwrap();
    let peak = truth.iter().fold(0.0f64, |m, w| m.max(w.abs()));
    let clip = 0.5 * peak;
    let mut out = Recording::new(recording.gyro_names().to_vec(), Metadata::default()).unwrap();
    let mut frozen = None;
    let mut rates = vec![0.0; n];
    for k in 0..recording.len() {
        let frame = recording.frame(k);
        rates.copy_from_slice(frame.rates_dps);
        if (60.0..100.0).contains(&frame.time_s) {
            rates[0] = *frozen.get_or_insert(rates[0]);
        }
        rates[1] = rates[1].clamp(-clip, clip);
        out.push_frame(
            frame.time_s,
            &rates,
            frame.truth_rate_dps,
            frame.truth_heading_deg,
        )
        .unwrap();
    }
    out
}

fn final_error(config: &dyn FilterConfig, recording: &Recording) -> f64 {
    let calibration = Calibration::from_recording(
        recording,
        &CalibrationConfig {
            period: Seconds(CALIBRATION_S),
            reference: CalibrationReference::Truth,
        },
    )
    .unwrap();
    let start = recording.index_after(CALIBRATION_S);
    let run = recording.slice(start..recording.len()).unwrap();
    let dt = run.sample_period_s().unwrap();
    let mut filter = config.build(&BuildContext::new(run.n_gyros(), dt)).unwrap();
    let output = run_filter(
        &mut filter,
        &run,
        &calibration.initial,
        RateSampling::IntervalMean,
    )
    .unwrap();
    let truth = run.truth_heading_deg().unwrap();
    let truth_change = truth[truth.len() - 1] - truth[0];
    (output.heading_deg.last().unwrap() - truth_change).abs()
}

#[test]
fn fault_handling_keeps_every_filter_within_20_percent_of_its_fault_free_error() {
    let mut failures = Vec::new();
    for n in [10usize, 72] {
        let labels: Vec<&str> = filters(n, true).iter().map(|(l, _)| *l).collect();
        let mut free = vec![0.0; labels.len()];
        let mut on = vec![0.0; labels.len()];
        let mut off = vec![0.0; labels.len()];
        for run in 0..RUNS {
            let config = SimConfig::preset("paper-servo").unwrap().with_overrides(
                Some(Seconds(DURATION_S)),
                Some(1000 + run),
                Some(n),
            );
            let clean = Simulator::new(config).unwrap().into_recording().unwrap();
            let faulty = inject(&clean);
            for (k, ((_, c_on), (_, c_off))) in filters(n, true)
                .iter()
                .zip(filters(n, false).iter())
                .enumerate()
            {
                free[k] += final_error(c_on.as_ref(), &clean) / RUNS as f64;
                on[k] += final_error(c_on.as_ref(), &faulty) / RUNS as f64;
                off[k] += final_error(c_off.as_ref(), &faulty) / RUNS as f64;
            }
        }
        for (k, label) in labels.iter().enumerate() {
            let rise = on[k] / free[k] - 1.0;
            println!(
                "n = {n:2} {label:10}: mean |heading error| {:.3} deg fault-free, {:.3} with faults (handling on, {:+.1}%), {:.3} with handling off ({:.1}x)",
                free[k],
                on[k],
                100.0 * rise,
                off[k],
                off[k] / free[k]
            );
            if rise >= TOLERANCE {
                failures.push(format!("n = {n} {label}: +{:.1}%", 100.0 * rise));
            }
            if off[k] <= on[k] {
                failures.push(format!(
                    "n = {n} {label}: handling off is not worse than on"
                ));
            }
        }
    }
    assert!(failures.is_empty(), "{failures:?}");
}
