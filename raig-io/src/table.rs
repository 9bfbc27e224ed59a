//! Numeric columns of any CSV table by name or glob (plain or gzip, see [`crate::input`]):
//! what scoring reads from a filter's output and from its recording (truth quaternions,
//! motion flags, accelerometers). Every field of a kept column must be a number (`nan` is
//! one); errors name the file, line and column.

use std::path::Path;

use crate::csv_error::CsvError;
use crate::input::open_input;

/// The columns a [`read_numeric_columns`] kept, in header order.
#[derive(Clone, Debug, PartialEq)]
pub struct NumericTable {
    /// The file, as errors name it.
    pub origin: String,
    /// Every name of the header, in order (kept or not).
    pub header: Vec<String>,
    /// The kept columns' names, in header order.
    pub names: Vec<String>,
    /// The kept columns' values, one vector per column.
    pub columns: Vec<Vec<f64>>,
}

impl NumericTable {
    /// The column named `name`, if it was kept.
    pub fn get(&self, name: &str) -> Option<&[f64]> {
        self.names
            .iter()
            .position(|n| n == name)
            .map(|i| self.columns[i].as_slice())
    }

    /// The column named `name`, or an error naming it, its `role` and the header.
    pub fn require(&self, name: &str, role: &'static str) -> Result<&[f64], CsvError> {
        self.get(name).ok_or_else(|| CsvError::MissingColumn {
            path: self.origin.clone(),
            name: name.to_string(),
            role,
            header: self.header.join(", "),
        })
    }

    /// The kept columns whose names match the glob `pattern`, in header order; an error
    /// naming the pattern's `role` when none does (or the pattern is not a glob).
    pub fn matching(&self, pattern: &str, role: &str) -> Result<Vec<&[f64]>, CsvError> {
        let glob = glob::Pattern::new(pattern).map_err(|e| CsvError::Table {
            path: self.origin.clone(),
            line: 1,
            message: format!(
                "the {role} pattern `{pattern}` is not a valid glob: {}",
                e.msg
            ),
        })?;
        let found: Vec<&[f64]> = self
            .names
            .iter()
            .zip(&self.columns)
            .filter(|(n, _)| glob.matches(n))
            .map(|(_, c)| c.as_slice())
            .collect();
        if found.is_empty() {
            return Err(CsvError::Table {
                path: self.origin.clone(),
                line: 1,
                message: format!(
                    "the {role} pattern `{pattern}` matches no column; the header has: {}",
                    self.header.join(", ")
                ),
            });
        }
        Ok(found)
    }

    /// How many rows the table has.
    pub fn rows(&self) -> usize {
        self.columns.first().map_or(0, Vec::len)
    }
}

/// Whether the column `name` matches the glob `pattern` (as [`NumericTable::matching`] and the
/// CSV reader match them); a pattern that is not a glob matches nothing.
pub fn pattern_matches(pattern: &str, name: &str) -> bool {
    glob::Pattern::new(pattern).is_ok_and(|g| g.matches(name))
}

/// Read the columns of the CSV table at `path` whose names `keep` accepts, every field a
/// number. The header must be followed by at least one row, every row as wide as the header.
pub fn read_numeric_columns(
    path: &Path,
    keep: impl Fn(&str) -> bool,
) -> Result<NumericTable, CsvError> {
    let input = open_input(path)?;
    let origin = input.origin;
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .from_reader(input.reader);
    let mut records = reader.records();
    let table_error = |e: csv::Error| match e.kind() {
        csv::ErrorKind::Io(_) => CsvError::Io {
            path: origin.clone(),
            source: std::io::Error::other(e.to_string()),
        },
        _ => CsvError::Table {
            path: origin.clone(),
            line: e.position().map_or(0, |p| p.line()),
            message: e.to_string(),
        },
    };
    let header: Vec<String> = match records.next() {
        Some(r) => r
            .map_err(table_error)?
            .iter()
            .map(|s| s.trim().to_string())
            .collect(),
        None => {
            return Err(CsvError::Empty {
                path: origin.clone(),
            });
        }
    };
    for (i, name) in header.iter().enumerate() {
        if let Some(j) = header[..i].iter().position(|n| n == name) {
            return Err(CsvError::DuplicateColumn {
                path: origin.clone(),
                name: name.clone(),
                first: j + 1,
                second: i + 1,
            });
        }
    }
    let kept: Vec<usize> = (0..header.len()).filter(|&i| keep(&header[i])).collect();
    let mut columns = vec![Vec::new(); kept.len()];
    let mut line = 1u64;
    for record in records {
        let record = record.map_err(table_error)?;
        line = record.position().map_or(line + 1, |p| p.line());
        if record.len() == 1 && record.get(0).is_some_and(|f| f.trim().is_empty()) {
            continue;
        }
        if record.len() != header.len() {
            return Err(CsvError::Ragged {
                path: origin.clone(),
                line,
                expected: header.len(),
                found: record.len(),
            });
        }
        for (column, &i) in columns.iter_mut().zip(&kept) {
            let field = record.get(i).unwrap_or("").trim();
            let value: f64 = field.parse().map_err(|_| CsvError::NotNumeric {
                path: origin.clone(),
                line,
                column: i + 1,
                name: header[i].clone(),
                field: field.to_string(),
            })?;
            column.push(value);
        }
    }
    if line == 1 {
        return Err(CsvError::NoRows { path: origin });
    }
    let names = kept.iter().map(|&i| header[i].clone()).collect();
    Ok(NumericTable {
        origin,
        header,
        names,
        columns,
    })
}
