//! Streaming recording writers: CSV (`.csv`) or NumPy (`.npy` plus a `.npy.json` sidecar naming
//! the columns and units, with the data's shape and CRC-32), chosen by extension, fed frame by
//! frame so long simulations never sit in memory. The pair appears together: both are written to
//! temporary files, the old sidecar is removed, the data renamed into place and the sidecar
//! last. Reading `.npy` back goes through the sidecar (refused, naming both files, when its shape
//! or checksum does not match the data) and the same column selection as CSV.

use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use npyz::WriterBuilder;
use raig_core::{Metadata, Recording};
use serde::{Deserialize, Serialize};

use crate::atomic::AtomicFile;
use crate::csv_io::{
    ColumnSelection, CsvError, DEFAULT_TIME_COLUMN, ReadReport, TRUTH_HEADING_COLUMN,
    TRUTH_RATE_COLUMN,
};
use crate::csv_plan::plan_columns;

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
    /// CRC-32 (IEEE) of the whole `.npy` file, header included; absent in sidecars written
    /// before raig recorded it (then only the shape is checked).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub data_crc32: Option<u32>,
}

/// The sidecar path of `path` (`out.npy` -> `out.npy.json`).
pub fn sidecar_path(path: &Path) -> PathBuf {
    let mut name = path.as_os_str().to_owned();
    name.push(".json");
    PathBuf::from(name)
}

/// The `.npy` data file and the CRC-32 of what has been written to it, shared between the npy
/// writer (through a buffer, so the lock is taken once per MiB) and [`RecordingWriter::finish`],
/// which takes them back once the npy writer is done.
#[derive(Clone)]
struct Checksummed(std::sync::Arc<std::sync::Mutex<(AtomicFile, crc32fast::Hasher)>>);

impl Write for Checksummed {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let mut guard = self
            .0
            .lock()
            .map_err(|_| std::io::Error::other("poisoned"))?;
        let n = guard.0.write(buf)?;
        guard.1.update(&buf[..n]);
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        let mut guard = self
            .0
            .lock()
            .map_err(|_| std::io::Error::other("poisoned"))?;
        guard.0.flush()
    }
}

type Out = BufWriter<AtomicFile>;

enum Sink {
    Csv(Out),
    Npy {
        writer: npyz::NpyWriter<f64, BufWriter<Checksummed>>,
        data: Checksummed,
        sidecar: NpySidecar,
    },
}

/// Writes frames of a recording to `.csv` or `.npy`.
pub struct RecordingWriter {
    path: PathBuf,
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
        let file = AtomicFile::create(path).map_err(io(path))?;
        let is_npy = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("npy"));
        let sink = if is_npy {
            let sidecar = NpySidecar {
                columns: columns.clone(),
                units,
                shape: [rows, columns.len() as u64],
                source: metadata.source.clone(),
                data_crc32: None,
            };
            let data = Checksummed(std::sync::Arc::new(std::sync::Mutex::new((
                file,
                crc32fast::Hasher::new(),
            ))));
            let writer = npyz::WriteOptions::new()
                .default_dtype()
                .shape(&[rows, columns.len() as u64])
                .writer(BufWriter::with_capacity(1 << 20, data.clone()))
                .begin_nd()
                .map_err(io(path))?;
            Sink::Npy {
                writer,
                data,
                sidecar,
            }
        } else {
            let mut out = BufWriter::with_capacity(1 << 20, file);
            writeln!(out, "{}", columns.join(",")).map_err(io(path))?;
            Sink::Csv(out)
        };
        Ok(Self {
            path: path.to_path_buf(),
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
            Sink::Npy { writer: w, .. } => {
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
    /// declared, and puts the pair in place data first, sidecar last (the old sidecar removed
    /// before, so that no moment pairs old and new).
    pub fn finish(self) -> Result<(), CsvError> {
        let path = self.path;
        let commit = |out: Out| {
            out.into_inner()
                .map_err(|e| e.into_error())
                .and_then(AtomicFile::commit)
                .map_err(io(&path))
        };
        match self.sink {
            Sink::Csv(out) => commit(out),
            Sink::Npy {
                writer,
                data,
                mut sidecar,
            } => {
                if let Some(left) = self.rows_left
                    && left > 0
                {
                    return Err(CsvError::Io {
                        path: path.display().to_string(),
                        source: std::io::Error::other(format!("{left} rows missing from the .npy")),
                    });
                }
                writer.finish().map_err(io(&path))?;
                let (file, crc) = std::sync::Arc::try_unwrap(data.0)
                    .ok()
                    .and_then(|m| m.into_inner().ok())
                    .ok_or_else(|| {
                        io(&path)(std::io::Error::other("the .npy writer is still open"))
                    })?;
                sidecar.data_crc32 = Some(crc.finalize());
                let side_path = sidecar_path(&path);
                let text = serde_json::to_string_pretty(&sidecar).map_err(|e| CsvError::Io {
                    path: side_path.display().to_string(),
                    source: std::io::Error::other(e),
                })?;
                let mut side = AtomicFile::create(&side_path).map_err(io(&side_path))?;
                side.write_all(text.as_bytes()).map_err(io(&side_path))?;
                crate::atomic::remove_companion(&side_path).map_err(io(&side_path))?;
                file.commit().map_err(io(&path))?;
                side.commit().map_err(io(&side_path))
            }
        }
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
    let mismatch = |what: String| CsvError::PairMismatch {
        data: origin.clone(),
        sidecar: side_path.display().to_string(),
        what,
    };
    if let Some(crc) = sidecar.data_crc32 {
        let found = crc32fast::hash(&bytes);
        if found != crc {
            return Err(mismatch(format!(
                "the data's CRC-32 is {found:08x}, the sidecar's {crc:08x}"
            )));
        }
    }
    let npy = npyz::NpyFile::new(&bytes[..]).map_err(io(path))?;
    let shape = npy.shape().to_vec();
    let cols = sidecar.columns.len();
    if shape.len() != 2 || shape[..] != sidecar.shape[..] || shape[1] as usize != cols {
        return Err(mismatch(format!(
            "the data's shape is {shape:?}, the sidecar's {:?} with {cols} column names",
            sidecar.shape
        )));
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
    let mut implausible = crate::checks::Implausible::default();
    // The plan's last `plan.inputs` columns are the inputs: unscaled, not readings.
    let gyros = plan.gyros.len() - plan.inputs;
    for (r, row) in data.chunks_exact(cols).enumerate() {
        for (k, (v, &c)) in rates.iter_mut().zip(&plan.gyros).enumerate() {
            *v = row[c] * plan.gyro_scales[k];
            // Rows are "lines" of the array, counted from 1 like a CSV's data.
            if k < gyros {
                implausible.check(r as u64 + 1, || sidecar.columns[c].clone(), *v);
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
    let recording = recording
        .split_inputs(plan.inputs)
        .map_err(|source| CsvError::Recording {
            path: origin.clone(),
            source,
        })?;
    let rows = recording.len();
    let gyro_columns = recording.gyro_names().to_vec();
    // Gaps as a CSV's are found: against the median spacing, each at the row after it.
    let gaps = crate::checks::find_gaps(
        recording.time_s(),
        raig_core::median_step_s(recording.time_s()),
        |row| row as u64 + 1,
    );
    Ok((
        recording,
        ReadReport {
            rows,
            gaps,
            gyro_columns,
            implausible,
        },
    ))
}
