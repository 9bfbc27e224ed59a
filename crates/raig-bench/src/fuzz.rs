//! A stable-Rust fuzz harness (cargo-fuzz needs nightly): seeded mutations of valid CSV and
//! TOML inputs fed to the readers, and filters fed arbitrary finite frames. A target passes when
//! it returns (`Ok` or an error) without panicking, and a filter never emits a non-finite rate.
//! Run for a bounded time by a test in CI and for longer by `cargo xtask fuzz --minutes N`.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::time::{Duration, Instant};

use raig_core::config::{BuildContext, FilterConfig, from_toml_str};
use raig_core::{Frame, InitialConditions};
use raig_io::ColumnSelection;
use raig_io::sim::SimConfig;
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};

use crate::registry;

/// What a fuzz run found.
#[derive(Clone, Debug, Default)]
pub struct FuzzReport {
    /// Inputs tried, per target (csv, filter-toml, sim-toml, frames, array-toml).
    pub cases: [u64; 5],
    /// Descriptions of the failures (the target, the seed of the case and what went wrong).
    pub failures: Vec<String>,
}

impl FuzzReport {
    /// All inputs tried.
    pub fn total(&self) -> u64 {
        self.cases.iter().sum()
    }
}

const CSV_SEED: &str = "t_s,g0,g1,truth_rate_dps,truth_heading_deg\n0,0.1,-0.2,0,0\n0.01,0.11,-0.19,0,0\n0.02,0.09,-0.21,0,0\n0.03,0.1,-0.2,0,0\n";

const TOKENS: &[&str] = &[
    "nan",
    "inf",
    "-inf",
    "1e308",
    "-1e308",
    "1e-320",
    "0",
    "-0",
    ",",
    "\n",
    "\r\n",
    "\"",
    "=",
    "[",
    "]",
    "{",
    "}",
    "#",
    "t_s",
    "g0",
    "type",
    "\"hmm\"",
    "\"kalman\"",
    "len",
    "step_dps",
    "9999999999999999999999",
    "-1",
    "true",
    "\u{feff}",
    "\0",
    "  ",
    ".",
    "e",
    "1min",
    "h",
];

fn mutate(rng: &mut Xoshiro256PlusPlus, seed: &[u8]) -> Vec<u8> {
    let mut data = seed.to_vec();
    for _ in 0..rng.random_range(1..8) {
        let len = data.len();
        match rng.random_range(0..6) {
            0 if len > 0 => {
                let i = rng.random_range(0..len);
                data[i] ^= 1 << rng.random_range(0..8);
            }
            1 => {
                let i = rng.random_range(0..=len);
                let token = TOKENS[rng.random_range(0..TOKENS.len())];
                data.splice(i..i, token.bytes());
            }
            2 if len > 0 => {
                let a = rng.random_range(0..len);
                let b = (a + rng.random_range(0..16)).min(len);
                data.drain(a..b);
            }
            3 if len > 0 => {
                let a = rng.random_range(0..len);
                let b = (a + rng.random_range(0..32)).min(len);
                let copy = data[a..b].to_vec();
                let i = rng.random_range(0..=data.len());
                data.splice(i..i, copy);
            }
            4 => {
                let i = rng.random_range(0..=len);
                let byte: u8 = rng.random();
                data.insert(i, byte);
            }
            _ if len > 0 => {
                let i = rng.random_range(0..len);
                data[i] = b"0123456789.-e,\n"[rng.random_range(0..15)];
            }
            _ => {}
        }
    }
    data
}

/// Run `f`, turning a panic into a failure message.
fn guarded(report: &mut FuzzReport, what: &str, case: u64, f: impl FnOnce() -> Option<String>) {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(None) => {}
        Ok(Some(problem)) => report
            .failures
            .push(format!("{what} case {case}: {problem}")),
        Err(panic) => {
            let message = panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            report
                .failures
                .push(format!("{what} case {case}: panic: {message}"));
        }
    }
}

fn fuzz_csv(rng: &mut Xoshiro256PlusPlus) -> Option<String> {
    let data = mutate(rng, CSV_SEED.as_bytes());
    let columns = ColumnSelection {
        gyros: if rng.random() {
            vec!["g*".into()]
        } else {
            Vec::new()
        },
        truth_rate: rng.random::<bool>().then(|| "truth_rate_dps".into()),
        truth_heading: rng.random::<bool>().then(|| "truth_heading_deg".into()),
        ..ColumnSelection::default()
    };
    if let Ok((recording, _)) = raig_io::read_csv_from(&data[..], "<fuzz>", &columns)
        && recording.rates_dps().iter().any(|r| !r.is_finite())
    {
        return Some("a non-finite rate was accepted".into());
    }
    None
}

fn filter_seeds() -> Vec<String> {
    registry::FILTERS
        .iter()
        .map(|f| (f.config)())
        .filter_map(|c| raig_core::config::to_toml_string(&c).ok())
        .collect()
}

