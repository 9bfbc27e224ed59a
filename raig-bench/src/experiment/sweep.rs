//! Sensitivity sweeps (`[sweep]` in an experiment file): the experiment runs once per point of
//! one or two swept simulator quantities, each point setting its keys in every simulator source
//! of the file, and the sweep reports each filter's reduction against the baseline with its 95%
//! interval over paired runs, per point and n: `sweep.csv`, `sweep.json`, a figure per n and
//! series value, and `REPORT.md`. Every point is checked when the file loads, naming the key and the point.

use std::time::Instant;

use serde::Serialize;

use super::error::{ExperimentError, write_error};
use super::load::{Experiment, SweepPoint, point_file, points};
use super::output::markdown_table;
use super::results::ResultRow;
use super::schema::SweepSpec;
use super::stats::{Interval, RunErrors, mean_and_standard_error};
use crate::plot::{Figure, Series, Style};

/// One filter's result at one sweep point and n.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SweepRow {
    /// Value of the series quantity (NaN without a series).
    pub series_value: f64,
    /// Value of the x quantity.
    pub x_value: f64,
    /// Filter label.
    pub filter: String,
    /// Gyros.
    pub n: usize,
    /// Paired runs.
    pub runs: usize,
    /// The filter's mean absolute heading error, deg.
    pub mean_abs_error_deg: f64,
    /// The baseline's on the same runs, deg.
    pub baseline_mean_abs_error_deg: f64,
    /// Reduction against the baseline with its 95% interval (fractions).
    pub reduction: f64,
    /// Lower end of the interval.
    pub reduction_low: f64,
    /// Upper end of the interval.
    pub reduction_high: f64,
}

impl SweepRow {
    /// The columns of `sweep.csv`, in the order of [`SweepRow::cells`].
    pub const COLUMNS: [&'static str; 10] = [
        "series_value",
        "x_value",
        "filter",
        "n",
        "runs",
        "mean_abs_error_deg",
        "baseline_mean_abs_error_deg",
        "reduction",
        "reduction_low",
        "reduction_high",
    ];

    fn cells(&self) -> Vec<String> {
        let num = |v: f64| {
            if v.is_nan() {
                String::new()
            } else {
                v.to_string()
            }
        };
        vec![
            num(self.series_value),
            num(self.x_value),
            self.filter.clone(),
            self.n.to_string(),
            self.runs.to_string(),
            num(self.mean_abs_error_deg),
            num(self.baseline_mean_abs_error_deg),
            num(self.reduction),
            num(self.reduction_low),
            num(self.reduction_high),
        ]
    }
}

/// The rows of one point: every filter but the baseline, at every n, against the baseline.
pub fn sweep_rows(
    rows: &[ResultRow],
    labels: &[String],
    baseline: &str,
    ns: &[usize],
    point: &SweepPoint,
) -> Vec<SweepRow> {
    let by = RunErrors::new(rows);
    let mut out = Vec::new();
    for label in labels.iter().filter(|l| l.as_str() != baseline) {
        for &n in ns {
            let reduction: Interval = by.paired_ratio(label, baseline, n).affine(1.0, -1.0);
            out.push(SweepRow {
                series_value: point.series.unwrap_or(f64::NAN),
                x_value: point.x,
                filter: label.clone(),
                n,
                runs: reduction.runs,
                mean_abs_error_deg: mean_and_standard_error(&by.errors(label, n)).0,
                baseline_mean_abs_error_deg: mean_and_standard_error(&by.errors(baseline, n)).0,
                reduction: reduction.estimate,
                reduction_low: reduction.low,
                reduction_high: reduction.high,
            });
        }
    }
    out
}

/// What a sweep produced.
#[derive(Clone, Debug, Serialize)]
pub struct SweepOutput {
    /// The experiment's name.
    pub name: String,
    /// Its title.
    pub title: String,
    /// The sweep as written in the file.
    pub spec: SweepSpec,
    /// The baseline's label.
    pub baseline: String,
    /// The rows, point by point.
    pub rows: Vec<SweepRow>,
    /// Figures written (file names in the output folder), one per n.
    pub figures: Vec<String>,
    /// Runs per point and n.
    pub runs: usize,
    /// Wall time, s (not written to the files).
    #[serde(skip)]
    pub wall_s: f64,
}

