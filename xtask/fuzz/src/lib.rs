//! A stable-Rust fuzz harness (cargo-fuzz needs nightly): seeded mutations of valid CSV and
//! TOML inputs fed to the readers, and filters fed arbitrary finite frames. A target passes when
//! it returns (`Ok` or an error) without panicking, and a filter never emits a non-finite rate.
//! Every 16th case also writes an output to a random kind of target (missing, regular, a
//! symlink to a file outside, a FIFO, a device node when root, a directory, a `.npy` pair whose
//! sidecar is then swapped or edited): the target stays what it was or holds exactly what was
//! written, nothing outside changes, no partial is left, and a mismatched pair is refused.
//! Run for a bounded time by a test in CI and for longer by `cargo xtask fuzz --minutes N`.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::time::{Duration, Instant};

use raig_core::config::{BuildContext, FilterConfig, from_toml_str};
use raig_core::{Frame, InitialConditions};
use raig_io::ColumnSelection;
use raig_sim::SimConfig;
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};

use raig_fuse::registry;

/// What a fuzz run found.
#[derive(Clone, Debug, Default)]
pub struct FuzzReport {
    /// Inputs tried, per target (csv, filter-toml, sim-toml, frames, array-toml, outputs).
    pub cases: [u64; 6],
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
                inputs: &[],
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

const TARGETS: [&str; 6] = [
    "csv",
    "filter-toml",
    "sim-toml",
    "frames",
    "array-toml",
    "outputs",
];

/// One output case in this many (its own index space: the other targets' case numbers, and
/// so the replays of earlier runs, are unchanged).
pub const OUTPUT_EVERY: u64 = 16;

/// The scratch folder of the output target: a FIFO and (as root) a device node made once, a
/// file outside the folder that links point to.
struct OutputScratch {
    dir: tempfile::TempDir,
    fifo: Option<std::path::PathBuf>,
    device: Option<std::path::PathBuf>,
}

fn is_special(path: &std::path::Path) -> bool {
    use std::os::unix::fs::FileTypeExt;
    std::fs::symlink_metadata(path)
        .is_ok_and(|m| m.file_type().is_fifo() || m.file_type().is_char_device())
}

impl OutputScratch {
    fn new() -> Option<Self> {
        let dir = tempfile::tempdir().ok()?;
        std::fs::create_dir(dir.path().join("out")).ok()?;
        std::fs::write(dir.path().join("outside.txt"), "precious\n").ok()?;
        let fifo = dir.path().join("out/fifo");
        let fifo = std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .is_ok_and(|s| s.success())
            .then_some(fifo);
        let device = dir.path().join("out/null");
        let device = std::process::Command::new("mknod")
            .args(["-m", "666"])
            .arg(&device)
            .args(["c", "1", "3"])
            .stderr(std::process::Stdio::null())
            .status()
            .is_ok_and(|s| s.success())
            .then_some(device);
        Some(Self { dir, fifo, device })
    }
}

/// Write `bytes` to a random kind of target in the scratch folder and check what it left.
fn fuzz_outputs(rng: &mut Xoshiro256PlusPlus, scratch: &OutputScratch) -> Option<String> {
    let out = scratch.dir.path().join("out");
    let outside = scratch.dir.path().join("outside.txt");
    let len = rng.random_range(0..4096);
    let bytes: Vec<u8> = (0..len).map(|_| rng.random()).collect();
    let kind = rng.random_range(0..8);
    let name = format!("t{}.bin", rng.random_range(0..4));
    let target = out.join(&name);
    let _ = std::fs::remove_file(&target);
    let problem = match kind {
        // Missing, regular, a symlink to the outside file, a dangling symlink.
        0..=3 => {
            match kind {
                1 => std::fs::write(&target, b"old").ok()?,
                2 => std::os::unix::fs::symlink(&outside, &target).ok()?,
                3 => std::os::unix::fs::symlink(out.join("nowhere"), &target).ok()?,
                _ => {}
            }
            match raig_io::write_atomic(&target, &bytes) {
                Err(e) => Some(format!("writing a kind-{kind} target failed: {e}")),
                Ok(()) => {
                    let meta = std::fs::symlink_metadata(&target).ok()?;
                    (!meta.is_file() || std::fs::read(&target).ok()? != bytes)
                        .then(|| format!("a kind-{kind} target does not hold what was written"))
                }
            }
        }
        // The FIFO, read by a thread.
        4 => {
            let fifo = scratch.fifo.as_ref()?;
            let reader = {
                let fifo = fifo.clone();
                std::thread::spawn(move || std::fs::read(fifo).unwrap_or_default())
            };
            let written = raig_io::write_atomic(fifo, &bytes);
            if written.is_err() {
                // Release the reader.
                let _ = std::fs::OpenOptions::new().write(true).open(fifo);
            }
            let read = reader.join().unwrap_or_default();
            if !is_special(fifo) {
                Some("the FIFO was replaced".into())
            } else if written.is_err() || read != bytes {
                Some(format!(
                    "the FIFO's reader got {} of {} bytes",
                    read.len(),
                    bytes.len()
                ))
            } else {
                None
            }
        }
        // The device node (as root).
        5 => {
            let device = scratch.device.as_ref()?;
            let written = raig_io::write_atomic(device, &bytes);
            (written.is_err() || !is_special(device)).then(|| {
                format!(
                    "the device node: {written:?}, still a device: {}",
                    is_special(device)
                )
            })
        }
        // A directory: refused, left as it is.
        6 => {
            std::fs::create_dir_all(&target).ok()?;
            let refused = raig_io::write_atomic(&target, &bytes).is_err();
            let still = std::fs::symlink_metadata(&target).is_ok_and(|m| m.is_dir());
            let _ = std::fs::remove_dir(&target);
            (!refused || !still).then(|| "a directory target was not refused and kept".into())
        }
        // A .npy pair, its sidecar then swapped with another pair's or edited.
        _ => fuzz_npy_pair(rng, &out),
    };
    if problem.is_some() {
        return problem;
    }
    if std::fs::read(&outside).ok()? != b"precious\n" {
        return Some("the file outside the output folder changed".into());
    }
    let partials: Vec<String> = std::fs::read_dir(&out)
        .ok()?
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".partial"))
        .collect();
    (!partials.is_empty()).then(|| format!("partials left: {partials:?}"))
}

