//! raig's side of the `cargo xtask bench` peer comparisons: runs one raig kernel on the data the
//! peer script wrote and prints the values and the best wall time as JSON on stdout.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, bail};
use clap::{Parser, Subcommand};
use raig_models::allan::{AllanCurve, Deviation, ONE_SIGMA, Phase, TauSet};

#[derive(Debug, Parser)]
#[command(about = "raig kernels timed for side-by-side peer comparisons")]
struct Args {
    #[command(subcommand)]
    kernel: Kernel,
}

#[derive(Debug, Subcommand)]
enum Kernel {
    /// Overlapping Allan deviation of raw little-endian float64 rate data.
    Oadev {
        /// The raw data file.
        #[arg(long)]
        data: PathBuf,
        /// Sample rate, Hz.
        #[arg(long, default_value_t = 100.0)]
        rate_hz: f64,
        /// File holding the averaging factors, comma-separated.
        #[arg(long)]
        factors_file: PathBuf,
        /// Worker threads (rayon); 0 for all cores.
        #[arg(long, default_value_t = 0)]
        threads: usize,
        /// Runs; the best time is reported.
        #[arg(long, default_value_t = 3)]
        repeat: usize,
    },
    /// Read a CSV recording (`t_s` and every other column a gyro) with `raig_io::read_csv`,
    /// as `raig info` and `raig filter` do, for pandas' `read_csv` on the same file.
    Csv {
        /// The CSV file.
        #[arg(long)]
        file: PathBuf,
        /// Worker threads (rayon); 0 for all cores.
        #[arg(long, default_value_t = 0)]
        threads: usize,
        /// Runs; the best time is reported.
        #[arg(long, default_value_t = 3)]
        repeat: usize,
    },
    /// The dense forward algorithm on a 128-state problem: writes the transition matrix and the
    /// frame likelihoods as raw float64 files and raig's log-likelihood and time per step as
    /// JSON, for hmmlearn's `forward_scaling` on the same arrays.
    HmmDense {
        /// States.
        #[arg(long, default_value_t = 128)]
        states: usize,
        /// Frames.
        #[arg(long, default_value_t = 20_000)]
        frames: usize,
        /// Folder for the arrays and the JSON.
        #[arg(long)]
        out: PathBuf,
    },
    /// The time-varying Kalman filter on a simulated paper-servo recording: writes the case
    /// (model matrices, readings, raig's rates, raig's time per step) as JSON for filterpy.
    Kalman {
        /// Gyros.
        #[arg(long, default_value_t = 8)]
        n: usize,
        /// Filtered frames (after a 10-s calibration).
        #[arg(long, default_value_t = 600)]
        frames: usize,
        /// Uniform correlation of noise and drift.
        #[arg(long, default_value_t = -0.01, allow_hyphen_values = true)]
        rho: f64,
        /// Use the calibration's empirical correlation instead of `rho`.
        #[arg(long)]
        empirical: bool,
        /// One noise level for every gyro (the calibration's root mean square sigma).
        #[arg(long)]
        pooled: bool,
        /// The time-varying algorithm: auto, dense or structured.
        #[arg(long, default_value = "auto")]
        algorithm: String,
        /// Simulator seed.
        #[arg(long, default_value_t = 7)]
        seed: u64,
        /// Where to write the case.
        #[arg(long)]
        out: PathBuf,
    },
}

fn read_f64(path: &Path) -> anyhow::Result<Vec<f64>> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    if bytes.len() % 8 != 0 {
        bail!(
            "{}: {} bytes is not a whole number of float64 values",
            path.display(),
            bytes.len()
        );
    }
    Ok(bytes
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
        .collect())
}

