//! The column plan of a CSV recording: which columns the user chose (`ColumnSelection`: time,
//! gyros by name or glob, scale, truth) and which role each header column then plays (`Plan`),
//! checked against the header with errors that name the columns.

use crate::csv_error::CsvError;

/// Name of the time column written by raig and looked for by default.
pub const DEFAULT_TIME_COLUMN: &str = "t_s";
/// Name of the truth-rate column raig writes.
pub const TRUTH_RATE_COLUMN: &str = "truth_rate_dps";
/// Name of the truth-heading column raig writes.
pub const TRUTH_HEADING_COLUMN: &str = "truth_heading_deg";
/// Columns whose name starts with this hold a truth, never a gyro: the default gyro set
/// leaves them out.
pub const TRUTH_PREFIX: &str = "truth_";

/// Which columns of a CSV file make the recording, and how to scale them.
#[derive(Clone, Debug, PartialEq)]
pub struct ColumnSelection {
    /// The time column, seconds.
    pub time: String,
    /// Gyro columns: exact names or glob patterns (`imu*_gz`), matched in file order; each
    /// pattern must match at least one column. Empty: every column that is not the time or a
    /// truth (the truth columns and any column named `truth_*`).
    pub gyros: Vec<String>,
    /// Factor from the file's units to deg/s (`0.06097561` for 16.4 counts per deg/s,
    /// `57.29578` for rad/s). Applied to the gyros and the truth rate, not to time or heading.
    pub scale: f64,
    /// Optional ground-truth rate column (scaled like the gyros); `None`: [`TRUTH_RATE_COLUMN`]
    /// when the header has it.
    pub truth_rate: Option<String>,
    /// Optional ground-truth heading column, deg; `None`: [`TRUTH_HEADING_COLUMN`] when the
    /// header has it.
    pub truth_heading: Option<String>,
    /// Input columns (commanded velocity, a motors-on flag, a wheel-odometry rate): exact
    /// names or glob patterns, each matching at least one column, read as plain numbers
    /// (unscaled, every field finite) into the recording's inputs, which the models get every
    /// step. They are never gyros: the default gyro set leaves them out, and a gyro pattern
    /// skips them.
    pub inputs: Vec<String>,
}

impl Default for ColumnSelection {
    fn default() -> Self {
        Self {
            time: DEFAULT_TIME_COLUMN.into(),
            gyros: Vec::new(),
            scale: 1.0,
            truth_rate: None,
            truth_heading: None,
            inputs: Vec::new(),
        }
    }
}

/// Where each recording field comes from in a row.
pub(crate) struct Plan {
    pub(crate) time: usize,
    /// The gyro columns, then the input columns (the last `inputs` of them, scale 1): a row's
    /// inputs are parsed and checked as its gyros are, and split off at the end.
    pub(crate) gyros: Vec<usize>,
    /// How many of `gyros` are inputs.
    pub(crate) inputs: usize,
    /// Each gyro column's factor into deg/s (the selection's `scale`, or per column).
    pub(crate) gyro_scales: Vec<f64>,
    pub(crate) truth_rate: Option<usize>,
    pub(crate) truth_heading: Option<usize>,
    /// What each column of the header holds, for the block parser's one-pass line scan;
    /// `None` when one column has two roles (say the truth rate and heading from one column),
    /// which the field-by-field parser reads.
    pub(crate) roles: Option<Vec<Role>>,
}

/// What one column of a row holds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Role {
    /// Not read (only counted).
    Skip,
    Time,
    /// The `k`-th selected gyro.
    Gyro(usize),
    TruthRate,
    TruthHeading,
}

impl Plan {
    /// Give each gyro column its own scale (one per selected column, in order); `None` keeps
    /// the selection's.
    pub(crate) fn set_gyro_scales(
        &mut self,
        gyro_scales: Option<&[f64]>,
        origin: &str,
    ) -> Result<(), CsvError> {
        if let Some(scales) = gyro_scales {
            let gyros = self.gyros.len() - self.inputs;
            if scales.len() != gyros {
                return Err(CsvError::ScaleCount {
                    path: origin.into(),
                    scales: scales.len(),
                    columns: gyros,
                });
            }
            self.gyro_scales = scales.to_vec();
            self.gyro_scales.resize(self.gyros.len(), 1.0);
        }
        Ok(())
    }
}

/// Every scale of a read (the selection's and any per-column ones) is positive and finite.
pub(crate) fn check_scales(
    columns: &ColumnSelection,
    gyro_scales: Option<&[f64]>,
) -> Result<(), CsvError> {
    for &scale in std::iter::once(&columns.scale).chain(gyro_scales.into_iter().flatten()) {
        if !(scale.is_finite() && scale > 0.0) {
            return Err(CsvError::BadScale(scale));
        }
    }
    Ok(())
}