/// Two `.npy` pairs of the same shape; one's sidecar replaced by the other's, or its shape or
/// checksum edited, or left alone: the reader gives exactly the data written or refuses.
fn fuzz_npy_pair(rng: &mut Xoshiro256PlusPlus, out: &std::path::Path) -> Option<String> {
    let rows = rng.random_range(1..50u64);
    let n = rng.random_range(1..4usize);
    let names: Vec<String> = (0..n).map(|i| format!("g{i}")).collect();
    let write = |path: &std::path::Path, offset: f64| -> Option<Vec<f64>> {
        let mut w = raig_io::RecordingWriter::create(
            path,
            &names,
            false,
            rows,
            &raig_core::Metadata::default(),
        )
        .ok()?;
        let mut all = Vec::new();
        for k in 0..rows {
            let rates: Vec<f64> = (0..n)
                .map(|i| offset + (k * 7 + i as u64) as f64 * 0.25)
                .collect();
            w.push(k as f64 * 0.01, &rates, None).ok()?;
            all.extend(rates);
        }
        w.finish().ok()?;
        Some(all)
    };
    let (a, b) = (out.join("a.npy"), out.join("b.npy"));
    let data_a = write(&a, 0.0)?;
    write(&b, 1.0)?;
    let side = raig_io::writer::sidecar_path(&a);
    let edit = rng.random_range(0..4);
    match edit {
        0 => {}
        1 => {
            std::fs::copy(raig_io::writer::sidecar_path(&b), &side).ok()?;
        }
        2 => {
            let text = std::fs::read_to_string(&side).ok()?;
            let edited = text.replacen(&format!("{rows},"), &format!("{},", rows + 1), 1);
            std::fs::write(&side, edited).ok()?;
        }
        _ => {
            let text = std::fs::read_to_string(&side).ok()?;
            let edited = text.replace("\"data_crc32\": ", "\"data_crc32\": 1");
            std::fs::write(&side, edited).ok()?;
        }
    }
    let read = raig_io::read_npy(&a, &ColumnSelection::default());
    match (edit, read) {
        (0, Ok((rec, _))) => {
            (rec.rates_dps() != data_a.as_slice()).then(|| "the pair read back other data".into())
        }
        (0, Err(e)) => Some(format!("a whole pair was refused: {e}")),
        (_, Ok((rec, _))) if rec.rates_dps() != data_a.as_slice() => Some(format!(
            "edit {edit}: a mismatched pair gave other data, silently"
        )),
        _ => None,
    }
}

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

fn output_case(report: &mut FuzzReport, scratch: &OutputScratch, seed: u64, case: u64) {
    let mut rng =
        Xoshiro256PlusPlus::seed_from_u64(!seed ^ case.wrapping_mul(0x9e37_79b9_7f4a_7c15));
    report.cases[5] += 1;
    guarded(report, TARGETS[5], case, || fuzz_outputs(&mut rng, scratch));
}

/// Replay output case `case` of the stream from `seed`.
pub fn replay_output(seed: u64, case: u64) -> FuzzReport {
    let mut report = FuzzReport::default();
    if let Some(scratch) = OutputScratch::new() {
        output_case(&mut report, &scratch, seed, case);
    }
    report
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
                        TARGETS[(case % 5) as usize],
                        CASE_LIMIT.as_secs()
                    );
                    std::process::exit(3);
                }
            }
        })
    };
    let scratch = OutputScratch::new();
    let mut case = 0u64;
    while start.elapsed() < budget && report.failures.len() < 20 {
        current.store(case, Ordering::Relaxed);
        started_ms.store(start.elapsed().as_millis() as u64, Ordering::Relaxed);
        one_case(&mut report, &seeds, seed, case);
        if case.is_multiple_of(OUTPUT_EVERY)
            && let Some(scratch) = &scratch
        {
            output_case(&mut report, scratch, seed, case / OUTPUT_EVERY);
        }
        case += 1;
    }
    done.store(true, Ordering::Relaxed);
    let _ = watchdog.join();
    std::panic::set_hook(hook);
    report
}