fn main() -> anyhow::Result<()> {
    match Args::parse().kernel {
        Kernel::Oadev {
            data,
            rate_hz,
            factors_file,
            threads,
            repeat,
        } => oadev_case(&data, rate_hz, &factors_file, threads, repeat)?,
        Kernel::Csv {
            file,
            threads,
            repeat,
        } => csv_case(&file, threads, repeat)?,
        Kernel::Kalman {
            n,
            frames,
            rho,
            empirical,
            pooled,
            algorithm,
            seed,
            out,
        } => {
            // The published filter, as filterpy runs it: no fault monitor.
            let mut config = raig_filters::KalmanFilterConfig::uniform(rho);
            config.faults.enabled = false;
            if empirical {
                config.correlation = raig_filters::CorrelationSpec::Empirical;
            }
            if pooled {
                config.noise_level = raig_filters::NoiseLevel::Pooled;
            }
            config.algorithm = match algorithm.as_str() {
                "auto" => raig_filters::KalmanAlgorithm::Auto,
                "dense" => raig_filters::KalmanAlgorithm::Dense,
                "structured" => raig_filters::KalmanAlgorithm::Structured,
                other => anyhow::bail!("--algorithm {other}: expected auto, dense or structured"),
            };
            kalman_case(n, frames, &config, seed, &out)?
        }
        Kernel::HmmDense {
            states,
            frames,
            out,
        } => hmm_dense_case(states, frames, &out)?,
    }
    Ok(())
}

/// Overlapping Allan deviation of the rates in `data` at the factors in `factors_file`, timed
/// as the deviations alone and as the full curve `raig allan` makes; JSON on stdout.
fn oadev_case(
    data: &Path,
    rate_hz: f64,
    factors_file: &Path,
    threads: usize,
    repeat: usize,
) -> anyhow::Result<()> {
    let y = read_f64(data)?;
    let text = std::fs::read_to_string(factors_file)
        .with_context(|| format!("cannot read {}", factors_file.display()))?;
    let factors = text
        .trim()
        .split(',')
        .map(|f| {
            f.parse::<usize>()
                .with_context(|| format!("{}: `{f}` is not a factor", factors_file.display()))
        })
        .collect::<anyhow::Result<Vec<usize>>>()?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    // Timed from rates to deviations, the data load excluded (as on the allantools
    // side): raig forms the angles in the record's own buffer, as a caller with a
    // loaded record does; each repeat gets a fresh copy made outside the timing.
    let tau0 = 1.0 / rate_hz;
    let copy = || {
        let mut v = Vec::with_capacity(y.len() + 1);
        v.extend_from_slice(&y);
        v
    };
    let mut best = f64::INFINITY;
    let mut values = Vec::new();
    for _ in 0..repeat.max(1) {
        let buffer = copy();
        let start = Instant::now();
        values = pool.install(|| -> anyhow::Result<_> {
            let phase = Phase::from_rates_vec(buffer, tau0)?;
            Ok(phase.deviations(Deviation::Oadev, &factors))
        })?;
        best = best.min(start.elapsed().as_secs_f64());
    }
    // The full curve as `raig allan` makes it: from a borrowed record (a new angle
    // buffer) and with chi-squared intervals, which allantools does not compute.
    let mut best_curve = f64::INFINITY;
    for _ in 0..repeat.max(1) {
        let start = Instant::now();
        pool.install(|| -> anyhow::Result<AllanCurve> {
            let phase = Phase::from_rates(&y, tau0)?;
            Ok(AllanCurve::compute(
                &phase,
                Deviation::Oadev,
                &TauSet::Factors(factors.clone()),
                ONE_SIGMA,
            )?)
        })?;
        best_curve = best_curve.min(start.elapsed().as_secs_f64());
    }
    let out = serde_json::json!({
        "peer": "raig",
        "threads": pool.current_num_threads(),
        "seconds": best,
        "seconds_curve": best_curve,
        "m": values.iter().map(|v| v.0).collect::<Vec<_>>(),
        "oadev": values.iter().map(|v| v.1).collect::<Vec<_>>(),
        "n_terms": values.iter().map(|v| v.2).collect::<Vec<_>>(),
    });
    println!("{out}");
    Ok(())
}

/// Reading the CSV `file` (best of `repeat`); JSON on stdout.
fn csv_case(file: &Path, threads: usize, repeat: usize) -> anyhow::Result<()> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    let columns = raig_io::ColumnSelection::default();
    let mut best = f64::INFINITY;
    let mut recording = None;
    for _ in 0..repeat.max(1) {
        let start = Instant::now();
        let (r, _) = pool.install(|| raig_io::read_csv(file, &columns))?;
        best = best.min(start.elapsed().as_secs_f64());
        recording = Some(r);
    }
    let r = recording.context("no run")?;
    let out = serde_json::json!({
        "peer": "raig",
        "threads": pool.current_num_threads(),
        "seconds": best,
        "rows": r.len(),
        "sum_time": r.time_s().iter().sum::<f64>(),
        "sum_rates": r.rates_dps().iter().sum::<f64>(),
    });
    println!("{out}");
    Ok(())
}

