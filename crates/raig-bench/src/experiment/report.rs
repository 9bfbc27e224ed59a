//! What an experiment writes: `results.csv`, `summary.csv`, `summary.json`, the figure and
//! `REPORT.md`, all from the result rows (so a merge of shards writes the same bytes as one
//! run), each file written atomically. Wall time goes to the terminal, not into the files.

use std::path::Path;

use serde::Serialize;

use super::load::{Experiment, ExperimentError};
use super::results::{ResultRow, results_table, sort_rows};
use super::runner::tune_report_name;
use super::stats::{ClaimResult, SummaryRow, Verdict, check_claims, summarise};
use crate::plot::{Figure, Series, Style};
use crate::tune::{Objective, TuneReport};

/// What a finished experiment produced.
#[derive(Clone, Debug, Serialize)]
pub struct ExperimentOutput {
    /// Name.
    pub name: String,
    /// Title.
    pub title: String,
    /// Summary rows (filter order, then n).
    pub summary: Vec<SummaryRow>,
    /// Claims.
    pub claims: Vec<ClaimResult>,
    /// Figures written (file names in the output folder).
    pub figures: Vec<String>,
    /// Wall time of this process's part, s (not written to the files: a merged run and an
    /// unsharded one write the same bytes).
    #[serde(skip)]
    pub wall_s: f64,
    /// Cases run.
    pub cases: usize,
    /// Which algorithm ran each time-varying Kalman filter (one line per such filter).
    pub algorithms: Vec<String>,
    /// The filters tuned by a `[[tune]]`, with what the tuning chose.
    pub tuned: Vec<TunedFilter>,
}

/// A compared filter tuned by a `[[tune]]` on separate data.
#[derive(Clone, Debug, Serialize)]
pub struct TunedFilter {
    /// The filter's label.
    pub label: String,
    /// The tuned config's file in the output folder.
    pub output: String,
    /// What the tuning reported (its `<name>.report.json`).
    pub report: TuneReport,
}

impl TunedFilter {
    /// One line for the report: the values chosen and the objective before and after.
    pub fn describe(&self) -> String {
        let r = &self.report;
        let values: Vec<String> = r
            .parameters
            .iter()
            .map(|p| format!("{} {} -> {:.4}", p.key, p.start, p.tuned))
            .collect();
        format!(
            "`{}` runs `{}`, tuned on its own data by the {} objective: {}; objective {:.4} -> {:.4} on the training segments, {:.4} -> {:.4} held out ({}; {} + {} segments, {} evaluations)",
            self.label,
            self.output,
            match r.objective {
                Objective::Likelihood => "likelihood",
                Objective::Heading => "heading",
            },
            values.join(", "),
            r.train_before,
            r.train_after,
            r.held_out_before,
            r.held_out_after,
            r.unit,
            r.segments[0],
            r.segments[1],
            r.evaluations
        )
    }
}

/// One line per filter whose runs report the Kalman diagnostic `structured`: in how many runs
/// the structured O(n) recursion ran throughout, went dense after a fault exclusion
/// (`dense_from_step`), or ran dense (a model without the structure).
pub fn algorithm_notes(rows: &[ResultRow], labels: &[String]) -> Vec<String> {
    let mut notes = Vec::new();
    for label in labels {
        let runs: Vec<&ResultRow> = rows.iter().filter(|r| &r.filter == label).collect();
        let flags: Vec<(bool, bool)> = runs
            .iter()
            .filter_map(|r| {
                let structured = *r.diagnostics.get("structured")? == 1.0;
                Some((structured, r.diagnostics.contains_key("dense_from_step")))
            })
            .collect();
        if flags.is_empty() {
            continue;
        }
        let count = |want: (bool, bool)| flags.iter().filter(|f| **f == want).count();
        let mut text = format!(
            "`{label}`: time-varying Kalman filter, structured O(n) recursion in {} of {} runs",
            count((true, false)),
            runs.len()
        );
        let switched = count((true, true));
        if switched > 0 {
            text.push_str(&format!(", dense after a fault exclusion in {switched}"));
        }
        let dense = count((false, false)) + count((false, true));
        if dense > 0 {
            text.push_str(&format!(
                ", dense Joseph form in {dense} (the model has no structured form)"
            ));
        }
        notes.push(text);
    }
    notes
}

