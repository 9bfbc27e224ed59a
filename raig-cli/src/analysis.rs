//! The noise-characterisation subcommands: `raig allan`, `raig noise`, `raig correlate` and
//! `raig scaling`, sharing one loader (uniform sampling checked, the all-gyro mean added).

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use clap::Args;
use raig_core::units;
use raig_models::allan::deviation::uniform_sample_period;
use raig_models::allan::{
    AllanCurve, Deviation, EDF_METHOD, NoiseReport, ONE_SIGMA, Phase, TauSet, correlation_matrix,
    noise_report, virtual_gyro_scaling,
};
use rayon::prelude::*;
use serde::Serialize;

use super::columns::{ColumnArgs, ensure_parent, parse_seconds};
use raig_bench::plot::{Figure, Series, Style, heatmap, scaling_figure};

/// Rates per gyro (deg/s) at a uniform sample period.
struct Loaded {
    names: Vec<String>,
    series: Vec<Vec<f64>>,
    tau0_s: f64,
}

fn load(columns: &ColumnArgs, jitter: f64, with_mean: bool) -> anyhow::Result<Loaded> {
    let (recording, _) = columns.read()?;
    let tau0_s = uniform_sample_period(recording.time_s(), jitter)
        .with_context(|| format!("{}", columns.input.display()))?;
    let mut names: Vec<String> = recording.gyro_names().to_vec();
    let n = recording.n_gyros();
    let series: Vec<Vec<f64>> = if n == 1 {
        // One gyro: its rates are the recording's buffer, taken over without a copy.
        vec![recording.into_columns().rates_dps]
    } else {
        let mut series: Vec<Vec<f64>> = (0..n)
            .map(|g| recording.gyro_rates_dps(g).collect())
            .collect();
        if with_mean {
            let mean = recording
                .rates_dps()
                .chunks_exact(n)
                .map(|f| f.iter().sum::<f64>() / n as f64)
                .collect();
            names.push("mean".into());
            series.push(mean);
        }
        series
    };
    Ok(Loaded {
        names,
        series,
        tau0_s,
    })
}

/// Write a table to `path`, or print it when no path was given.
fn write_or_print(path: Option<&Path>, text: &str) -> anyhow::Result<()> {
    match path {
        Some(path) => {
            ensure_parent(path)?;
            raig_io::write_atomic(path, text.as_bytes())
                .with_context(|| format!("cannot write {}", path.display()))?;
            eprintln!("wrote {}", path.display());
        }
        None => print!("{text}"),
    }
    Ok(())
}

fn parse_percent(text: &str) -> Result<f64, String> {
    let number = text.strip_suffix('%').unwrap_or(text);
    match number.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v / 100.0),
        _ => Err(format!(
            "expected a positive percentage such as 5%, found `{text}`"
        )),
    }
}

/// Options shared by the Allan-based commands.
#[derive(Debug, Args)]
pub struct AllanOptions {
    /// Averaging times: octave (1, 2, 4... samples), decade (1, 2, 4, 10...), all, or log:N
    /// (N per decade).
    #[arg(long, default_value = "octave", value_parser = |s: &str| s.parse::<TauSet>())]
    taus: TauSet,
    /// Largest timestamp jitter accepted, as a percentage of the nominal period.
    #[arg(long, default_value = "5%", value_parser = parse_percent, value_name = "PERCENT")]
    jitter_tolerance: f64,
}

/// Arguments of `raig allan`.
#[derive(Debug, Args)]
pub struct AllanArgs {
    #[command(flatten)]
    columns: ColumnArgs,
    #[command(flatten)]
    options: AllanOptions,
    /// Deviations to compute (comma-separated): adev, oadev, mdev, hdev, ohdev.
    #[arg(long, value_delimiter = ',', default_value = "oadev,adev,mdev,hdev,ohdev",
          value_parser = |s: &str| s.parse::<Deviation>())]
    deviations: Vec<Deviation>,
    /// Long-form CSV: gyro, tau_s, m, n_terms, then per deviation its value, one-sigma bounds
    /// and terms (deg/s). Cells of a deviation with fewer than 2 terms at a tau stay empty.
    #[arg(short, long, value_name = "allan.csv")]
    output: Option<PathBuf>,
    /// Log-log PNG of the overlapping Allan deviation (deg/h) with slope lines and read-offs.
    #[arg(long, value_name = "allan.png")]
    plot: Option<PathBuf>,
    /// Print the curves as JSON on stdout.
    #[arg(long)]
    json: bool,
}