fn kalman_case(
    n: usize,
    frames: usize,
    config: &raig_filters::KalmanFilterConfig,
    seed: u64,
    out: &PathBuf,
) -> anyhow::Result<()> {
    use raig_core::config::BuildContext;
    use raig_core::{RateFilter, Seconds};
    use raig_filters::{Calibration, CalibrationReference, KalmanFilter};

    let mut sim = raig_sim::SimConfig::preset("paper-servo")?;
    sim.n_gyros = n;
    sim.seed = seed;
    let dt = 1.0 / sim.log_rate_hz;
    let calibration_frames = (10.0 / dt).round() as usize;
    sim.duration = Seconds((calibration_frames + frames) as f64 * dt);
    let recording = raig_sim::simulate(sim)?;
    let calibration = Calibration::from_segment(
        &recording,
        0..calibration_frames,
        CalibrationReference::Truth,
    )?;
    let context = BuildContext::new(n, dt);
    let params = config.params(&context)?;
    let mut filter = KalmanFilter::new(params, n, dt);
    filter.reset(&calibration.initial)?;
    let model = filter.model().context("a model after reset")?.clone();
    let (algorithm, dense_reason) = filter.algorithm();
    let dense_reason = dense_reason.map(str::to_string);
    let mut readings = Vec::with_capacity(frames);
    let mut rates = Vec::with_capacity(frames);
    let start = Instant::now();
    for k in calibration_frames..recording.len() {
        let frame = recording.frame(k);
        rates.push(filter.step(&frame, dt).rate_dps);
    }
    let seconds_per_step = start.elapsed().as_secs_f64() / rates.len().max(1) as f64;
    for k in calibration_frames..recording.len() {
        readings.push(recording.frame(k).rates_dps.to_vec());
    }
    let case = serde_json::json!({
        "model": model,
        "config": config,
        "algorithm": algorithm.as_str(),
        "dense_reason": dense_reason,
        "readings": readings,
        "raig_rates": rates,
        "raig_seconds_per_step": seconds_per_step,
    });
    std::fs::write(out, serde_json::to_string(&case)?)
        .with_context(|| format!("cannot write {}", out.display()))?;
    Ok(())
}

fn write_f64(path: &Path, values: &[f64]) -> anyhow::Result<()> {
    let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
    std::fs::write(path, bytes).with_context(|| format!("cannot write {}", path.display()))
}

/// A motion-like banded transition matrix and Gaussian frame likelihoods of a wandering
/// signal, deterministic (no seed needed).
fn hmm_dense_case(k: usize, frames: usize, out: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(out)?;
    let mut transition = vec![0.0; k * k];
    for i in 0..k {
        let row = &mut transition[i * k..(i + 1) * k];
        for (j, p) in row.iter_mut().enumerate() {
            let d = i as f64 - j as f64;
            *p = (-0.5 * d * d / 9.0).exp() + 1e-3;
        }
        let sum: f64 = row.iter().sum();
        row.iter_mut().for_each(|p| *p /= sum);
    }
    let start = vec![1.0 / k as f64; k];
    let mut state: u64 = 99;
    let mut uniform = move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut signal = k as f64 / 2.0;
    let mut likelihood = vec![0.0; frames * k];
    for t in 0..frames {
        signal = (signal + (uniform() - 0.5) * 2.0).clamp(0.0, (k - 1) as f64);
        let z = signal + (uniform() - 0.5) * 4.0;
        for j in 0..k {
            let d = j as f64 - z;
            likelihood[t * k + j] = (-0.5 * d * d / 16.0).exp();
        }
    }
    let mut filter = raig_filters::dense::DenseForward::new(&transition, &start)?;
    let mut best = f64::INFINITY;
    for _ in 0..3 {
        filter.reset();
        let t0 = Instant::now();
        for row in likelihood.chunks_exact(k) {
            filter.step(row);
        }
        best = best.min(t0.elapsed().as_secs_f64());
    }
    write_f64(&out.join("transition.f64"), &transition)?;
    write_f64(&out.join("likelihood.f64"), &likelihood)?;
    let json = serde_json::json!({
        "states": k,
        "frames": frames,
        "log_likelihood": filter.log_likelihood(),
        "seconds_per_step": best / frames as f64,
    });
    std::fs::write(out.join("raig.json"), json.to_string())?;
    Ok(())
}
