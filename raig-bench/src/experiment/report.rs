//! What an experiment writes: `results.csv`, `summary.csv`, `summary.json`, the figure and
//! `REPORT.md`, all from the result rows (so a merge of shards writes the same bytes as one
//! run), each file written atomically. Wall time goes to the terminal, not into the files.

use std::path::Path;

pub use super::error::write_error;
use super::error::{ExperimentError, invalid};
use super::load::Experiment;
pub use super::output::{
    ExperimentOutput, TunedFilter, create_output_dir, markdown_table, tune_report_name,
};
use super::results::{ResultRow, results_table, sort_rows};
use super::stats::{ClaimResult, SummaryRow, Verdict, check_claims, summarise};
use crate::plot::{Figure, Series, Style};
use crate::tune::TuneReport;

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
            let report: TuneReport =
                serde_json::from_str(&text).map_err(|e| invalid(&path, e.to_string()))?;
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
