//! Writing CSV: recordings (`write_csv`, shortest round-trip float formatting, so a
//! write-read cycle is bit-exact), named columns (`write_columns_csv`) and text tables
//! (`write_table_csv`, quoted where needed, and its reader `read_table_csv`), all atomically;
//! `ColumnsWriter`, the row format of named columns, row by row (streaming output).

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::Path;

use raig_core::Recording;

use crate::csv_io::{CsvError, DEFAULT_TIME_COLUMN, TRUTH_HEADING_COLUMN, TRUTH_RATE_COLUMN};

fn push_f64(line: &mut Vec<u8>, value: f64, buffer: &mut ryu::Buffer) {
    line.extend_from_slice(buffer.format_finite(value).as_bytes());
}

/// Write `recording` as CSV to `path`: `t_s`, one column per gyro (deg/s), then
/// `truth_rate_dps` and `truth_heading_deg` where present.
pub fn write_csv(path: &Path, recording: &Recording) -> Result<(), CsvError> {
    let origin = path.display().to_string();
    let io_error = |source| CsvError::Io {
        path: origin.clone(),
        source,
    };
    let file = crate::atomic::AtomicFile::create(path).map_err(io_error)?;
    let mut writer = BufWriter::with_capacity(1 << 20, file);
    write_csv_to(&mut writer, recording).map_err(io_error)?;
    let file = writer.into_inner().map_err(|e| io_error(e.into_error()))?;
    file.commit().map_err(io_error)
}

/// Write `recording` as CSV to any writer (see [`write_csv`]). Floats use the shortest text
/// that parses back to the same bits.
pub fn write_csv_to<W: Write>(writer: &mut W, recording: &Recording) -> io::Result<()> {
    let mut line = Vec::with_capacity(64 + 24 * recording.n_gyros());
    line.extend_from_slice(DEFAULT_TIME_COLUMN.as_bytes());
    for name in recording.gyro_names() {
        line.push(b',');
        line.extend_from_slice(name.as_bytes());
    }
    if recording.truth_rate_dps().is_some() {
        line.extend_from_slice(b",");
        line.extend_from_slice(TRUTH_RATE_COLUMN.as_bytes());
    }
    if recording.truth_heading_deg().is_some() {
        line.extend_from_slice(b",");
        line.extend_from_slice(TRUTH_HEADING_COLUMN.as_bytes());
    }
    line.push(b'\n');
    writer.write_all(&line)?;
    let mut buffer = ryu::Buffer::new();
    for frame in recording.frames() {
        line.clear();
        push_f64(&mut line, frame.time_s, &mut buffer);
        for &rate in frame.rates_dps {
            line.push(b',');
            push_f64(&mut line, rate, &mut buffer);
        }
        for value in [frame.truth_rate_dps, frame.truth_heading_deg]
            .into_iter()
            .flatten()
        {
            line.push(b',');
            push_f64(&mut line, value, &mut buffer);
        }
        line.push(b'\n');
        writer.write_all(&line)?;
    }
    Ok(())
}

/// Write named columns of equal length as CSV (for filter outputs and analysis tables).
/// Values must be finite (a non-finite one is raig's own fault, [`CsvError::OutputNotFinite`],
/// and nothing is written); they are written in shortest round-trip form.
pub fn write_columns_csv(path: &Path, names: &[&str], columns: &[&[f64]]) -> Result<(), CsvError> {
    let origin = path.display().to_string();
    let rows = columns.first().map_or(0, |c| c.len());
    for (name, column) in names.iter().zip(columns) {
        if column.len() != rows {
            return Err(CsvError::ColumnLength {
                path: origin,
                name: (*name).into(),
                expected: rows,
                found: column.len(),
            });
        }
        if let Some(k) = column.iter().position(|v| !v.is_finite()) {
            return Err(CsvError::OutputNotFinite {
                path: origin,
                row: k as u64 + 1,
                name: (*name).into(),
                value: column[k],
            });
        }
    }
    let io_error = |source| CsvError::Io {
        path: origin.clone(),
        source,
    };
    let file = crate::atomic::AtomicFile::create(path).map_err(io_error)?;
    let mut writer = ColumnsWriter::new(BufWriter::new(file), names).map_err(io_error)?;
    let mut values = vec![0.0; columns.len()];
    for row in 0..rows {
        for (v, column) in values.iter_mut().zip(columns) {
            *v = column[row];
        }
        writer.write_row(&values).map_err(io_error)?;
    }
    let file = writer
        .into_inner()
        .into_inner()
        .map_err(|e| io_error(e.into_error()))?;
    file.commit().map_err(io_error)
}

/// Rows of named float columns written one at a time, in shortest round-trip form (the one
/// row format of [`write_columns_csv`] and of `raig filter --stream`); with
/// [`ColumnsWriter::flush_each_row`], every row is flushed as it is written (a pipe's reader
/// sees each estimate at once).
pub struct ColumnsWriter<W: Write> {
    writer: W,
    line: Vec<u8>,
    buffer: ryu::Buffer,
    columns: usize,
    flush: bool,
}