/// Step `filter` over `frames` arbitrary finite frames; a non-finite rate is a failure.
fn drive(
    filter: &mut dyn raig_core::RateFilter,
    n: usize,
    rng: &mut Xoshiro256PlusPlus,
) -> Option<String> {
    let extremes = [
        0.0, 1e-300, -1e-300, 1e6, -1e6, 1e300, -1e300, 2000.0, -2000.0,
    ];
    let mut rates = vec![0.0; n];
    let mut t = 0.0;
    for k in 0..rng.random_range(1..200) {
        for r in rates.iter_mut() {
            *r = if rng.random_range(0..10) == 0 {
                extremes[rng.random_range(0..extremes.len())]
            } else {
                rng.random_range(-5.0..5.0)
            };
        }
        if rng.random_range(0..20) == 0 {
            rates.fill(extremes[rng.random_range(0..extremes.len())]);
        }
        let dt: f64 =
            [0.01, 1e-9, 1e3, 0.0][rng.random_range(0..4usize).min(if k == 0 { 0 } else { 3 })];
        t += dt.max(1e-9);
        let estimate = filter.step(
            &Frame {
                time_s: t,
                rates_dps: &rates,
                truth_rate_dps: None,
                truth_heading_deg: None,
            },
            dt.max(1e-9),
        );
        if !estimate.rate_dps.is_finite() {
            return Some(format!(
                "{} emitted {} at frame {k}",
                filter.name(),
                estimate.rate_dps
            ));
        }
        if let Some(s) = estimate.rate_std_dps
            && s.is_nan()
        {
            return Some(format!("{} emitted a NaN std at frame {k}", filter.name()));
        }
    }
    None
}

fn initial(n: usize, rng: &mut Xoshiro256PlusPlus) -> InitialConditions {
    let mut init = InitialConditions::zero_bias(n, rng.random_range(0.001..1.0), 0.01);
    for (b, s) in init
        .biases_dps
        .iter_mut()
        .zip(init.noise_std_dps.iter_mut())
    {
        *b = rng.random_range(-2.0..2.0);
        if rng.random_range(0..8) == 0 {
            *s = 0.0;
        }
    }
    let frames = rng.random_range(0..400);
    init.residuals_dps = (0..frames * n)
        .map(|_| rng.random_range(-0.1..0.1))
        .collect();
    init
}

fn fuzz_filter_toml(rng: &mut Xoshiro256PlusPlus, seeds: &[String]) -> Option<String> {
    let seed = &seeds[rng.random_range(0..seeds.len())];
    let data = mutate(rng, seed.as_bytes());
    let text = String::from_utf8_lossy(&data);
    if std::env::var_os("RAIG_FUZZ_SHOW").is_some() {
        eprintln!("--- input ---\n{text}\n-------------");
    }
    let config: Box<dyn FilterConfig> = from_toml_str(&text, "<fuzz>").ok()?;
    let n = rng.random_range(1..6);
    let context = BuildContext::new(n, 0.01);
    let mut filter = config.build(&context).ok()?;
    filter.reset(&initial(n, rng)).ok()?;
    drive(filter.as_mut(), n, rng)
}

fn fuzz_sim_toml(rng: &mut Xoshiro256PlusPlus, seed: &str) -> Option<String> {
    let data = mutate(rng, seed.as_bytes());
    let text = String::from_utf8_lossy(&data);
    let _ = from_toml_str::<SimConfig>(&text, "<fuzz>");
    None
}

fn fuzz_frames(rng: &mut Xoshiro256PlusPlus) -> Option<String> {
    let (name, _) = registry::filter_names()
        .nth(rng.random_range(0..registry::FILTERS.len()))
        .expect("in range");
    let config = registry::filter_config(name).ok()?;
    let n = rng.random_range(1..9);
    let full_scale = rng.random::<bool>().then_some(2000.0);
    let context = BuildContext::new(n, 0.01).with_range(full_scale, None);
    let mut filter = config.build(&context).ok()?;
    filter.reset(&initial(n, rng)).ok()?;
    drive(filter.as_mut(), n, rng)
}

/// A case that runs longer than this is a failure (a hang or an unbounded input): the
/// watchdog prints the case and its target and ends the process, since a thread cannot be
/// stopped from outside.
pub const CASE_LIMIT: Duration = Duration::from_secs(10);

const TARGETS: [&str; 5] = ["csv", "filter-toml", "sim-toml", "frames", "array-toml"];