impl SweepOutput {
    /// The report's section: what is swept, the table of reductions, the figures.
    pub fn report_section(&self, heading: &str, image_prefix: &str) -> String {
        let spec = &self.spec;
        let mut md = format!(
            "{heading} {}\n\n",
            if self.title.is_empty() {
                &self.name
            } else {
                &self.title
            }
        );
        md.push_str(&format!(
            "Reduction of the mean absolute heading error against `{}` (`1 - mean / baseline mean`) with its 95% interval over {} paired runs per point and n. x: {} (`{}`)",
            self.baseline,
            self.runs,
            spec.x.label,
            spec.x.keys.join("`, `")
        ));
        if let Some(s) = &spec.series {
            md.push_str(&format!(
                "; series: {} (`{}`)",
                s.label,
                s.keys.join("`, `")
            ));
        }
        md.push_str(".\n\n");
        let filters: Vec<&str> = {
            let mut seen = Vec::new();
            for r in &self.rows {
                if !seen.contains(&r.filter.as_str()) {
                    seen.push(r.filter.as_str());
                }
            }
            seen
        };
        let ns: Vec<usize> = {
            let mut seen = Vec::new();
            for r in &self.rows {
                if !seen.contains(&r.n) {
                    seen.push(r.n);
                }
            }
            seen
        };
        let mut header = Vec::new();
        if let Some(s) = &spec.series {
            header.push(s.label.clone());
        }
        header.push(spec.x.label.clone());
        for &n in &ns {
            header.push(format!("`{}` n={n} (deg)", self.baseline));
            for f in &filters {
                header.push(format!("`{f}` n={n}"));
            }
        }
        let mut table = Vec::new();
        for point in points(spec) {
            let at = |f: &str, n: usize| {
                self.rows.iter().find(|r| {
                    r.filter == f
                        && r.n == n
                        && r.x_value == point.x
                        && (point.series.is_none() || Some(r.series_value) == point.series)
                })
            };
            let mut cells = Vec::new();
            if let Some(s) = point.series {
                cells.push(format!("{s}"));
            }
            cells.push(format!("{}", point.x));
            for &n in &ns {
                cells.push(
                    filters
                        .first()
                        .and_then(|f| at(f, n))
                        .map_or(String::new(), |r| {
                            format!("{:.3}", r.baseline_mean_abs_error_deg)
                        }),
                );
                for f in &filters {
                    cells.push(at(f, n).map_or(String::new(), |r| {
                        format!(
                            "{:.0}% [{:.0}, {:.0}]",
                            100.0 * r.reduction,
                            100.0 * r.reduction_low,
                            100.0 * r.reduction_high
                        )
                    }));
                }
            }
            table.push(cells);
        }
        md.push_str(&markdown_table(&header, &table));
        md.push('\n');
        if !spec.marks.is_empty() {
            let marks: Vec<String> = spec
                .marks
                .iter()
                .map(|m| format!("{} ({:.0}%)", m.label, 100.0 * m.reduction))
                .collect();
            md.push_str(&format!("Marked in the figures: {}.\n\n", marks.join("; ")));
        }
        for f in &self.figures {
            md.push_str(&format!("![{f}]({image_prefix}{f})\n\n"));
        }
        md
    }
}

impl Experiment {
    /// The points of this experiment's sweep (none without one).
    pub fn sweep_points(&self) -> Vec<SweepPoint> {
        self.file.sweep.as_ref().map(points).unwrap_or_default()
    }

