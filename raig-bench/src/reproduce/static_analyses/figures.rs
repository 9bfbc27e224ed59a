//! The static figures one by one (Figs. 2, 4, 5, 6 of the paper): each draws its PNG, its
//! table, and judges its claims on its named quantities with their intervals.

use raig_core::units;
use raig_models::allan::ScalingRow;
use raig_models::allan::{correlation_matrix, virtual_gyro_scaling};
use rayon::prelude::*;

use super::{Fig5, StaticRun, fig5, gyro_bootstrap, judge, least_squares_slope, ratio_interval};
use crate::claims::{Intervals, Quantities};
use crate::experiment::ExperimentError;
use crate::experiment::report::{markdown_table, write_error};
use crate::plot::{Figure, Series, Style, heatmap, scaling_figure};
use crate::reproduce::FigureSection;

/// Fig. 2: the zero-rate bias change of each gyro, block means, and the log-log slope of
/// their spread.
pub(super) fn fig2_section(run: &StaticRun<'_>) -> Result<FigureSection, ExperimentError> {
    let StaticRun {
        spec,
        series,
        tau0,
        n,
        hours,
        out_dir,
        ..
    } = *run;
    let (draws, seed) = run.bootstrap();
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
    // Log-log slope of the spread over `gyros` from a twentieth of the record to its end.
    let slope_of = |gyros: &[usize]| {
        let spread_at = |k: usize| {
            let d: Vec<f64> = gyros.iter().map(|&g| means[g][k] - means[g][0]).collect();
            let mu = d.iter().sum::<f64>() / d.len() as f64;
            (d.iter().map(|x| (x - mu).powi(2)).sum::<f64>() / (d.len() as f64 - 1.0).max(1.0))
                .sqrt()
        };
        let points: Vec<(f64, f64)> = (1..blocks)
            .filter(|k| *k as f64 * block_h >= hours / 20.0)
            .map(|k| ((k as f64 * block_h).ln(), spread_at(k).ln()))
            .filter(|(_, y)| y.is_finite())
            .collect();
        least_squares_slope(&points)
    };
    let all: Vec<usize> = (0..n).collect();
    let slope = slope_of(&all);
    let slope_interval = gyro_bootstrap(n, draws, seed, slope_of);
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
    Ok(FigureSection {
        figure: "Fig. 2".into(),
        caption: format!("Zero-rate bias of {n} gyros over {hours:.1} hours (static preset)."),
        images: vec![format!("static/{png}")],
        claims: judge(
            spec,
            "Fig. 2",
            &Quantities::from([
                ("bias_spread_slope", slope),
                ("hours", hours),
                ("gyros", n as f64),
            ]),
            &Intervals::from([("bias_spread_slope", slope_interval)]),
        ),
        body: String::new(),
    })
}

/// Fig. 4: the correlation of the gyros on one board, within and across orientations.
pub(super) fn fig4_section(run: &StaticRun<'_>) -> Result<FigureSection, ExperimentError> {
    let StaticRun {
        spec,
        series,
        tau0,
        out_dir,
        ..
    } = *run;
    let invalid = |m| run.invalid(m);
    let (draws, seed) = run.bootstrap();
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
    // The board's gyros resampled: the mean correlation over the pairs of distinct gyros.
    let board_mean = |picks: &[usize], within: bool| {
        let (mut sum, mut count) = (0.0, 0usize);
        for &i in picks {
            for &j in picks {
                if i != j && (rotated(i) == rotated(j)) == within {
                    sum += matrix.get(i, j);
                    count += 1;
                }
            }
        }
        sum / count as f64
    };
    let board = spec.board_gyros;
    let within_interval = gyro_bootstrap(board, draws, seed, |p| board_mean(p, true));
    let across_interval = gyro_bootstrap(board, draws, seed, |p| board_mean(p, false));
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
    Ok(FigureSection {
        figure: "Fig. 4".into(),
        caption: format!(
            "Correlation between the {} gyros of board 1 ({} s means, differenced).",
            spec.board_gyros, spec.correlation_averaging_s
        ),
        images: vec![format!("static/{png}")],
        claims: judge(
            spec,
            "Fig. 4",
            &Quantities::from([
                ("within_board_correlation", same),
                ("across_board_correlation", cross),
            ]),
            &Intervals::from([
                ("within_board_correlation", within_interval),
                ("across_board_correlation", across_interval),
            ]),
        ),
        body: String::new(),
    })
}

