//! The static-testbed analyses of the paper (Figs. 2, 4, 5, 6) from `static.toml`: the file's
//! schema, one typed read-off per figure (`fig5` is shared with the tests), the figures, and
//! the `[[claims]]` judged on each figure's named quantities.

use std::path::Path;

use raig_core::Seconds;
use raig_models::allan::deviation::{DEFAULT_JITTER_TOLERANCE, uniform_sample_period};
use raig_models::allan::{
    AllanCurve, AllanError, PaperFigures, correlation_matrix, paper_curve, paper_figures,
    virtual_gyro_scaling,
};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::FigureSection;
use crate::claims::{Quantities, QuantityClaim};
use crate::experiment::report::{markdown_table, write_error};
use crate::experiment::{ClaimResult, DataSource, ExperimentError};
use crate::plot::{Figure, Series, Style, heatmap, scaling_figure};

/// The static-testbed analyses (`static.toml`).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StaticFile {
    /// The static recording (a simulator preset, or a recording).
    pub data: DataSource,
    /// Block length of the bias curves of Fig. 2.
    #[serde(default = "default_block")]
    pub bias_block: Seconds,
    /// Gyros of the board whose correlation Fig. 4 shows (the first this many).
    #[serde(default = "default_board")]
    pub board_gyros: usize,
    /// Indices (0-based) of the board's gyros mounted at 90 degrees (Fig. 4's middle block).
    #[serde(default = "default_rotated")]
    pub rotated: Vec<usize>,
    /// Averaging time of the correlation (low-pass), s.
    #[serde(default = "default_correlation_s")]
    pub correlation_averaging_s: f64,
    /// Gyro counts of Fig. 6.
    #[serde(default = "default_scaling_n")]
    pub scaling_n: Vec<usize>,
    /// Random draws per n in Fig. 6.
    #[serde(default = "default_draws")]
    pub scaling_draws: usize,
    /// `--quick`: the recording's length.
    #[serde(default)]
    pub quick_duration: Option<Seconds>,
    /// The claims checked on the figures' quantities ([`STATIC_QUANTITIES`]).
    #[serde(default)]
    pub claims: Vec<QuantityClaim>,
}

/// The quantities each static figure offers its `[[claims]]`.
pub const STATIC_QUANTITIES: &[(&str, &[&str])] = &[
    ("Fig. 2", &["bias_spread_slope", "hours", "gyros"]),
    (
        "Fig. 4",
        &["within_board_correlation", "across_board_correlation"],
    ),
    (
        "Fig. 5",
        &[
            "arw_deg_per_sqrt_h",
            "bias_stability_deg_per_h",
            "tau_at_minimum_s",
        ],
    ),
    (
        "Fig. 6",
        &[
            "arw_worst_deviation",
            "arw_worst_deviation_pct",
            "bias_stability_ratio",
            "max_n",
        ],
    ),
];

/// The claims of `spec` about `figure`, judged on its quantities.
fn judge(spec: &StaticFile, figure: &str, quantities: &Quantities) -> Vec<ClaimResult> {
    spec.claims
        .iter()
        .filter(|c| c.figure == figure)
        .map(|c| c.judge(quantities))
        .collect()
}

fn default_block() -> Seconds {
    Seconds(60.0)
}
fn default_board() -> usize {
    24
}
fn default_rotated() -> Vec<usize> {
    (8..16).collect()
}
fn default_correlation_s() -> f64 {
    10.0
}
fn default_scaling_n() -> Vec<usize> {
    vec![1, 2, 4, 8, 16, 32, 72]
}
fn default_draws() -> usize {
    8
}

/// Fig. 5 of a static recording: every gyro's [`paper_curve`], the mean of their
/// [`paper_figures`] (ARW and bias stability, each gyro read off its own curve), the average
/// curve and the tau of its minimum (searched up to a twentieth of `duration_s`, where the
/// curve still has enough clusters).
#[derive(Clone, Debug)]
pub struct Fig5 {
    /// Every gyro's curve.
    pub curves: Vec<AllanCurve>,
    /// Mean ARW over the gyros, deg/sqrt(h).
    pub arw_deg_per_sqrt_h: f64,
    /// Mean bias stability over the gyros, deg/h.
    pub bias_stability_deg_per_h: f64,
    /// Tau of the average curve's minimum, s.
    pub tau_at_minimum_s: f64,
    /// The average curve: (tau s, deviation deg/s).
    pub average: Vec<(f64, f64)>,
}

