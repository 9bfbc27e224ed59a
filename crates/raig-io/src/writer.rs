//! Streaming recording writers: CSV (`.csv`) or NumPy (`.npy` plus a `.npy.json` sidecar naming
//! the columns and units), chosen by extension, fed frame by frame so long simulations never sit
//! in memory. Reading `.npy` back goes through the sidecar and the same column selection as CSV.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use npyz::WriterBuilder;
use raig_core::{Metadata, Recording};
use serde::{Deserialize, Serialize};

use crate::csv_io::{
    ColumnSelection, CsvError, DEFAULT_TIME_COLUMN, ReadReport, TRUTH_HEADING_COLUMN,
    TRUTH_RATE_COLUMN, plan_columns,
};

/// The sidecar of a `.npy` recording: what each column is.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NpySidecar {
    /// Column names, in order.
    pub columns: Vec<String>,
    /// Unit of each column.
    pub units: Vec<String>,
    /// Rows and columns of the array.
    pub shape: [u64; 2],
    /// Where the data came from.
    pub source: String,
}

/// The sidecar path of `path` (`out.npy` -> `out.npy.json`).
pub fn sidecar_path(path: &Path) -> PathBuf {
    let mut name = path.as_os_str().to_owned();
    name.push(".json");
    PathBuf::from(name)
}

enum Sink {
    Csv(BufWriter<File>),
    Npy(npyz::NpyWriter<f64, BufWriter<File>>),
}

/// Writes frames of a recording to `.csv` or `.npy`.
pub struct RecordingWriter {
    path: PathBuf,
    temp: tempfile::TempPath,
    sink: Sink,
    columns: usize,
    row: Vec<f64>,
    line: Vec<u8>,
    buffer: ryu::Buffer,
    rows_left: Option<u64>,
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> CsvError + '_ {
    move |source| CsvError::Io {
        path: path.display().to_string(),
        source,
    }
}

impl RecordingWriter {
    /// Start writing. `rows` is required up front for `.npy` (its header holds the shape).
    pub fn create(
        path: &Path,
        gyro_names: &[String],
        has_truth: bool,
        rows: u64,
        metadata: &Metadata,
    ) -> Result<Self, CsvError> {
        let mut columns = vec![DEFAULT_TIME_COLUMN.to_string()];
        columns.extend(gyro_names.iter().cloned());
        let mut units = vec!["s".to_string()];
        units.extend(gyro_names.iter().map(|_| "deg/s".to_string()));
        if has_truth {
            columns.push(TRUTH_RATE_COLUMN.into());
            columns.push(TRUTH_HEADING_COLUMN.into());
            units.push("deg/s".into());
            units.push("deg".into());
        }
        let (file, temp, _) = crate::atomic::AtomicFile::create(path)
            .map_err(io(path))?
            .into_parts();
        let out = BufWriter::with_capacity(1 << 20, file);
        let is_npy = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("npy"));
        let sink = if is_npy {
            let sidecar = NpySidecar {
                columns: columns.clone(),
                units,
                shape: [rows, columns.len() as u64],
                source: metadata.source.clone(),
            };
            let text = serde_json::to_string_pretty(&sidecar).map_err(|e| CsvError::Io {
                path: sidecar_path(path).display().to_string(),
                source: std::io::Error::other(e),
            })?;
            crate::atomic::write_atomic(&sidecar_path(path), text.as_bytes())
                .map_err(io(&sidecar_path(path)))?;
            let writer = npyz::WriteOptions::new()
                .default_dtype()
                .shape(&[rows, columns.len() as u64])
                .writer(out)
                .begin_nd()
                .map_err(io(path))?;
            Sink::Npy(writer)
        } else {
            let mut out = out;
            writeln!(out, "{}", columns.join(",")).map_err(io(path))?;
            Sink::Csv(out)
        };
        Ok(Self {
            path: path.to_path_buf(),
            temp,
            sink,
            columns: columns.len(),
            row: Vec::with_capacity(columns.len()),
            line: Vec::new(),
            buffer: ryu::Buffer::new(),
            rows_left: is_npy.then_some(rows),
        })
    }

    /// Append one frame.
    pub fn push(
        &mut self,
        time_s: f64,
        rates_dps: &[f64],
        truth: Option<(f64, f64)>,
    ) -> Result<(), CsvError> {
        self.row.clear();
        self.row.push(time_s);
        self.row.extend_from_slice(rates_dps);
        if let Some((rate, heading)) = truth {
            self.row.push(rate);
            self.row.push(heading);
        }
        if self.row.len() != self.columns {
            return Err(CsvError::ColumnLength {
                path: self.path.display().to_string(),
                name: "frame".into(),
                expected: self.columns,
                found: self.row.len(),
            });
        }
        match &mut self.sink {
            Sink::Csv(out) => {
                self.line.clear();
                for (i, v) in self.row.iter().enumerate() {
                    if i > 0 {
                        self.line.push(b',');
                    }
                    self.line
                        .extend_from_slice(self.buffer.format(*v).as_bytes());
                }
                self.line.push(b'\n');
                out.write_all(&self.line).map_err(io(&self.path))?;
            }
            Sink::Npy(w) => {
                match self.rows_left.as_mut() {
                    Some(0) | None => {
                        return Err(CsvError::Io {
                            path: self.path.display().to_string(),
                            source: std::io::Error::other(
                                "more rows than the .npy header declared",
                            ),
                        });
                    }
                    Some(left) => *left -= 1,
                }
                w.extend(self.row.iter().copied()).map_err(io(&self.path))?;
            }
        }
        Ok(())
    }

    /// Flush and close, then rename into place (until then the target is untouched; a writer
    /// dropped unfinished leaves no file); checks that a `.npy` got every row its header
    /// declared.
    pub fn finish(self) -> Result<(), CsvError> {
        let path = self.path.clone();
        let temp = self.temp;
        match self.sink {
            Sink::Csv(mut out) => out.flush().map_err(io(&path))?,
            Sink::Npy(w) => {
                if let Some(left) = self.rows_left
                    && left > 0
                {
                    return Err(CsvError::Io {
                        path: path.display().to_string(),
                        source: std::io::Error::other(format!("{left} rows missing from the .npy")),
                    });
                }
                w.finish().map_err(io(&path))?
            }
        }
        crate::atomic::commit_path(temp, &path).map_err(io(&path))
    }
}