pub(crate) fn plan_columns(
    header: &[String],
    columns: &ColumnSelection,
    origin: &str,
) -> Result<Plan, CsvError> {
    let header_list = || list_names(header);
    // Hash lookups: a header of a million columns is matched in linear time.
    let mut index: std::collections::HashMap<&str, usize> =
        std::collections::HashMap::with_capacity(header.len());
    for (i, name) in header.iter().enumerate() {
        if let Some(&j) = index.get(name.as_str()) {
            return Err(CsvError::DuplicateColumn {
                path: origin.into(),
                name: name.clone(),
                first: j + 1,
                second: i + 1,
            });
        }
        index.insert(name, i);
    }
    let find = |name: &str, role: &'static str| {
        index
            .get(name)
            .copied()
            .ok_or_else(|| CsvError::MissingColumn {
                path: origin.into(),
                name: name.into(),
                role,
                header: header_list(),
            })
    };
    let time = find(&columns.time, "time")?;
    // A truth not named is raig's own column when the header has it (`raig simulate` writes
    // them), so a simulated recording never feeds its truth to a filter as a gyro; unless a
    // gyro pattern is that very name.
    let truth_column = |named: Option<&str>, own: &str, role| match named {
        Some(n) => find(n, role).map(Some),
        None if columns.gyros.iter().any(|p| p == own) => Ok(None),
        None => Ok(index.get(own).copied()),
    };
    let truth_rate = truth_column(
        columns.truth_rate.as_deref(),
        TRUTH_RATE_COLUMN,
        "truth rate",
    )?;
    let truth_heading = truth_column(
        columns.truth_heading.as_deref(),
        TRUTH_HEADING_COLUMN,
        "truth heading",
    )?;
    let truth = |i: usize| i == time || Some(i) == truth_rate || Some(i) == truth_heading;
    let inputs = match_columns(header, &columns.inputs, "input", &truth, origin)?;
    let mut is_input = vec![false; header.len()];
    for &i in &inputs {
        is_input[i] = true;
    }
    let reserved = |i: usize| truth(i) || is_input[i];

    let mut gyros = if columns.gyros.is_empty() {
        // Every other column but those named as truth (`truth_q_w`, `truth_rate_x_dps`, ...).
        (0..header.len())
            .filter(|&i| !reserved(i) && !header[i].starts_with(TRUTH_PREFIX))
            .collect()
    } else {
        match_columns(header, &columns.gyros, "gyro", &reserved, origin)?
    };
    if gyros.is_empty() {
        return Err(CsvError::NoGyros {
            path: origin.into(),
            header: header_list(),
        });
    }
    let mut gyro_scales = vec![columns.scale; gyros.len()];
    gyro_scales.resize(gyros.len() + inputs.len(), 1.0);
    let n_inputs = inputs.len();
    gyros.extend(inputs);
    let mut roles = Some(vec![Role::Skip; header.len()]);
    let assigned = std::iter::once((time, Role::Time))
        .chain(gyros.iter().enumerate().map(|(k, &g)| (g, Role::Gyro(k))))
        .chain(truth_rate.map(|c| (c, Role::TruthRate)))
        .chain(truth_heading.map(|c| (c, Role::TruthHeading)));
    for (column, role) in assigned {
        match roles.as_mut().map(|r| &mut r[column]) {
            Some(slot @ Role::Skip) => *slot = role,
            _ => roles = None,
        }
    }
    Ok(Plan {
        time,
        gyro_scales,
        gyros,
        inputs: n_inputs,
        truth_rate,
        truth_heading,
        roles,
    })
}

/// At most this many names are listed in an error message about the header.
const LISTED_NAMES: usize = 40;

/// The header's names for a message: all of them, or the first [`LISTED_NAMES`] and a count.
/// Each name is quoted as [`raig_core::excerpt`] quotes input (80 characters at most, control
/// characters escaped).
fn list_names(header: &[String]) -> String {
    let shown: Vec<String> = header
        .iter()
        .take(LISTED_NAMES)
        .map(|n| raig_core::excerpt(n))
        .collect();
    if header.len() <= LISTED_NAMES {
        shown.join(", ")
    } else {
        format!(
            "{}, ... ({} columns in all)",
            shown.join(", "),
            header.len()
        )
    }
}

/// The columns of `header` the glob `patterns` match, each once, in pattern then header order,
/// for the `role` (`gyro`, `input`) they play: a pattern that matches nothing, or only columns
/// `reserved` keeps for another role, is an error naming it.
fn match_columns(
    header: &[String],
    patterns: &[String],
    role: &'static str,
    reserved: &dyn Fn(usize) -> bool,
    origin: &str,
) -> Result<Vec<usize>, CsvError> {
    let mut taken = vec![false; header.len()];
    let mut out = Vec::new();
    for pattern in patterns {
        let glob = glob::Pattern::new(pattern).map_err(|e| CsvError::BadPattern {
            pattern: pattern.clone(),
            message: e.to_string(),
        })?;
        let before = out.len();
        let mut reserved_match = None;
        for (i, name) in header.iter().enumerate() {
            if !glob.matches(name) {
                continue;
            }
            if reserved(i) {
                reserved_match.get_or_insert(name.clone());
            } else if !taken[i] {
                taken[i] = true;
                out.push(i);
            }
        }
        if out.len() == before {
            return Err(match reserved_match {
                Some(name) => CsvError::ReservedMatch {
                    role,
                    path: origin.into(),
                    pattern: pattern.clone(),
                    name,
                },
                None => CsvError::NoMatch {
                    role,
                    path: origin.into(),
                    pattern: pattern.clone(),
                    header: list_names(header),
                },
            });
        }
    }
    Ok(out)
}