/// A Markdown table: the header row, its rule, then one row per record (the one writer of
/// the reports' tables).
pub fn markdown_table<S: AsRef<str>>(header: &[S], rows: &[Vec<String>]) -> String {
    let line = |cells: &mut dyn Iterator<Item = &str>| {
        let mut text = String::from("|");
        for cell in cells {
            text.push_str(&format!(" {cell} |"));
        }
        text.push('\n');
        text
    };
    let mut md = line(&mut header.iter().map(|h| h.as_ref()));
    md.push_str(&format!("|{}\n", "---|".repeat(header.len())));
    for row in rows {
        md.push_str(&line(&mut row.iter().map(String::as_str)));
    }
    md
}

/// The claims table rows: claim, paper, raig, verdict (`holds`, a bold `fails`, or
/// `inconclusive` with the runs that would decide), after any leading cells of `lead`.
pub fn claim_cells(lead: &[&str], claim: &ClaimResult) -> Vec<String> {
    let mut cells: Vec<String> = lead.iter().map(|c| c.to_string()).collect();
    cells.extend([
        claim.claim.clone(),
        claim.paper.clone(),
        claim.raig.clone(),
        match claim.verdict {
            Verdict::Fails => format!("**{}**", claim.verdict_text()),
            _ => claim.verdict_text(),
        },
    ]);
    cells
}

