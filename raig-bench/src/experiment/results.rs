//! The results table: one row per (filter, n, run), written as `results.csv` (and read back
//! when shards are merged); every figure of the summary is computed from these rows, so a
//! merged run and an unsharded one give the same files.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use raig_core::FilterDiagnostics;

use crate::protocol::RunResult;

/// The fixed columns of `results.csv`, in order; the filters' diagnostics follow as
/// `diag_<name>` columns (empty where a filter did not report one).
pub const RESULT_COLUMNS: [&str; 9] = [
    "filter",
    "n",
    "run",
    "start_frame",
    "start_s",
    "gyros",
    "heading_change_deg",
    "heading_error_deg",
    "signed_error_deg",
];

/// One run of one filter.
#[derive(Clone, Debug, PartialEq)]
pub struct ResultRow {
    /// Filter label.
    pub filter: String,
    /// Gyros.
    pub n: usize,
    /// Run index.
    pub run: usize,
    /// First frame of the integration period.
    pub start_frame: usize,
    /// Its time, s.
    pub start_s: f64,
    /// The gyros used.
    pub gyros: Vec<usize>,
    /// The filter's heading change over the period, deg.
    pub heading_change_deg: f64,
    /// |estimated - true| heading change, deg.
    pub heading_error_deg: f64,
    /// Estimated minus true heading change, deg.
    pub signed_error_deg: f64,
    /// The filter's end-of-run diagnostics.
    pub diagnostics: FilterDiagnostics,
}

impl ResultRow {
    /// The row of `result` for the filter labelled `filter`; `start_s` is the time of its
    /// first frame.
    pub fn new(filter: &str, result: &RunResult, start_s: f64) -> Self {
        Self {
            filter: filter.to_string(),
            n: result.n,
            run: result.run,
            start_frame: result.start_frame,
            start_s,
            gyros: result.gyros.clone(),
            heading_change_deg: result.heading_change_deg,
            heading_error_deg: result.heading_error_deg,
            signed_error_deg: result.signed_error_deg,
            diagnostics: result.diagnostics.clone(),
        }
    }

    /// The fixed fields, as written.
    pub fn fixed_fields(&self) -> Vec<String> {
        let gyros: Vec<String> = self.gyros.iter().map(|g| g.to_string()).collect();
        vec![
            self.filter.clone(),
            self.n.to_string(),
            self.run.to_string(),
            self.start_frame.to_string(),
            self.start_s.to_string(),
            gyros.join(" "),
            self.heading_change_deg.to_string(),
            self.heading_error_deg.to_string(),
            self.signed_error_deg.to_string(),
        ]
    }
}

/// Sort rows into the files' order: filter (by `labels`), n (by `ns`), run.
pub fn sort_rows(rows: &mut [ResultRow], labels: &[String], ns: &[usize]) {
    let key = |r: &ResultRow| {
        (
            labels
                .iter()
                .position(|l| *l == r.filter)
                .unwrap_or(usize::MAX),
            ns.iter().position(|n| *n == r.n).unwrap_or(usize::MAX),
            r.run,
        )
    };
    rows.sort_by_key(key);
}

/// The header and records of `results.csv` for `rows`.
pub fn results_table(rows: &[ResultRow]) -> (Vec<String>, Vec<Vec<String>>) {
    let diag_names: BTreeSet<&String> = rows.iter().flat_map(|r| r.diagnostics.keys()).collect();
    let mut header: Vec<String> = RESULT_COLUMNS.iter().map(|c| c.to_string()).collect();
    header.extend(diag_names.iter().map(|d| format!("diag_{d}")));
    let records = rows
        .iter()
        .map(|r| {
            let mut fields = r.fixed_fields();
            fields.extend(
                diag_names
                    .iter()
                    .map(|d| r.diagnostics.get(*d).map_or(String::new(), f64::to_string)),
            );
            fields
        })
        .collect();
    (header, records)
}

/// Read the rows of a `results.csv`; the message names the file, line and column.
pub fn read_results(path: &Path) -> Result<Vec<ResultRow>, String> {
    let (header, records) = raig_io::read_table_csv(path).map_err(|e| e.to_string())?;
    if header.len() < RESULT_COLUMNS.len() || header.iter().zip(RESULT_COLUMNS).any(|(h, c)| h != c)
    {
        return Err(format!(
            "{}, line 1: expected the columns {} first, found {}",
            path.display(),
            RESULT_COLUMNS.join(","),
            header.join(",")
        ));
    }
    let mut rows = Vec::with_capacity(records.len());
    for (i, record) in records.iter().enumerate() {
        let at = |column: usize| {
            format!(
                "{}, line {}, column {} (`{}`)",
                path.display(),
                i + 2,
                column + 1,
                header[column]
            )
        };
        let number = |column: usize| -> Result<f64, String> {
            record[column]
                .parse::<f64>()
                .map_err(|_| format!("{}: `{}` is not a number", at(column), record[column]))
        };
        let count = |column: usize| -> Result<usize, String> {
            record[column]
                .parse::<usize>()
                .map_err(|_| format!("{}: `{}` is not a count", at(column), record[column]))
        };
        let gyros = record[5]
            .split_whitespace()
            .map(|g| {
                g.parse::<usize>()
                    .map_err(|_| format!("{}: `{g}` is not a gyro index", at(5)))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let mut diagnostics = BTreeMap::new();
        for column in RESULT_COLUMNS.len()..header.len() {
            if record[column].is_empty() {
                continue;
            }
            let name = header[column]
                .strip_prefix("diag_")
                .ok_or_else(|| format!("{}: expected a diag_<name> column", at(column)))?;
            diagnostics.insert(name.to_string(), number(column)?);
        }
        rows.push(ResultRow {
            filter: record[0].clone(),
            n: count(1)?,
            run: count(2)?,
            start_frame: count(3)?,
            start_s: number(4)?,
            gyros,
            heading_change_deg: number(6)?,
            heading_error_deg: number(7)?,
            signed_error_deg: number(8)?,
            diagnostics,
        });
    }
    Ok(rows)
}