#[derive(Serialize)]
struct GyroCurves<'a> {
    gyro: &'a str,
    curves: Vec<AllanCurve>,
}

/// Each series' curves of `deviations`; the series are taken (each becomes its phase's
/// buffer, so a long record costs no second copy) and `loaded.series` is left empty.
fn curves_for(
    loaded: &mut Loaded,
    deviations: &[Deviation],
    taus: &TauSet,
) -> anyhow::Result<Vec<Vec<AllanCurve>>> {
    let tau0_s = loaded.tau0_s;
    std::mem::take(&mut loaded.series)
        .into_par_iter()
        .zip(&loaded.names)
        .map(|(rates, name)| {
            let phase =
                Phase::from_rates_vec(rates, tau0_s).with_context(|| format!("gyro `{name}`"))?;
            deviations
                .iter()
                .map(|&d| {
                    AllanCurve::compute(&phase, d, taus, ONE_SIGMA)
                        .with_context(|| format!("gyro `{name}`, {d}"))
                })
                .collect()
        })
        .collect()
}

pub fn run_allan(args: &AllanArgs) -> anyhow::Result<()> {
    if args.deviations.is_empty() {
        bail!("--deviations: name at least one of adev, oadev, mdev, hdev, ohdev");
    }
    let mut loaded = load(&args.columns, args.options.jitter_tolerance, true)?;
    let curves = curves_for(&mut loaded, &args.deviations, &args.options.taus)?;
    for (name, gyro_curves) in loaded.names.iter().zip(&curves) {
        for c in gyro_curves {
            if !c.skipped.is_empty() {
                let taus: Vec<String> = c
                    .skipped
                    .iter()
                    .map(|(m, _)| format!("{}", *m as f64 * c.tau0_s))
                    .collect();
                eprintln!(
                    "note: gyro `{name}`, {}: tau {} s skipped, fewer than 2 terms",
                    c.deviation,
                    taus.join(", ")
                );
            }
        }
    }
    if let Some(path) = &args.output {
        write_allan_csv(path, &loaded, &args.deviations, &curves)?;
        eprintln!("wrote {}", path.display());
    }
    if let Some(path) = &args.plot {
        let oadev: Vec<&AllanCurve> = curves
            .iter()
            .filter_map(|cs| {
                cs.iter()
                    .find(|c| c.deviation == Deviation::Oadev)
                    .or(cs.first())
            })
            .collect();
        allan_figure(&args.columns.input, &loaded.names, &oadev)
            .save_png(path, 1000, 700)
            .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        eprintln!("wrote {}", path.display());
    }
    if args.json {
        let out: Vec<GyroCurves> = loaded
            .names
            .iter()
            .zip(curves)
            .map(|(gyro, curves)| GyroCurves { gyro, curves })
            .collect();
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else if args.output.is_none() && args.plot.is_none() {
        // A readable summary when nothing else was asked for.
        for (name, cs) in loaded.names.iter().zip(&curves) {
            let c = &cs[0];
            println!("# gyro {name}: {} (deg/s), EDF: {EDF_METHOD}", c.deviation);
            println!(
                "{:>12} {:>10} {:>14} {:>14} {:>14}",
                "tau_s",
                "n_terms",
                c.deviation.name(),
                "lo",
                "hi"
            );
            for p in &c.points {
                println!(
                    "{:>12.4} {:>10} {:>14.6e} {:>14.6e} {:>14.6e}",
                    p.tau_s, p.n_terms, p.dev_dps, p.lo_dps, p.hi_dps
                );
            }
        }
    }
    Ok(())
}

fn write_allan_csv(
    path: &Path,
    loaded: &Loaded,
    deviations: &[Deviation],
    curves: &[Vec<AllanCurve>],
) -> anyhow::Result<()> {
    use std::io::Write;
    ensure_parent(path)?;
    let file = raig_io::AtomicFile::create(path)
        .with_context(|| format!("cannot create {}", path.display()))?;
    let mut w = std::io::BufWriter::new(file);
    let mut header = vec![
        "gyro".to_string(),
        "tau_s".into(),
        "m".into(),
        "n_terms".into(),
    ];
    for d in deviations {
        let n = d.name();
        header.extend([
            n.to_string(),
            format!("{n}_lo"),
            format!("{n}_hi"),
            format!("{n}_n_terms"),
        ]);
    }
    writeln!(w, "{}", header.join(","))?;
    let mut buffer = ryu::Buffer::new();
    for (name, cs) in loaded.names.iter().zip(curves) {
        let mut ms: Vec<usize> = cs
            .iter()
            .flat_map(|c| c.points.iter().map(|p| p.m))
            .collect();
        ms.sort_unstable();
        ms.dedup();
        for m in ms {
            let points: Vec<Option<&raig_models::allan::CurvePoint>> = cs
                .iter()
                .map(|c| c.points.iter().find(|p| p.m == m))
                .collect();
            let n_terms = points.iter().flatten().next().map_or(0, |p| p.n_terms);
            let mut row = format!(
                "{name},{},{m},{n_terms}",
                buffer.format(m as f64 * loaded.tau0_s)
            );
            for p in &points {
                match p {
                    Some(p) => {
                        for v in [p.dev_dps, p.lo_dps, p.hi_dps] {
                            row.push(',');
                            row.push_str(buffer.format(v));
                        }
                        row.push_str(&format!(",{}", p.n_terms));
                    }
                    None => row.push_str(",,,,"),
                }
            }
            writeln!(w, "{row}")?;
        }
    }
    w.into_inner().map_err(|e| e.into_error())?.commit()?;
    Ok(())
}

fn allan_figure(input: &Path, names: &[String], curves: &[&AllanCurve]) -> Figure {
    let many = names.len() > 6;
    let mut series = Vec::new();
    let mut marks = Vec::new();
    for (i, (name, c)) in names.iter().zip(curves).enumerate() {
        let is_mean = name == "mean";
        let points = c
            .points
            .iter()
            .map(|p| (p.tau_s, units::deg_per_h(p.dev_dps)))
            .collect();
        series.push(Series {
            label: if many && !is_mean {
                String::new()
            } else {
                name.clone()
            },
            points,
            style: if is_mean || !many {
                Style::LineMarkers
            } else {
                Style::Line
            },
            color: if many && !is_mean { None } else { Some(i) },
        });
    }
    // Slope lines and read-off points of the last curve (the mean, or the only gyro).
    if let Some(c) = curves.last()
        && let Some(report) = noise_report(c)
    {
        let (t0, t1) = (c.points[0].tau_s, c.points[c.points.len() - 1].tau_s);
        let line = |slope: f64, at: f64, value_dph: f64| -> Vec<(f64, f64)> {
            [t0, t1]
                .iter()
                .map(|&t| (t, value_dph * (t / at).powf(slope)))
                .collect()
        };
        if let Some(arw) = &report.arw_deg_per_sqrt_h {
            let at1 = units::deg_per_h(units::arw_density_dps_per_sqrt_hz(arw.value));
            series.push(Series {
                label: "slope -1/2 (ARW)".into(),
                points: line(-0.5, 1.0, at1),
                style: Style::Dashed,
                color: Some(1),
            });
            marks.push((1.0, at1, format!(" N = {:.3} deg/sqrt(h)", arw.value)));
        }
        if let Some(rrw) = &report.rrw_deg_per_h_per_sqrt_h {
            let at3 = units::deg_per_h(units::rrw_dps_per_sqrt_s(rrw.value));
            series.push(Series {
                label: "slope +1/2 (RRW)".into(),
                points: line(0.5, 3.0, at3),
                style: Style::Dashed,
                color: Some(2),
            });
        }
        let floor = report.bias_stability_deg_per_h;
        series.push(Series {
            label: "floor (bias stability)".into(),
            points: vec![(t0, floor), (t1, floor)],
            style: Style::Dashed,
            color: Some(3),
        });
        marks.push((
            report.tau_at_minimum_s,
            floor,
            format!(" min {floor:.3} deg/h at {:.0} s", report.tau_at_minimum_s),
        ));
    }
    Figure {
        title: format!(
            "Overlapping Allan deviation: {}",
            input
                .file_name()
                .map_or(String::new(), |f| f.to_string_lossy().into_owned())
        ),
        x_label: "averaging time tau (s)".into(),
        y_label: "Allan deviation (deg/h)".into(),
        log_x: true,
        log_y: true,
        series,
        marks,
    }
}

/// Arguments of `raig noise`.
#[derive(Debug, Args)]
pub struct NoiseArgs {
    #[command(flatten)]
    columns: ColumnArgs,
    #[command(flatten)]
    options: AllanOptions,
    /// Write Kalibr's imu.yaml (gyroscope noise density and random walk) for the all-gyro mean,
    /// or for the only gyro.
    #[arg(long, value_name = "imu.yaml")]
    kalibr: Option<PathBuf>,
    /// Write a Kalman filter config (TOML) from the individual gyros' terms (their medians):
    /// `sigma_dps = N / 60 / sqrt(dt)` from the angle random walk N (deg/sqrt(h)) at the
    /// recording's sample period dt, and a `rate-random-walk` bias with the rate random walk K
    /// (deg/h/sqrt(h)), which the filter turns into `q_bias = (K / 216000)^2` (deg/s)^2/s.
    #[arg(long, value_name = "KALMAN.toml")]
    kalman_config: Option<PathBuf>,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
}

/// The median of `values` (`None` when empty): the experiments' median.
fn median_of(values: Vec<f64>) -> Option<f64> {
    (!values.is_empty()).then(|| raig_bench::experiment::stats::median(&values))
}

/// The Kalman config `raig noise --kalman-config` writes: the IEEE-952 ARW and RRW of the
/// individual gyros (medians; the five-term fit's where the read-off saw no slope) as the
/// filter's white-noise sigma and bias random walk.
fn kalman_from_noise(
    reports: &[GyroNoise<'_>],
    sample_period_s: f64,
    source: &str,
) -> anyhow::Result<String> {
    let gyros: Vec<&GyroNoise<'_>> = reports.iter().filter(|r| r.gyro != "mean").collect();
    // A term's median over the gyros: the read-off, or the fit's value where it saw no slope.
    let median_term = |read_off: fn(&NoiseReport) -> Option<f64>,
                       fitted: fn(&raig_models::allan::FittedTerms) -> f64| {
        median_of(
            gyros
                .iter()
                .filter_map(|r| read_off(&r.terms).or(r.terms.fit.as_ref().map(fitted)))
                .filter(|v| *v > 0.0)
                .collect(),
        )
    };
    let arw = median_term(
        |t| t.arw_deg_per_sqrt_h.as_ref().map(|x| x.value),
        |f| f.arw_deg_per_sqrt_h,
    )
    .context("--kalman-config: no gyro shows an angle random walk (slope -1/2); the record is too short or too coarse")?;
    let rrw = median_term(
        |t| t.rrw_deg_per_h_per_sqrt_h.as_ref().map(|x| x.value),
        |f| f.rrw_deg_per_h_per_sqrt_h,
    )
    .context("--kalman-config: no gyro shows a rate random walk (slope +1/2); record longer (hours) to see it")?;
    let sigma_dps = units::arw_density_dps_per_sqrt_hz(arw) / sample_period_s.sqrt();
    Ok(format!(
        "# Kalman filter from the noise terms of {source} (raig noise --kalman-config):\n\
         # median ARW N = {arw} deg/sqrt(h) -> sigma_dps = N / 60 / sqrt({sample_period_s} s);\n\
         # median RRW K = {rrw} deg/h/sqrt(h) -> q_bias = (K / 216000)^2 = {q:e} (deg/s)^2/s.\n\
         type = \"kalman\"\n\
         sigma_dps = {sigma_dps:?}\n\
         \n\
         [bias]\n\
         type = \"rate-random-walk\"\n\
         rrw_deg_per_h_per_sqrt_h = {rrw:?}\n",
        q = units::rrw_dps_per_sqrt_s(rrw).powi(2),
    ))
}

#[derive(Serialize)]
struct GyroNoise<'a> {
    gyro: &'a str,
    terms: NoiseReport,
}

fn fmt_opt(t: &Option<raig_models::allan::ReadOffTerm>) -> String {
    t.as_ref().map_or("not seen".into(), |t| {
        format!(
            "{:.4} ({:.3}-{:.3} s)",
            t.value, t.tau_range_s.0, t.tau_range_s.1
        )
    })
}

pub fn run_noise(args: &NoiseArgs) -> anyhow::Result<()> {
    let mut loaded = load(&args.columns, args.options.jitter_tolerance, true)?;
    let taus = raig_models::allan::noise_taus(&args.options.taus);
    let curves = curves_for(&mut loaded, &[Deviation::Oadev], &taus)?;
    let mut reports = Vec::new();
    for (name, cs) in loaded.names.iter().zip(&curves) {
        let report =
            noise_report(&cs[0]).with_context(|| format!("gyro `{name}`: the curve is empty"))?;
        if report.fit.is_none() {
            eprintln!(
                "note: gyro `{name}`: fewer than 5 tau values, the five-term fit is skipped (record too short)"
            );
        }
        reports.push(GyroNoise {
            gyro: name,
            terms: report,
        });
    }
    if let Some(path) = &args.kalibr {
        let last = reports.last().context("no gyros")?;
        ensure_parent(path)?;
        let source = format!("{} (gyro `{}`)", args.columns.input.display(), last.gyro);
        raig_io::write_atomic(path, last.terms.kalibr.to_yaml(&source).as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))?;
        eprintln!("wrote {}", path.display());
    }
    if let Some(path) = &args.kalman_config {
        ensure_parent(path)?;
        let dt = loaded.tau0_s;
        let text = kalman_from_noise(&reports, dt, &args.columns.input.display().to_string())?;
        raig_io::write_atomic(path, text.as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))?;
        eprintln!("wrote {}", path.display());
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&reports)?);
        return Ok(());
    }
    println!(
        "IEEE Std 952 noise terms from the overlapping Allan deviation (read-off: line of the term's slope over the tau range shown)"
    );
    for r in &reports {
        let t = &r.terms;
        println!("\ngyro {}", r.gyro);
        println!(
            "  quantization Q           {} deg",
            fmt_opt(&t.quantization_deg)
        );
        println!(
            "  angle random walk N      {} deg/sqrt(h)",
            fmt_opt(&t.arw_deg_per_sqrt_h)
        );
        if let Some(a) = t.adev_at_1s_deg_per_sqrt_h {
            println!("  OADEV at tau = 1 s       {a:.4} deg/sqrt(h)");
        }
        println!(
            "  bias stability (min)     {:.4} deg/h at tau = {:.2} s{}",
            t.bias_stability_deg_per_h,
            t.tau_at_minimum_s,
            if t.floor_reached {
                ""
            } else {
                " (curve still falling: an upper bound)"
            }
        );
        println!(
            "  bias instability B       {:.4} deg/h (minimum / 0.664)",
            t.bias_instability_deg_per_h.value
        );
        println!(
            "  rate random walk K       {} deg/h/sqrt(h)",
            fmt_opt(&t.rrw_deg_per_h_per_sqrt_h)
        );
        println!(
            "  rate ramp R              {} deg/h^2",
            fmt_opt(&t.rate_ramp_deg_per_h2)
        );
        if let Some(f) = &t.fit {
            println!(
                "  fit ({:.3}-{:.0} s, weighted rms residual {:.2}): Q {:.3e} deg, N {:.4} deg/sqrt(h), B {:.4} deg/h, K {:.4} deg/h/sqrt(h), R {:.4} deg/h^2",
                f.tau_range_s.0,
                f.tau_range_s.1,
                f.weighted_rms_residual,
                f.quantization_deg,
                f.arw_deg_per_sqrt_h,
                f.bias_instability_deg_per_h,
                f.rrw_deg_per_h_per_sqrt_h,
                f.rate_ramp_deg_per_h2
            );
        }
        println!(
            "  Kalibr: gyroscope_noise_density {:.4e} rad/s/sqrt(Hz), gyroscope_random_walk {:.4e} rad/s^2/sqrt(Hz)",
            t.kalibr.gyroscope_noise_density, t.kalibr.gyroscope_random_walk
        );
    }
    Ok(())
}