/// A write error naming the file.
pub fn write_error(path: &Path, e: impl std::fmt::Display) -> ExperimentError {
    ExperimentError::Write {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

/// Create the output folder `out_dir` of a run (with its parents): an error that says so when
/// the path is a file.
pub fn create_output_dir(out_dir: &Path) -> Result<(), ExperimentError> {
    if std::fs::metadata(out_dir).is_ok_and(|m| !m.is_dir()) {
        return Err(write_error(
            out_dir,
            "it is a file, and -o names the folder the run writes its report, tables and figures to: give a folder (new or existing)",
        ));
    }
    std::fs::create_dir_all(out_dir).map_err(|e| write_error(out_dir, e))
}

impl Experiment {
    /// Write `bytes` to `name` in the output folder, atomically.
    pub(super) fn write_file(&self, name: &str, bytes: &[u8]) -> Result<(), ExperimentError> {
        let path = self.out_dir.join(name);
        raig_io::write_atomic(&path, bytes).map_err(|e| write_error(&path, e))
    }

    /// Write `results.csv` for `rows` (sorted into the files' order first).
    pub(super) fn write_results(&self, rows: &mut [ResultRow]) -> Result<(), ExperimentError> {
        sort_rows(rows, &self.labels(), &self.file.protocol.n);
        let (header, records) = results_table(rows);
        self.write_file("results.csv", &raig_io::table_csv_bytes(&header, &records))
    }

    /// From all the result rows: `results.csv`, the summary and claims, the figure,
    /// `summary.*` and `REPORT.md`; `figures` are those already written (learned models).
    pub(super) fn finish(
        &self,
        mut rows: Vec<ResultRow>,
        mut figures: Vec<String>,
        wall_s: f64,
    ) -> Result<ExperimentOutput, ExperimentError> {
        self.write_results(&mut rows)?;
        let labels = self.labels();
        let ns = &self.file.protocol.n;
        let summary = summarise(&rows, &labels, ns, &self.baseline());
        let claims = check_claims(&self.file.claims, ns, &rows);
        figures.push(self.write_figure(&summary, &labels)?);
        let algorithms = algorithm_notes(&rows, &labels);
        let tuned = self.tuned_filters()?;
        let output = ExperimentOutput {
            name: self.file.name.clone(),
            title: self.file.title.clone(),
            summary,
            claims,
            figures,
            wall_s,
            cases: rows.len(),
            algorithms,
            tuned,
        };
        self.write_summary(&output)?;
        self.write_report(&output)?;
        Ok(output)
    }

    /// The tuned filters, from the reports the `[[tune]]` steps wrote into the output folder.
    fn tuned_filters(&self) -> Result<Vec<TunedFilter>, ExperimentError> {
        let mut tuned = Vec::new();
        for ((label, _), by) in self.filters.iter().zip(&self.tuned_by) {
            let Some(t) = by else { continue };
            let output = self.file.tune[*t].output.clone();
            let path = self.out_dir.join(tune_report_name(&output));
            let text = std::fs::read_to_string(&path).map_err(|source| ExperimentError::Read {
                path: path.display().to_string(),
                source,
            })?;
            let report: TuneReport = serde_json::from_str(&text)
                .map_err(|e| super::load::invalid(&path, e.to_string()))?;
            tuned.push(TunedFilter {
                label: label.clone(),
                output,
                report,
            });
        }
        Ok(tuned)
    }

    fn write_figure(
        &self,
        summary: &[SummaryRow],
        labels: &[String],
    ) -> Result<String, ExperimentError> {
        let series = labels
            .iter()
            .enumerate()
            .map(|(i, label)| Series {
                label: label.clone(),
                points: summary
                    .iter()
                    .filter(|r| r.filter == *label)
                    .map(|r| (r.n as f64, r.mean_abs_error_deg))
                    .collect(),
                style: Style::LineMarkers,
                color: Some(i),
            })
            .collect();
        let p = &self.file.protocol;
        let figure = Figure {
            title: if self.file.title.is_empty() {
                self.file.name.clone()
            } else {
                self.file.title.clone()
            },
            x_label: "number of gyros n".into(),
            y_label: format!(
                "mean |heading error| after {} over {} runs (deg)",
                p.period, p.runs
            ),
            log_x: true,
            log_y: false,
            series,
            marks: Vec::new(),
        };
        let name = format!("{}.png", self.file.name);
        let path = self.out_dir.join(&name);
        figure
            .save_png(&path, 1000, 650)
            .map_err(|e| write_error(&path, e))?;
        Ok(name)
    }

    fn write_summary(&self, output: &ExperimentOutput) -> Result<(), ExperimentError> {
        let records: Vec<Vec<String>> = output
            .summary
            .iter()
            .map(|r| r.cells(false).to_vec())
            .collect();
        self.write_file(
            "summary.csv",
            &raig_io::table_csv_bytes(&SummaryRow::COLUMNS, &records),
        )?;
        let json = serde_json::to_string_pretty(output)
            .map_err(|e| write_error(Path::new("summary.json"), e))?;
        self.write_file("summary.json", json.as_bytes())
    }

    /// The report section of this experiment (tables, claims, figures), Markdown; image links
    /// get `image_prefix` (the experiment's folder, seen from the report).
    pub fn report_section(
        &self,
        output: &ExperimentOutput,
        heading: &str,
        image_prefix: &str,
    ) -> String {
        let mut md = format!("{heading} {}\n\n", output.name);
        if !output.title.is_empty() {
            md.push_str(&format!("{}\n\n", output.title));
        }
        let p = &self.file.protocol;
        md.push_str(&format!(
            "{} runs of {} per n, calibration {} before each run (against truth), segments {:?}, gyro subsets {:?}, seed {}{}. Baseline for reductions: `{}`.\n\n",
            p.runs,
            p.period,
            p.calibration,
            p.segments,
            p.gyro_subsets,
            p.seed,
            if self.quick { " (--quick)" } else { "" },
            self.baseline()
        ));
        for f in &output.figures {
            md.push_str(&format!("![{f}]({image_prefix}{f})\n\n"));
        }
        // The report shows the summary's cells but the rms error and the baseline's name (in
        // summary.csv; the baseline is named above).
        const SHOWN: [usize; 7] = [0, 1, 2, 3, 4, 5, 7];
        let rows: Vec<Vec<String>> = output
            .summary
            .iter()
            .map(|r| {
                let cells = r.cells(true);
                SHOWN.iter().map(|&i| cells[i].clone()).collect()
            })
            .collect();
        md.push_str(&markdown_table(
            &[
                "filter",
                "n",
                "runs",
                "mean abs. error (deg)",
                "std. error",
                "median",
                "reduction vs baseline",
            ],
            &rows,
        ));
        if !output.algorithms.is_empty() || !output.tuned.is_empty() {
            md.push('\n');
            for line in &output.algorithms {
                md.push_str(&format!("- {line}.\n"));
            }
            for t in &output.tuned {
                md.push_str(&format!("- {}.\n", t.describe()));
            }
        }
        if !output.claims.is_empty() {
            let rows: Vec<Vec<String>> =
                output.claims.iter().map(|c| claim_cells(&[], c)).collect();
            md.push('\n');
            md.push_str(&markdown_table(
                &["claim", "paper", "raig", "verdict"],
                &rows,
            ));
        }
        md.push('\n');
        md
    }

    fn write_report(&self, output: &ExperimentOutput) -> Result<(), ExperimentError> {
        let mut md = self.report_section(output, "#", "");
        md.push_str(&format!(
            "{} cases, raig {}.\n\n## Config\n\n```toml\n{}\n```\n",
            output.cases,
            env!("CARGO_PKG_VERSION"),
            self.text.trim_end()
        ));
        self.write_file("REPORT.md", md.as_bytes())
    }
}