impl<W: Write> ColumnsWriter<W> {
    /// Write the header `names` to `writer`.
    pub fn new(mut writer: W, names: &[&str]) -> io::Result<Self> {
        let mut line = names.join(",").into_bytes();
        line.push(b'\n');
        writer.write_all(&line)?;
        Ok(Self {
            writer,
            line,
            buffer: ryu::Buffer::new(),
            columns: names.len(),
            flush: false,
        })
    }

    /// Flush after every row.
    pub fn flush_each_row(mut self, flush: bool) -> Self {
        self.flush = flush;
        self
    }

    /// Write one row (finite values, one per column; callers check finiteness first where
    /// they can name the column, and a non-finite value here is an `InvalidData` error).
    pub fn write_row(&mut self, values: &[f64]) -> io::Result<()> {
        if values.len() != self.columns || values.iter().any(|v| !v.is_finite()) {
            return Err(io::Error::new(
                io::ErrorKind::InvalidData,
                format!(
                    "a row of {} finite values for {} columns: {values:?}",
                    values.len(),
                    self.columns
                ),
            ));
        }
        self.line.clear();
        for (i, &value) in values.iter().enumerate() {
            if i > 0 {
                self.line.push(b',');
            }
            push_f64(&mut self.line, value, &mut self.buffer);
        }
        self.line.push(b'\n');
        self.writer.write_all(&self.line)?;
        if self.flush {
            self.writer.flush()?;
        }
        Ok(())
    }

    /// Flush what is buffered.
    pub fn flush(&mut self) -> io::Result<()> {
        self.writer.flush()
    }

    /// The writer back.
    pub fn into_inner(self) -> W {
        self.writer
    }
}

/// Write a table of text fields as CSV, atomically (header, then one record per row; fields
/// quoted where they must be, RFC 4180): the one writer of raig's text tables (experiment
/// results and summaries). Numbers are formatted by the caller (`f64`'s `Display` is the
/// shortest round-trip form).
pub fn write_table_csv<S: AsRef<str>>(
    path: &Path,
    header: &[S],
    rows: &[Vec<String>],
) -> Result<(), CsvError> {
    let origin = path.display().to_string();
    let io_error = |source| CsvError::Io {
        path: origin.clone(),
        source,
    };
    let mut file = crate::atomic::AtomicFile::create(path).map_err(io_error)?;
    file.write_all(&table_csv_bytes(header, rows))
        .map_err(io_error)?;
    file.commit().map_err(io_error)
}

/// The bytes [`write_table_csv`] writes: the header record, then the rows.
pub fn table_csv_bytes<S: AsRef<str>>(header: &[S], rows: &[Vec<String>]) -> Vec<u8> {
    let header: Vec<String> = header.iter().map(|h| h.as_ref().to_string()).collect();
    let mut bytes = csv_records_bytes(std::slice::from_ref(&header));
    bytes.extend(csv_records_bytes(rows));
    bytes
}

/// CSV records of text fields (quoted where they must be, `\n`-terminated), e.g. rows
/// appended to a table as they come.
pub fn csv_records_bytes(rows: &[Vec<String>]) -> Vec<u8> {
    let mut writer = csv::WriterBuilder::new()
        .flexible(true)
        .from_writer(Vec::new());
    for row in rows {
        writer
            .write_record(row)
            .expect("writing to memory cannot fail");
    }
    writer.into_inner().expect("writing to memory cannot fail")
}

/// Read a CSV table of text fields written by [`write_table_csv`]: the header and the rows,
/// each checked to have the header's width.
pub fn read_table_csv(path: &Path) -> Result<(Vec<String>, Vec<Vec<String>>), CsvError> {
    let origin = path.display().to_string();
    let file = File::open(path).map_err(|source| CsvError::Io {
        path: origin.clone(),
        source,
    })?;
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .from_reader(file);
    let mut records = reader.records();
    let table_error = |e: csv::Error| CsvError::Table {
        path: origin.clone(),
        line: e.position().map_or(0, |p| p.line()),
        message: e.to_string(),
    };
    let header: Vec<String> = match records.next() {
        Some(r) => r.map_err(table_error)?.iter().map(str::to_string).collect(),
        None => return Err(CsvError::Empty { path: origin }),
    };
    let mut rows = Vec::new();
    for (i, record) in records.enumerate() {
        let record = record.map_err(table_error)?;
        if record.len() != header.len() {
            return Err(CsvError::Ragged {
                path: origin,
                line: i as u64 + 2,
                found: record.len(),
                expected: header.len(),
            });
        }
        rows.push(record.iter().map(str::to_string).collect());
    }
    Ok((header, rows))
}