    /// Run every point of the `[sweep]` (each into `points/NN/` of the output folder, as a
    /// whole experiment) and write `sweep.csv`, `sweep.json`, a figure per n and `REPORT.md`.
    pub fn run_sweep(&self) -> Result<SweepOutput, ExperimentError> {
        let started = Instant::now();
        let Some(spec) = &self.file.sweep else {
            return Err(self.error("sweep: the file has no [sweep]"));
        };
        let labels = self.labels();
        let baseline = self.baseline();
        let ns = &self.file.protocol.n;
        let points = points(spec);
        let mut rows = Vec::new();
        for (i, point) in points.iter().enumerate() {
            eprintln!(
                "{}: sweep point {}/{}: {}",
                self.file.name,
                i + 1,
                points.len(),
                point.describe()
            );
            let experiment = Experiment::from_file(
                point_file(&self.file, point),
                &self.path,
                self.text.clone(),
                self.quick,
                &self.out_dir.join("points").join(format!("{i:02}")),
                true, // checked against the caps when the file loaded
            )?;
            let (_, results) = experiment.run_with_rows()?;
            rows.extend(sweep_rows(&results, &labels, &baseline, ns, point));
        }
        let records: Vec<Vec<String>> = rows.iter().map(SweepRow::cells).collect();
        self.write_file(
            "sweep.csv",
            &raig_io::table_csv_bytes(&SweepRow::COLUMNS, &records),
        )?;
        let mut output = SweepOutput {
            name: self.file.name.clone(),
            title: self.file.title.clone(),
            spec: spec.clone(),
            baseline,
            rows,
            figures: Vec::new(),
            runs: self.file.protocol.runs,
            wall_s: 0.0,
        };
        let series_values: Vec<Option<f64>> = match &spec.series {
            Some(s) => s.values.iter().map(|v| Some(*v)).collect(),
            None => vec![None],
        };
        for &n in ns {
            for (i, s) in series_values.iter().enumerate() {
                let figure = self.write_sweep_figure(&output, n, *s, i)?;
                output.figures.push(figure);
            }
        }
        let json = serde_json::to_string_pretty(&output).map_err(|e| self.error(e.to_string()))?;
        self.write_file("sweep.json", json.as_bytes())?;
        let mut md = output.report_section("#", "");
        md.push_str(&format!(
            "raig {}.\n\n## Config\n\n```toml\n{}\n```\n",
            env!("CARGO_PKG_VERSION"),
            self.text.trim_end()
        ));
        self.write_file("REPORT.md", md.as_bytes())?;
        output.wall_s = started.elapsed().as_secs_f64();
        Ok(output)
    }

    /// The reductions against x at one n and one series value (`index` its place): a line per
    /// filter with its interval as a vertical bar, and the marks as dashed lines.
    fn write_sweep_figure(
        &self,
        output: &SweepOutput,
        n: usize,
        series_value: Option<f64>,
        index: usize,
    ) -> Result<String, ExperimentError> {
        let spec = &output.spec;
        let filters: Vec<String> = self
            .labels()
            .into_iter()
            .filter(|l| *l != output.baseline)
            .collect();
        let mut series = Vec::new();
        for (fi, f) in filters.iter().enumerate() {
            let rows: Vec<&SweepRow> = output
                .rows
                .iter()
                .filter(|r| {
                    r.filter == *f && r.n == n && series_value.is_none_or(|v| r.series_value == v)
                })
                .collect();
            series.push(Series {
                label: f.clone(),
                points: rows
                    .iter()
                    .map(|r| (r.x_value, 100.0 * r.reduction))
                    .collect(),
                style: Style::LineMarkers,
                color: Some(fi),
            });
            for r in rows {
                series.push(Series {
                    label: String::new(),
                    points: vec![
                        (r.x_value, 100.0 * r.reduction_low),
                        (r.x_value, 100.0 * r.reduction_high),
                    ],
                    style: Style::Line,
                    color: Some(fi),
                });
            }
        }
        let (x0, x1) = spec
            .x
            .values
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(*v), b.max(*v))
            });
        for m in &spec.marks {
            series.push(Series {
                label: m.label.clone(),
                points: vec![(x0, 100.0 * m.reduction), (x1, 100.0 * m.reduction)],
                style: Style::Dashed,
                color: None,
            });
        }
        let p = &self.file.protocol;
        let at = match (&spec.series, series_value) {
            (Some(axis), Some(v)) => format!(", {} = {v}", axis.label),
            _ => String::new(),
        };
        let figure = Figure {
            title: format!("{}: n = {n}{at}", self.file.name),
            x_label: spec.x.label.clone(),
            y_label: format!(
                "reduction vs {} after {}, % (95% interval, {} runs)",
                output.baseline, p.period, p.runs
            ),
            log_x: false,
            log_y: false,
            series,
            marks: Vec::new(),
        };
        let name = match series_value {
            Some(_) => format!("{}-n{n}-{}.png", self.file.name, index + 1),
            None => format!("{}-n{n}.png", self.file.name),
        };
        let path = self.out_dir.join(&name);
        figure
            .save_png(&path, 1000, 650)
            .map_err(|e| write_error(&path, e))?;
        Ok(name)
    }
}