/// Fig. 5: the Allan deviation of every gyro.
pub(super) fn fig5_section(run: &StaticRun<'_>) -> Result<FigureSection, ExperimentError> {
    let StaticRun {
        spec,
        series,
        tau0,
        n,
        hours,
        out_dir,
        ..
    } = *run;
    let invalid = |m| run.invalid(m);
    let (draws, seed) = run.bootstrap();
    // Fig. 5: Allan deviation of every gyro.
    let fig5_result =
        fig5(series, tau0, hours * 3600.0).map_err(|e| invalid(format!("allan: {e}")))?;
    let mean_of = |values: &[f64], picks: &[usize]| {
        picks.iter().map(|&g| values[g]).sum::<f64>() / picks.len() as f64
    };
    let fig5_intervals = Intervals::from([
        (
            "arw_deg_per_sqrt_h",
            gyro_bootstrap(n, draws, seed, |p| mean_of(&fig5_result.arw_per_gyro, p)),
        ),
        (
            "bias_stability_deg_per_h",
            gyro_bootstrap(n, draws, seed, |p| {
                mean_of(&fig5_result.stability_per_gyro, p)
            }),
        ),
        (
            "tau_at_minimum_s",
            gyro_bootstrap(n, draws, seed, |p| fig5_result.tau_at_minimum_of(p)),
        ),
    ]);
    let Fig5 {
        curves,
        arw_deg_per_sqrt_h: arw,
        bias_stability_deg_per_h: stability,
        tau_at_minimum_s: tau_min,
        average,
        ..
    } = fig5_result;
    let mut fig5_series: Vec<Series> = curves
        .iter()
        .map(|c| Series {
            label: String::new(),
            points: c
                .points
                .iter()
                .map(|p| (p.tau_s, units::deg_per_h(p.dev_dps)))
                .collect(),
            style: Style::Line,
            color: None,
        })
        .collect();
    fig5_series.push(Series {
        label: "mean of the gyros".into(),
        points: average
            .iter()
            .map(|(t, d)| (*t, units::deg_per_h(*d)))
            .collect(),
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
            units::deg_per_h(units::arw_density_dps_per_sqrt_hz(arw)),
            format!("ARW {arw:.3} deg/sqrt(h)"),
        )],
    };
    let png = "fig5-allan.png";
    fig5.save_png(&out_dir.join(png), 1000, 700)
        .map_err(|e| write_error(&out_dir.join(png), e))?;
    Ok(FigureSection {
        figure: "Fig. 5".into(),
        caption: format!("Allan deviation of {n} gyros ({hours:.1} h static)."),
        images: vec![format!("static/{png}")],
        claims: judge(
            spec,
            "Fig. 5",
            &Quantities::from([
                ("arw_deg_per_sqrt_h", arw),
                ("bias_stability_deg_per_h", stability),
                ("tau_at_minimum_s", tau_min),
            ]),
            &fig5_intervals,
        ),
        body: String::new(),
    })
}