/// Arguments of `raig correlate`.
#[derive(Debug, Args)]
pub struct CorrelateArgs {
    #[command(flatten)]
    columns: ColumnArgs,
    /// Low-pass averaging time before correlating (block means), e.g. 10s.
    #[arg(long, default_value = "10s", value_parser = parse_seconds)]
    averaging: raig_core::Seconds,
    /// Largest timestamp jitter accepted, as a percentage of the nominal period.
    #[arg(long, default_value = "5%", value_parser = parse_percent, value_name = "PERCENT")]
    jitter_tolerance: f64,
    /// CSV matrix: first column `gyro`, then one column per gyro.
    #[arg(short, long, value_name = "corr.csv")]
    output: Option<PathBuf>,
    /// PNG heatmap (blue negative, red positive).
    #[arg(long, value_name = "corr.png")]
    plot: Option<PathBuf>,
}

pub fn run_correlate(args: &CorrelateArgs) -> anyhow::Result<()> {
    let loaded = load(&args.columns, args.jitter_tolerance, false)?;
    let matrix = correlation_matrix(
        &loaded.names,
        &loaded.series,
        loaded.tau0_s,
        args.averaging.as_secs(),
    )?;
    let n = matrix.names.len();
    let mut text = format!("gyro,{}\n", matrix.names.join(","));
    for i in 0..n {
        let row: Vec<String> = (0..n).map(|j| format!("{:.6}", matrix.get(i, j))).collect();
        text.push_str(&format!("{},{}\n", matrix.names[i], row.join(",")));
    }
    write_or_print(args.output.as_deref(), &text)?;
    if let Some(path) = &args.plot {
        let off: f64 = (0..n * n)
            .filter(|k| k / n != k % n)
            .map(|k| matrix.values[k].abs())
            .fold(0.0, f64::max);
        let limit = if off > 0.0 { off } else { 1.0 };
        let title = format!(
            "Correlation of {}-s means ({} blocks)",
            args.averaging.as_secs(),
            matrix.blocks
        );
        heatmap(path, &title, &matrix.names, &matrix.values, limit)
            .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        eprintln!("wrote {}", path.display());
    }
    Ok(())
}