/// [`Fig5`] of `series` (deg/s, one per gyro) sampled every `tau0_s`, `duration_s` long.
pub fn fig5(series: &[Vec<f64>], tau0_s: f64, duration_s: f64) -> Result<Fig5, AllanError> {
    let curves: Vec<AllanCurve> = series
        .par_iter()
        .map(|s| paper_curve(s, tau0_s))
        .collect::<Result<_, _>>()?;
    let figures: Vec<PaperFigures> = curves.iter().filter_map(paper_figures).collect();
    let count = curves.len() as f64;
    let arw = figures
        .iter()
        .filter_map(|f| f.arw_deg_per_sqrt_h)
        .sum::<f64>()
        / count;
    let stability = figures
        .iter()
        .map(|f| f.bias_stability_deg_per_h)
        .sum::<f64>()
        / count;
    let points = curves.first().map_or(0, |c| c.points.len());
    let average: Vec<(f64, f64)> = (0..points)
        .map(|i| {
            (
                curves[0].points[i].tau_s,
                curves.iter().map(|c| c.points[i].dev_dps).sum::<f64>() / count,
            )
        })
        .collect();
    let tau_min = average
        .iter()
        .filter(|(tau, _)| *tau <= duration_s / 20.0)
        .fold(
            (f64::NAN, f64::INFINITY),
            |b, p| if p.1 < b.1 { *p } else { b },
        )
        .0;
    Ok(Fig5 {
        curves,
        arw_deg_per_sqrt_h: arw,
        bias_stability_deg_per_h: stability,
        tau_at_minimum_s: tau_min,
        average,
    })
}

/// Read and validate `static.toml` (its claims against [`STATIC_QUANTITIES`]), `quick`
/// applying its `quick_duration`.
pub fn load_static(file: &Path, quick: bool) -> Result<StaticFile, ExperimentError> {
    let text = std::fs::read_to_string(file).map_err(|source| ExperimentError::Read {
        path: file.display().to_string(),
        source,
    })?;
    let mut spec: StaticFile = toml::from_str(&text).map_err(|e| ExperimentError::Invalid {
        path: file.display().to_string(),
        message: raig_core::config::toml_error_message(&text, &e),
    })?;
    for (i, claim) in spec.claims.iter().enumerate() {
        claim
            .validate(&format!("claims[{i}]"), STATIC_QUANTITIES)
            .map_err(|message| ExperimentError::Invalid {
                path: file.display().to_string(),
                message,
            })?;
    }
    if quick
        && let (Some(d), DataSource::Simulator { duration, .. }) =
            (spec.quick_duration, &mut spec.data)
    {
        *duration = Some(d);
    }
    Ok(spec)
}

