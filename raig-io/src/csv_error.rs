//! `CsvError`: why a CSV file could not be read or written, each variant naming the file and,
//! where it applies, the line, column and field, and saying what was expected.

use std::io;

use raig_core::RecordingError;
use thiserror::Error;

/// Why a CSV file could not be read or written. Every variant names the file, and the line and
/// column where there is one.
#[derive(Debug, Error)]
pub enum CsvError {
    /// The file could not be opened, read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: io::Error,
    },
    /// A text table that the CSV parser cannot read.
    #[error("{path}, line {line}: {message}")]
    Table {
        /// The file.
        path: String,
        /// 1-based line.
        line: u64,
        /// What is wrong.
        message: String,
    },
    /// The file has no header row.
    #[error("{path}: the file is empty; expected a header row naming the columns")]
    Empty {
        /// The file.
        path: String,
    },
    /// A header but no data rows.
    #[error("{path}: the header has no data rows below it")]
    NoRows {
        /// The file.
        path: String,
    },
    /// Two header columns with one name.
    #[error("{path}, line 1: column `{}` appears twice (columns {first} and {second})", raig_core::excerpt(.name))]
    DuplicateColumn {
        /// The file.
        path: String,
        /// The name.
        name: String,
        /// 1-based index of its first occurrence.
        first: usize,
        /// 1-based index of the second.
        second: usize,
    },
    /// A named column that is not in the header.
    #[error(
        "{path}, line 1: no column named `{}` (the {role} column); the header has: {}"
    , raig_core::excerpt(.name), .header)]
    MissingColumn {
        /// The file.
        path: String,
        /// The name asked for.
        name: String,
        /// What it was for.
        role: &'static str,
        /// The header's names, comma-separated.
        header: String,
    },
    /// A gyro or input pattern that matches no column.
    #[error(
        "{path}, line 1: the {role} pattern `{}` matches no column; the header has: {}"
    , raig_core::excerpt(.pattern), .header)]
    NoMatch {
        /// The file.
        path: String,
        /// `gyro` or `input`.
        role: &'static str,
        /// The pattern.
        pattern: String,
        /// The header's names.
        header: String,
    },
    /// A gyro or input pattern that matches only the time, truth (or, for a gyro, input)
    /// columns.
    #[error(
        "{path}, line 1: the {role} pattern `{}` matches only `{}`, which is the time, a truth or an input column and cannot also be a {role}"
    , raig_core::excerpt(.pattern), raig_core::excerpt(.name))]
    ReservedMatch {
        /// The file.
        path: String,
        /// `gyro` or `input`.
        role: &'static str,
        /// The pattern.
        pattern: String,
        /// The reserved column it matched.
        name: String,
    },
    /// A line longer than [`MAX_LINE_BYTES`] (not a text CSV file, e.g. `/dev/zero`).
    #[error(
        "{path}, line {line}: a line longer than {max} bytes; this does not look like a CSV recording"
    )]
    LineTooLong {
        /// The file.
        path: String,
        /// The line.
        line: u64,
        /// The limit, bytes.
        max: u64,
    },
    /// A pattern that is not a valid glob.
    #[error("gyro pattern `{}` is not a valid glob: {message}", raig_core::excerpt(.pattern))]
    BadPattern {
        /// The pattern.
        pattern: String,
        /// Why.
        message: String,
    },
    /// No gyro columns at all.
    #[error(
        "{path}, line 1: no gyro columns (the header has only: {}); name them with --gyros"
    , .header)]
    NoGyros {
        /// The file.
        path: String,
        /// The header's names.
        header: String,
    },
    /// A row with a different number of fields from the header.
    #[error("{path}, line {line}: {found} fields, but the header has {expected} columns")]
    Ragged {
        /// The file.
        path: String,
        /// File line.
        line: u64,
        /// Fields in the header.
        expected: usize,
        /// Fields in the row.
        found: usize,
    },
    /// A field that is not a number.
    #[error("{path}, line {line}, column {column} (`{}`): `{}` is not a number", raig_core::excerpt(.name), raig_core::excerpt(.field))]
    NotNumeric {
        /// The file.
        path: String,
        /// File line.
        line: u64,
        /// 1-based column index.
        column: usize,
        /// Column name.
        name: String,
        /// The text found.
        field: String,
    },
    /// NaN or infinity.
    #[error(
        "{path}, line {line}, column {column} (`{}`): `{}` is not finite; expected a finite number"
    , raig_core::excerpt(.name), raig_core::excerpt(.field))]
    NonFinite {
        /// The file.
        path: String,
        /// File line.
        line: u64,
        /// 1-based column index.
        column: usize,
        /// Column name.
        name: String,
        /// The text found.
        field: String,
    },
    /// Time that does not increase.
    #[error(
        "{path}, line {line}: time {time_s} s is not after the previous row's {previous_s} s; timestamps must increase"
    )]
    NonIncreasingTime {
        /// The file.
        path: String,
        /// File line.
        line: u64,
        /// This row's time.
        time_s: f64,
        /// The previous row's.
        previous_s: f64,
    },
    /// A scale factor that is not a positive finite number.
    #[error("--scale: expected a positive finite factor into deg/s, found {0}")]
    BadScale(f64),
    /// Per-column scales that do not match the selected gyro columns one for one.
    #[error("{path}: {scales} gyro scales for {columns} selected gyro columns")]
    ScaleCount {
        /// The file.
        path: String,
        /// Scales given.
        scales: usize,
        /// Columns selected.
        columns: usize,
    },
    /// Malformed CSV (bad quoting, invalid UTF-8 in the header).
    #[error("{path}, line {line}: {message}")]
    Malformed {
        /// The file.
        path: String,
        /// File line.
        line: u64,
        /// The parser's message.
        message: String,
    },
    /// Columns of different lengths handed to the writer.
    #[error("{path}: column `{}` has {found} values, expected {expected}", raig_core::excerpt(.name))]
    ColumnLength {
        /// The file.
        path: String,
        /// The column.
        name: String,
        /// Values expected.
        expected: usize,
        /// Values given.
        found: usize,
    },
    /// A value raig computed is not finite: an internal error, not the input's (nothing was
    /// written).
    #[error(
        "internal error: raig computed {value} for `{name}` at row {row} of the output {path}; nothing was written (the inputs passed their checks: please report this with the command that gave it)"
    )]
    OutputNotFinite {
        /// The output file.
        path: String,
        /// The data row (1 = the first below the header).
        row: u64,
        /// The column.
        name: String,
        /// The value.
        value: f64,
    },
    /// A `.npy` file and its `.npy.json` sidecar that do not describe the same data (a run
    /// stopped between writing the two, or one of them replaced by hand).
    #[error(
        "{data} and its sidecar {sidecar} do not belong together: {what}; write the pair again (raig puts the data in place first and the sidecar last, so a run stopped between the two leaves them mismatched)"
    )]
    PairMismatch {
        /// The data file.
        data: String,
        /// The sidecar.
        sidecar: String,
        /// What differs.
        what: String,
    },
    /// The rows do not form a valid recording.
    #[error("{path}: {source}")]
    Recording {
        /// The file.
        path: String,
        /// The cause.
        source: RecordingError,
    },
}