/// Write a whole recording to `.csv` or `.npy` (by extension).
pub fn write_recording(path: &Path, recording: &Recording) -> Result<(), CsvError> {
    let truth = recording.truth_rate_dps().is_some() && recording.truth_heading_deg().is_some();
    let mut w = RecordingWriter::create(
        path,
        recording.gyro_names(),
        truth,
        recording.len() as u64,
        recording.metadata(),
    )?;
    for f in recording.frames() {
        let t = if truth {
            Some((
                f.truth_rate_dps.unwrap_or(0.0),
                f.truth_heading_deg.unwrap_or(0.0),
            ))
        } else {
            None
        };
        w.push(f.time_s, f.rates_dps, t)?;
    }
    w.finish()
}

/// Read a `.npy` recording (with its `.npy.json` sidecar), selecting columns as for CSV.
pub fn read_npy(
    path: &Path,
    columns: &ColumnSelection,
) -> Result<(Recording, ReadReport), CsvError> {
    let origin = path.display().to_string();
    let side_path = sidecar_path(path);
    let side_text = std::fs::read_to_string(&side_path).map_err(io(&side_path))?;
    let sidecar: NpySidecar =
        serde_json::from_str(&side_text).map_err(|e| CsvError::Malformed {
            path: side_path.display().to_string(),
            line: e.line() as u64,
            message: e.to_string(),
        })?;
    let bytes = std::fs::read(path).map_err(io(path))?;
    let npy = npyz::NpyFile::new(&bytes[..]).map_err(io(path))?;
    let shape = npy.shape().to_vec();
    let cols = sidecar.columns.len();
    if shape.len() != 2 || shape[1] as usize != cols {
        return Err(CsvError::Ragged {
            path: origin,
            line: 1,
            expected: cols,
            found: shape.get(1).copied().unwrap_or(0) as usize,
        });
    }
    let fortran = npy.order() == npyz::Order::Fortran;
    let data: Vec<f64> = npy.into_vec().map_err(io(path))?;
    // `fortran_order: True` stores column by column: lay it out row by row.
    let data = if fortran {
        let rows = shape[0] as usize;
        let mut c_order = vec![0.0; data.len()];
        for c in 0..cols {
            for r in 0..rows {
                c_order[r * cols + c] = data[c * rows + r];
            }
        }
        c_order
    } else {
        data
    };
    let plan = plan_columns(&sidecar.columns, columns, &origin)?;
    let names: Vec<String> = plan
        .gyros
        .iter()
        .map(|&i| sidecar.columns[i].clone())
        .collect();
    let metadata = Metadata {
        source: format!("{origin} ({})", sidecar.source),
        scale_to_dps: columns.scale,
        extra: Default::default(),
    };
    let mut recording = Recording::with_capacity(names.clone(), metadata, shape[0] as usize)
        .map_err(|source| CsvError::Recording {
            path: origin.clone(),
            source,
        })?;
    let mut rates = vec![0.0; names.len()];
    let mut implausible = Vec::new();
    let mut implausible_count = 0usize;
    for (r, row) in data.chunks_exact(cols).enumerate() {
        for (v, &c) in rates.iter_mut().zip(&plan.gyros) {
            *v = row[c] * columns.scale;
            if v.abs() > crate::csv_io::PLAUSIBLE_RATE_DPS {
                implausible_count += 1;
                if implausible.len() < crate::csv_io::LISTED_IMPLAUSIBLE {
                    // Rows are "lines" of the array, counted from 1 like a CSV's data.
                    implausible.push((r as u64 + 1, sidecar.columns[c].clone(), *v));
                }
            }
        }
        let tr = plan.truth_rate.map(|c| row[c] * columns.scale);
        let th = plan.truth_heading.map(|c| row[c]);
        recording
            .push_frame(row[plan.time], &rates, tr, th)
            .map_err(|source| CsvError::Recording {
                path: format!("{origin}, row {r}"),
                source,
            })?;
    }
    let rows = recording.len();
    Ok((
        recording,
        ReadReport {
            rows,
            gaps: Vec::new(),
            gyro_columns: names,
            implausible,
            implausible_count,
        },
    ))
}