/// An array file over the CSV seed's columns (a general mounting, a z-only IMU), beside the
/// MIMU4444's shipped file, as seeds of the array target.
const ARRAY_SEED: &str = "time = \"t_s\"\nscale = 1.0\ntruth_rate = { z = \"truth_rate_dps\" }\n[[imu]]\nname = \"a\"\ngyro = { x = \"g0\", z = \"g1\" }\nrpy_deg = [0, 30, 0]\n[[imu]]\nname = \"b\"\ngyro = { z = \"g0\" }\naxes = \"y,-x,z\"\nposition_m = [0.1, 0, 0]\n";

/// Mutated array files: parsed and validated, and where they hold, every body axis planned,
/// described and streamed over the CSV seed; errors, never panics.
fn fuzz_array_toml(rng: &mut Xoshiro256PlusPlus) -> Option<String> {
    let seed = if rng.random::<bool>() {
        ARRAY_SEED
    } else {
        include_str!("../../../arrays/mimu4444-raw.toml")
    };
    let data = mutate(rng, seed.as_bytes());
    let text = String::from_utf8_lossy(&data);
    let description = raig_io::ArrayDescription::from_toml(&text, "<fuzz>").ok()?;
    for axis in raig_core::attitude::Axis::ALL {
        let plan = description.plan(axis);
        let _ = description.describe(&plan);
        if let Ok(mut frames) =
            description.stream_body_axis(CSV_SEED.as_bytes(), "<fuzz>", axis, "<fuzz>")
        {
            while let Ok(Some(frame)) = frames.next_frame() {
                if let Some(v) = frame.rates_dps.iter().find(|v| !v.is_finite()) {
                    return Some(format!("body {axis}: a non-finite reading {v}"));
                }
            }
        }
    }
    None
}

/// The inputs every case draws from.
struct Seeds {
    filters: Vec<String>,
    sim: String,
}

fn seeds() -> Seeds {
    raig_filters::link_registered_configs();
    Seeds {
        filters: filter_seeds(),
        sim: SimConfig::preset("paper-servo")
            .ok()
            .and_then(|c| toml::to_string(&c).ok())
            .unwrap_or_default(),
    }
}

fn one_case(report: &mut FuzzReport, seeds: &Seeds, seed: u64, case: u64) {
    let mut rng =
        Xoshiro256PlusPlus::seed_from_u64(seed ^ case.wrapping_mul(0x9e37_79b9_7f4a_7c15));
    let target = (case % 5) as usize;
    report.cases[target] += 1;
    let what = TARGETS[target];
    match target {
        0 => guarded(report, what, case, || fuzz_csv(&mut rng)),
        1 => guarded(report, what, case, || {
            fuzz_filter_toml(&mut rng, &seeds.filters)
        }),
        2 => guarded(report, what, case, || fuzz_sim_toml(&mut rng, &seeds.sim)),
        3 => guarded(report, what, case, || fuzz_frames(&mut rng)),
        _ => guarded(report, what, case, || fuzz_array_toml(&mut rng)),
    }
}

/// Replay case `case` of the stream from `seed` (to debug a failure a run names).
pub fn replay(seed: u64, case: u64) -> FuzzReport {
    let mut report = FuzzReport::default();
    one_case(&mut report, &seeds(), seed, case);
    report
}

/// Fuzz every target in turn for `budget`, from `seed`; stops early at 20 failures. A case
/// over [`CASE_LIMIT`] ends the process with exit code 3 after naming it.
pub fn run(budget: Duration, seed: u64) -> FuzzReport {
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
    let mut report = FuzzReport::default();
    let seeds = seeds();
    // Panics are caught and reported; keep the default hook from printing each one.
    let hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let start = Instant::now();
    let current = Arc::new(AtomicU64::new(0));
    let started_ms = Arc::new(AtomicU64::new(0));
    let done = Arc::new(AtomicBool::new(false));
    let watchdog = {
        let (current, started_ms, done) = (current.clone(), started_ms.clone(), done.clone());
        std::thread::spawn(move || {
            while !done.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(200));
                let now = start.elapsed().as_millis() as u64;
                let since = started_ms.load(Ordering::Relaxed);
                if now.saturating_sub(since) > CASE_LIMIT.as_millis() as u64
                    && !done.load(Ordering::Relaxed)
                {
                    let case = current.load(Ordering::Relaxed);
                    eprintln!(
                        "fuzz: {} case {case} (seed {seed}) still running after {} s: a hang or an unbounded input (replay: raig-fuzz --seed {seed} --replay {case})",
                        TARGETS[(case % 4) as usize],
                        CASE_LIMIT.as_secs()
                    );
                    std::process::exit(3);
                }
            }
        })
    };
    let mut case = 0u64;
    while start.elapsed() < budget && report.failures.len() < 20 {
        current.store(case, Ordering::Relaxed);
        started_ms.store(start.elapsed().as_millis() as u64, Ordering::Relaxed);
        one_case(&mut report, &seeds, seed, case);
        case += 1;
    }
    done.store(true, Ordering::Relaxed);
    let _ = watchdog.join();
    std::panic::set_hook(hook);
    report
}
