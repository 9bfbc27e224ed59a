//! What an experiment produces (`ExperimentOutput`, `TunedFilter`) and the helpers every
//! writing stage shares: the output folder, the Markdown table writer and the name of a
//! tuned config's report. A leaf beside `error`: it imports no running stage.

use std::path::Path;

use serde::Serialize;

use super::error::{ExperimentError, write_error};
use super::stats::ClaimResult;
use super::stats::SummaryRow;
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
                Objective::Gravity => "gravity",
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

/// The file name of a `[[tune]]` output's report: `raig-tuned.toml` -> `raig-tuned.report.json`.
pub fn tune_report_name(output: &str) -> String {
    format!("{}.report.json", output.trim_end_matches(".toml"))
}