/// Arguments of `raig scaling`.
#[derive(Debug, Args)]
pub struct ScalingArgs {
    #[command(flatten)]
    columns: ColumnArgs,
    /// Random gyro subsets per n.
    #[arg(long, default_value_t = 10)]
    draws: usize,
    /// Seed of the subset draws.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Largest timestamp jitter accepted, as a percentage of the nominal period.
    #[arg(long, default_value = "5%", value_parser = parse_percent, value_name = "PERCENT")]
    jitter_tolerance: f64,
    /// CSV: n, draws, arw_deg_per_sqrt_h, bias_stability_deg_per_h and their 1/sqrt(n) lines.
    #[arg(short, long, value_name = "scaling.csv")]
    output: Option<PathBuf>,
    /// PNG: both quantities against n, log-log, with the 1/sqrt(n) lines.
    #[arg(long, value_name = "scaling.png")]
    plot: Option<PathBuf>,
}

pub fn run_scaling(args: &ScalingArgs) -> anyhow::Result<()> {
    let loaded = load(&args.columns, args.jitter_tolerance, false)?;
    let ns: Vec<usize> = (1..=loaded.series.len()).collect();
    let rows = virtual_gyro_scaling(&loaded.series, loaded.tau0_s, &ns, args.draws, args.seed)?;
    let records: Vec<Vec<String>> = rows
        .iter()
        .map(|r| r.values().iter().map(f64::to_string).collect())
        .collect();
    let text = String::from_utf8(raig_io::table_csv_bytes(
        &raig_models::allan::ScalingRow::COLUMNS,
        &records,
    ))
    .expect("CSV of numbers is UTF-8");
    write_or_print(args.output.as_deref(), &text)?;
    if let Some(path) = &args.plot {
        scaling_figure(&rows)
            .save_png(path, 900, 650)
            .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        eprintln!("wrote {}", path.display());
    }
    Ok(())
}