/// Figs. 2, 4, 5 and 6 from the static recording described by `file`.
pub fn static_figures(
    file: &Path,
    quick: bool,
    out_dir: &Path,
) -> Result<Vec<FigureSection>, ExperimentError> {
    let spec = load_static(file, quick)?;
    let base = file.parent().unwrap_or(Path::new("."));
    let invalid = |m: String| ExperimentError::Invalid {
        path: file.display().to_string(),
        message: m,
    };
    // Validate before the (long) simulation.
    spec.data.sim_config(base).map_err(invalid)?;
    eprintln!("static: preparing the data ...");
    let rec = spec.data.load(base).map_err(invalid)?;
    // The sample period every Allan analysis uses (`raig noise`, `raig scaling` too).
    let tau0 = uniform_sample_period(rec.time_s(), DEFAULT_JITTER_TOLERANCE)
        .map_err(|e| invalid(format!("data: {e}")))?;
    let n = rec.n_gyros();
    if spec.board_gyros > n || spec.rotated.iter().any(|i| *i >= spec.board_gyros) {
        return Err(invalid(format!(
            "board_gyros/rotated: the recording has {n} gyros, the board needs {} and rotated indices below it",
            spec.board_gyros
        )));
    }
    let truth = rec.truth_rate_dps().map(<[f64]>::to_vec);
    let series: Vec<Vec<f64>> = (0..n)
        .into_par_iter()
        .map(|g| {
            rec.gyro_rates_dps(g)
                .enumerate()
                .map(|(k, r)| r - truth.as_ref().map_or(0.0, |t| t[k]))
                .collect()
        })
        .collect();
    drop(rec);
    std::fs::create_dir_all(out_dir).map_err(|e| write_error(out_dir, e))?;
    let mut sections = Vec::new();
    let hours = series[0].len() as f64 * tau0 / 3600.0;

    // Fig. 2: bias change of each gyro, block means.
    let block = ((spec.bias_block.as_secs() / tau0).round() as usize).max(1);
    let means: Vec<Vec<f64>> = series
        .par_iter()
        .map(|s| {
            s.chunks_exact(block)
                .map(|c| c.iter().sum::<f64>() / block as f64)
                .collect()
        })
        .collect();
    let blocks = means[0].len();
    let block_h = block as f64 * tau0 / 3600.0;
    let spread_at = |k: usize| {
        let d: Vec<f64> = means.iter().map(|m| m[k] - m[0]).collect();
        let mu = d.iter().sum::<f64>() / d.len() as f64;
        (d.iter().map(|x| (x - mu).powi(2)).sum::<f64>() / (d.len() as f64 - 1.0).max(1.0)).sqrt()
    };
    // Log-log slope of the spread from a twentieth of the record to its end.
    let points: Vec<(f64, f64)> = (1..blocks)
        .filter(|k| *k as f64 * block_h >= hours / 20.0)
        .map(|k| ((k as f64 * block_h).ln(), spread_at(k).ln()))
        .filter(|(_, y)| y.is_finite())
        .collect();
    let slope = least_squares_slope(&points);
    let fig2 = Figure {
        title: format!("Zero-rate bias change of {n} gyros over {hours:.1} h"),
        x_label: "time (h)".into(),
        y_label: format!(
            "bias change since the first block ({}-s means, deg/s)",
            spec.bias_block.as_secs()
        ),
        log_x: false,
        log_y: false,
        series: means
            .iter()
            .enumerate()
            .map(|(g, m)| Series {
                label: String::new(),
                points: m
                    .iter()
                    .enumerate()
                    .map(|(k, v)| ((k as f64 + 0.5) * block_h, v - m[0]))
                    .collect(),
                style: Style::Line,
                color: Some(g),
            })
            .collect(),
        marks: Vec::new(),
    };
    let png = "fig2-biases.png";
    fig2.save_png(&out_dir.join(png), 1000, 650)
        .map_err(|e| write_error(&out_dir.join(png), e))?;
    sections.push(FigureSection {
        figure: "Fig. 2".into(),
        caption: format!("Zero-rate bias of {n} gyros over {hours:.1} hours (static preset)."),
        images: vec![format!("static/{png}")],
        claims: judge(
            &spec,
            "Fig. 2",
            &Quantities::from([
                ("bias_spread_slope", slope),
                ("hours", hours),
                ("gyros", n as f64),
            ]),
        ),
        body: String::new(),
    });

    // Fig. 4: correlation on one board.
    let names: Vec<String> = (1..=spec.board_gyros).map(|i| format!("{i}")).collect();
    let matrix = correlation_matrix(
        &names,
        &series[..spec.board_gyros],
        tau0,
        spec.correlation_averaging_s,
    )
    .map_err(|e| invalid(format!("correlation: {e}")))?;
    let rotated = |i: usize| spec.rotated.contains(&i);
    let (mut same, mut cross, mut n_same, mut n_cross) = (0.0, 0.0, 0usize, 0usize);
    for i in 0..spec.board_gyros {
        for j in 0..spec.board_gyros {
            if i == j {
                continue;
            }
            if rotated(i) == rotated(j) {
                same += matrix.get(i, j);
                n_same += 1;
            } else {
                cross += matrix.get(i, j);
                n_cross += 1;
            }
        }
    }
    let (same, cross) = (same / n_same.max(1) as f64, cross / n_cross.max(1) as f64);
    let values: Vec<f64> = (0..spec.board_gyros)
        .flat_map(|i| (0..spec.board_gyros).map(move |j| (i, j)))
        .map(|(i, j)| matrix.get(i, j))
        .collect();
    let png = "fig4-correlation.png";
    let limit = values
        .iter()
        .enumerate()
        .filter(|(k, _)| k / spec.board_gyros != k % spec.board_gyros)
        .fold(0.0f64, |m, (_, v)| m.max(v.abs()));
    heatmap(
        &out_dir.join(png),
        "Correlation of the low-passed zero-rate signal, board 1",
        &names,
        &values,
        limit.max(1e-6),
    )
    .map_err(|e| write_error(&out_dir.join(png), e))?;
    sections.push(FigureSection {
        figure: "Fig. 4".into(),
        caption: format!(
            "Correlation between the {} gyros of board 1 ({} s means, differenced).",
            spec.board_gyros, spec.correlation_averaging_s
        ),
        images: vec![format!("static/{png}")],
        claims: judge(
            &spec,
            "Fig. 4",
            &Quantities::from([
                ("within_board_correlation", same),
                ("across_board_correlation", cross),
            ]),
        ),
        body: String::new(),
    });

    // Fig. 5: Allan deviation of every gyro.
    let Fig5 {
        curves,
        arw_deg_per_sqrt_h: arw,
        bias_stability_deg_per_h: stability,
        tau_at_minimum_s: tau_min,
        average,
    } = fig5(&series, tau0, hours * 3600.0).map_err(|e| invalid(format!("allan: {e}")))?;
    let mut fig5_series: Vec<Series> = curves
        .iter()
        .map(|c| Series {
            label: String::new(),
            points: c
                .points
                .iter()
                .map(|p| (p.tau_s, p.dev_dps * 3600.0))
                .collect(),
            style: Style::Line,
            color: None,
        })
        .collect();
    fig5_series.push(Series {
        label: "mean of the gyros".into(),
        points: average.iter().map(|(t, d)| (*t, d * 3600.0)).collect(),
        style: Style::LineMarkers,
        color: Some(0),
    });
    let fig5 = Figure {
        title: format!("Overlapping Allan deviation of {n} gyros"),
        x_label: "averaging time tau (s)".into(),
        y_label: "Allan deviation (deg/h)".into(),
        log_x: true,
        log_y: true,
        series: fig5_series,
        marks: vec![(
            1.0,
            arw / 60.0 * 3600.0,
            format!("ARW {arw:.3} deg/sqrt(h)"),
        )],
    };
    let png = "fig5-allan.png";
    fig5.save_png(&out_dir.join(png), 1000, 700)
        .map_err(|e| write_error(&out_dir.join(png), e))?;
    sections.push(FigureSection {
        figure: "Fig. 5".into(),
        caption: format!("Allan deviation of {n} gyros ({hours:.1} h static)."),
        images: vec![format!("static/{png}")],
        claims: judge(
            &spec,
            "Fig. 5",
            &Quantities::from([
                ("arw_deg_per_sqrt_h", arw),
                ("bias_stability_deg_per_h", stability),
                ("tau_at_minimum_s", tau_min),
            ]),
        ),
        body: String::new(),
    });

    // Fig. 6: the mean of n random gyros.
    let ns: Vec<usize> = spec.scaling_n.iter().copied().filter(|k| *k <= n).collect();
    let rows = virtual_gyro_scaling(&series, tau0, &ns, spec.scaling_draws, 6)
        .map_err(|e| invalid(format!("scaling: {e}")))?;
    let png = "fig6-scaling.png";
    scaling_figure(&rows)
        .save_png(&out_dir.join(png), 900, 650)
        .map_err(|e| write_error(&out_dir.join(png), e))?;
    let worst_arw = rows
        .iter()
        .map(|r| (r.arw_deg_per_sqrt_h / r.arw_ideal_deg_per_sqrt_h - 1.0).abs())
        .fold(0.0f64, f64::max);
    let last = rows.last().expect("at least n = 1");
    let stability_ratio = last.bias_stability_deg_per_h / last.bias_stability_ideal_deg_per_h;
    let table: Vec<Vec<String>> = rows
        .iter()
        .map(|r| {
            vec![
                r.n.to_string(),
                format!("{:.4}", r.arw_deg_per_sqrt_h),
                format!("{:.4}", r.arw_ideal_deg_per_sqrt_h),
                format!("{:.3}", r.bias_stability_deg_per_h),
                format!("{:.3}", r.bias_stability_ideal_deg_per_h),
            ]
        })
        .collect();
    let body = markdown_table(
        &[
            "n",
            "ARW (deg/sqrt(h))",
            "1/sqrt(n) line",
            "bias stability (deg/h)",
            "1/sqrt(n) line",
        ],
        &table,
    );
    sections.push(FigureSection {
        figure: "Fig. 6".into(),
        caption: format!(
            "ARW and bias stability of the mean of n random gyros ({} draws per n).",
            spec.scaling_draws
        ),
        images: vec![format!("static/{png}")],
        claims: judge(
            &spec,
            "Fig. 6",
            &Quantities::from([
                ("arw_worst_deviation", worst_arw),
                ("arw_worst_deviation_pct", 100.0 * worst_arw),
                ("bias_stability_ratio", stability_ratio),
                ("max_n", last.n as f64),
            ]),
        ),
        body,
    });
    Ok(sections)
}

fn least_squares_slope(points: &[(f64, f64)]) -> f64 {
    let k = points.len() as f64;
    if k < 2.0 {
        return f64::NAN;
    }
    let mx = points.iter().map(|p| p.0).sum::<f64>() / k;
    let my = points.iter().map(|p| p.1).sum::<f64>() / k;
    let sxy: f64 = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = points.iter().map(|p| (p.0 - mx).powi(2)).sum();
    sxy / sxx
}