/// Fig. 6: ARW and bias stability of the mean of n random gyros.
pub(super) fn fig6_section(run: &StaticRun<'_>) -> Result<FigureSection, ExperimentError> {
    let StaticRun {
        spec,
        series,
        tau0,
        n,
        out_dir,
        ..
    } = *run;
    let invalid = |m| run.invalid(m);
    // Fig. 6: the mean of n random gyros.
    let ns: Vec<usize> = spec.scaling_n.iter().copied().filter(|k| *k <= n).collect();
    let rows = virtual_gyro_scaling(series, tau0, &ns, spec.scaling_draws, 6)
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
    // Each ratio to the line: the spread of its n's subsets and of the line's n = 1 draws
    // (standard errors of their means), or for a single subset the chi-squared spread.
    let first = rows.first().expect("at least n = 1");
    let ratio_interval_of = |r: &ScalingRow, arw: bool| scaling_ratio_interval(r, first, arw);
    // The worst deviation from the line over n: its interval runs from the largest distance of
    // an interval from 1 to the largest distance of an interval's end from 1.
    let (mut worst_low, mut worst_high) = (0.0f64, 0.0f64);
    for r in rows.iter().filter(|r| r.n > 1) {
        let (lo, hi) = ratio_interval_of(r, true);
        let near = if lo <= 1.0 && hi >= 1.0 {
            0.0
        } else {
            (lo - 1.0).abs().min((hi - 1.0).abs())
        };
        worst_low = worst_low.max(near);
        worst_high = worst_high.max((lo - 1.0).abs().max((hi - 1.0).abs()));
    }
    let stability_interval = ratio_interval_of(last, false);
    let body = scaling_table(&rows);
    Ok(FigureSection {
        figure: "Fig. 6".into(),
        caption: format!(
            "ARW and bias stability of the mean of n random gyros (every gyro for n = 1, {} random subsets for each other n).",
            spec.scaling_draws
        ),
        images: vec![format!("static/{png}")],
        claims: judge(
            spec,
            "Fig. 6",
            &Quantities::from([
                ("arw_worst_deviation", worst_arw),
                ("arw_worst_deviation_pct", 100.0 * worst_arw),
                ("bias_stability_ratio", stability_ratio),
                ("max_n", last.n as f64),
            ]),
            &Intervals::from([
                ("arw_worst_deviation", (worst_low, worst_high)),
                ("bias_stability_ratio", stability_interval),
            ]),
        ),
        body,
    })
}

/// A row's ratio to the `1/sqrt(n)` line through `first` (n = 1) and its 95% interval, for
/// the ARW (`arw`) or the bias stability: the spread of its n's subsets and of the line's
/// n = 1 draws (standard errors of their means), or for a single subset the chi-squared
/// spread.
fn scaling_ratio_interval(r: &ScalingRow, first: &ScalingRow, arw: bool) -> (f64, f64) {
    let se_rel = |mean: f64, sd: f64, draws: usize, edf: f64| {
        if draws > 1 {
            sd / mean / (draws as f64).sqrt()
        } else {
            1.0 / (2.0 * edf).sqrt()
        }
    };
    let (value, sd, line, line_sd, edf, line_edf) = if arw {
        // The ARW at 1 s has a huge EDF: a single subset's own spread is negligible.
        (
            r.arw_deg_per_sqrt_h,
            r.arw_sd_deg_per_sqrt_h,
            first.arw_deg_per_sqrt_h,
            first.arw_sd_deg_per_sqrt_h,
            f64::INFINITY,
            f64::INFINITY,
        )
    } else {
        (
            r.bias_stability_deg_per_h,
            r.bias_stability_sd_deg_per_h,
            first.bias_stability_deg_per_h,
            first.bias_stability_sd_deg_per_h,
            r.bias_stability_edf,
            first.bias_stability_edf,
        )
    };
    let ratio = value / (line / (r.n as f64).sqrt());
    let a = if r.n == 1 {
        0.0
    } else {
        se_rel(value, sd, r.draws, edf)
    };
    ratio_interval(
        ratio,
        a,
        se_rel(line, line_sd, first.draws, line_edf),
        first.draws,
    )
}

/// Fig. 6's table: per n the ARW and bias stability beside their `1/sqrt(n)` lines.
fn scaling_table(rows: &[ScalingRow]) -> String {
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
    markdown_table(
        &[
            "n",
            "ARW (deg/sqrt(h))",
            "1/sqrt(n) line",
            "bias stability (deg/h)",
            "1/sqrt(n) line",
        ],
        &table,
    )
}
