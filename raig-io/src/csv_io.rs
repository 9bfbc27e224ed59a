//! Reading CSV recordings: `read_csv` (select columns by name or glob, scale to deg/s,
//! validate every field, report gaps and implausible values) and the `CsvError` every CSV
//! reader and writer returns; writing is in `csv_write`.

use std::io::{self, Read};
use std::path::Path;

use raig_core::{Metadata, Recording};

pub use crate::checks::TimeGap;
use crate::checks::{Implausible, find_gaps};

use crate::csv_rows::{
    Assembly, BLOCK_BYTES, Block, BlockReader, RowParser, Rows, parse_blocks, plain,
};

/// What a read found besides the data.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ReadReport {
    /// Data rows read.
    pub rows: usize,
    /// Gaps in time (kept in the data as they are, never filled in).
    pub gaps: Vec<TimeGap>,
    /// The gyro columns chosen, in order.
    pub gyro_columns: Vec<String>,
    /// Readings beyond any gyro's range (kept in the data).
    pub implausible: Implausible,
}

pub use crate::csv_error::CsvError;
pub use crate::csv_plan::{
    ColumnSelection, DEFAULT_TIME_COLUMN, TRUTH_HEADING_COLUMN, TRUTH_PREFIX, TRUTH_RATE_COLUMN,
};
use crate::csv_plan::{Plan, check_scales, plan_columns};
use crate::csv_records::CsvRecords;
pub use crate::csv_records::MAX_LINE_BYTES;
use crate::input::open_input;

/// Read the recording in the CSV file at `path` (plain or gzip-compressed, see
/// [`open_input`]).
pub fn read_csv(
    path: &Path,
    columns: &ColumnSelection,
) -> Result<(Recording, ReadReport), CsvError> {
    let input = open_input(path)?;
    // Unbuffered: the reader asks for whole blocks (`BLOCK_BYTES`).
    read_csv_with(
        input.reader,
        &input.origin,
        columns,
        None,
        input.bytes,
        BLOCK_BYTES,
        true,
    )
}

/// Read a recording from any reader; `origin` names it in errors. Data rows are parsed in
/// parallel blocks (see `csv_rows`); the result is the same for any thread count.
pub fn read_csv_from<R: Read + Send>(
    reader: R,
    origin: &str,
    columns: &ColumnSelection,
) -> Result<(Recording, ReadReport), CsvError> {
    read_csv_with(reader, origin, columns, None, None, BLOCK_BYTES, true)
}

/// [`read_csv`] with each gyro column's own factor into deg/s: `gyro_scales[i]` for the
/// `i`-th selected column (in selection order); `columns.scale` then scales only the truth
/// rate. For arrays of IMUs with different units (`array`).
pub fn read_csv_scaled(
    path: &Path,
    columns: &ColumnSelection,
    gyro_scales: &[f64],
) -> Result<(Recording, ReadReport), CsvError> {
    let input = open_input(path)?;
    read_csv_with(
        input.reader,
        &input.origin,
        columns,
        Some(gyro_scales),
        input.bytes,
        BLOCK_BYTES,
        true,
    )
}

/// [`read_csv_from`] with blocks of `block_bytes`, and with `fast = false` every row through
/// the csv crate (the reference the fast block parser is tested against). `input_bytes`, the
/// input's length when known (a file's), sizes the recording up front from the first block's
/// bytes per line.
pub(crate) fn read_csv_with<R: Read + Send>(
    reader: R,
    origin: &str,
    columns: &ColumnSelection,
    gyro_scales: Option<&[f64]>,
    input_bytes: Option<u64>,
    block_bytes: usize,
    fast: bool,
) -> Result<(Recording, ReadReport), CsvError> {
    check_scales(columns, gyro_scales)?;
    let mut blocks = BlockReader::new(reader, block_bytes);
    let Some(first) = blocks.next_block(origin)? else {
        return Err(CsvError::Empty {
            path: origin.into(),
        });
    };
    let header_line = if fast && plain(&first.bytes) {
        plain_header(&first.bytes)
    } else {
        None
    };
    let Some((header, data_start, data_line)) = header_line else {
        // Quotes, lone `\r`, a header past the first block, or asked for: the csv crate
        // reads the header and every row.
        let rest = io::Cursor::new(first.bytes).chain(blocks.into_rest());
        let mut records = CsvRecords::new(rest, origin, 1);
        if records.next()?.is_none() {
            return Err(CsvError::Empty {
                path: origin.into(),
            });
        }
        let header: Vec<String> = records
            .record
            .iter()
            .map(|f| String::from_utf8_lossy(f).into_owned())
            .collect();
        let (plan, mut assembly) = start(&header, columns, gyro_scales, origin)?;
        let parser = RowParser::new(&plan, &header, origin, columns.scale);
        assembly.append_records(&parser, &mut records)?;
        return finish(assembly, origin, &header, &plan);
    };
    let (plan, mut assembly) = start(&header, columns, gyro_scales, origin)?;
    if let Some(total) = input_bytes {
        // About as many rows as the first block's lines per byte give the input (a little
        // more, for rows shorter than the first block's; the columns still grow if needed).
        let lines = blocks.line.saturating_sub(first.first_line).max(1) as f64;
        let per_byte = lines / first.bytes.len().max(1) as f64;
        assembly
            .recording
            .reserve((total as f64 * per_byte * 1.05) as usize);
    }
    let parser = RowParser::new(&plan, &header, origin, columns.scale);
    // A pipeline: while the workers parse one batch of blocks, this thread appends the rows
    // of the previous batch and reads the next one. Four blocks per thread, so that the
    // thread that reads still finds blocks to parse when it is done.
    let batch_len = 4 * rayon::current_num_threads().max(1);
    let mut batch = Vec::new();
    let mut reading = Batches::default();
    read_batch(&mut blocks, origin, batch_len - 1, &mut batch, &mut reading)?;
    batch.insert(
        0,
        Block {
            bytes: first.bytes[data_start..].to_vec(),
            first_line: data_line,
        },
    );
    // Two sets of row buffers and of block buffers take turns, so that after the first
    // batches no block or row touches fresh memory.
    let (mut parsed, mut pending): (Vec<Rows>, Vec<Rows>) = (Vec::new(), Vec::new());
    let mut next: Vec<Block> = Vec::new();
    loop {
        let can_read = !reading.ended;
        let (appended, read) = rayon::join(
            || parse_blocks(&parser, &batch, &mut parsed),
            || {
                let appended = pending
                    .iter_mut()
                    .try_for_each(|rows| assembly.append(rows, origin));
                let read = if appended.is_ok() && can_read {
                    read_batch(&mut blocks, origin, batch_len, &mut next, &mut reading)
                } else {
                    next.clear();
                    Ok(())
                };
                (appended, read)
            },
        )
        .1;
        appended?;
        if let Err(e) = read {
            // The rows before the unreadable part come first, with their own errors.
            for rows in &mut parsed {
                assembly.append(rows, origin)?;
            }
            return Err(e);
        }
        std::mem::swap(&mut parsed, &mut pending);
        std::mem::swap(&mut batch, &mut next);
        if batch.is_empty() {
            for rows in &mut pending {
                assembly.append(rows, origin)?;
            }
            break;
        }
    }
    if let Some(block) = reading.tail.take() {
        // From the first block the fast parser cannot read exactly, the csv crate reads the
        // rest.
        let line = block.first_line;
        let rest = io::Cursor::new(block.bytes).chain(blocks.into_rest());
        let mut records = CsvRecords::new(rest, origin, line);
        assembly.append_records(&parser, &mut records)?;
    }
    finish(assembly, origin, &header, &plan)
}

/// Where reading blocks stopped: at the end, or at a block for the csv crate (`tail`).
#[derive(Default)]
struct Batches {
    ended: bool,
    tail: Option<Block>,
}

/// Read up to `count` plain blocks into `batch`, in place of (and into the buffers of) the
/// blocks it held; the first block that is not plain ends the reading and is kept as the
/// tail.
fn read_batch<R: Read>(
    blocks: &mut BlockReader<R>,
    origin: &str,
    count: usize,
    batch: &mut Vec<Block>,
    state: &mut Batches,
) -> Result<(), CsvError> {
    // The buffers of the blocks `batch` held before, for the new ones.
    let mut spare: Vec<Vec<u8>> = batch.drain(..).map(|b| b.bytes).collect();
    for _ in 0..count {
        match blocks.next_block_in(origin, spare.pop().unwrap_or_default())? {
            Some(block) if plain(&block.bytes) => batch.push(block),
            Some(block) => {
                state.tail = Some(block);
                state.ended = true;
                return Ok(());
            }
            None => {
                state.ended = true;
                return Ok(());
            }
        }
    }
    Ok(())
}

/// The header of a plain first block: its first non-blank line (a UTF-8 byte-order mark
/// dropped), split and trimmed like the rows; with where the data start and their line.
/// `None` when the block holds no non-blank line.
pub(crate) fn plain_header(block: &[u8]) -> Option<(Vec<String>, usize, u64)> {
    let bom = if block.starts_with(b"\xef\xbb\xbf") {
        3
    } else {
        0
    };
    let mut offset = bom;
    for (line, raw) in (1u64..).zip(block[bom..].split(|b| *b == b'\n')) {
        let next = offset + raw.len() + 1;
        let text = raw.strip_suffix(b"\r").unwrap_or(raw);
        if !text.is_empty() {
            let header = text
                .split(|b| *b == b',')
                .map(|f| String::from_utf8_lossy(f.trim_ascii()).into_owned())
                .collect();
            return Some((header, next.min(block.len()), line + 1));
        }
        offset = next;
    }
    None
}

/// The column plan and an empty recording for `header`.
fn start(
    header: &[String],
    columns: &ColumnSelection,
    gyro_scales: Option<&[f64]>,
    origin: &str,
) -> Result<(Plan, Assembly), CsvError> {
    let mut plan = plan_columns(header, columns, origin)?;
    plan.set_gyro_scales(gyro_scales, origin)?;
    let gyro_names: Vec<String> = plan.gyros.iter().map(|&i| header[i].clone()).collect();
    let metadata = Metadata {
        source: origin.into(),
        scale_to_dps: columns.scale,
        extra: [
            ("time_column".to_string(), header[plan.time].clone()),
            ("gyro_columns".to_string(), gyro_names.join(",")),
        ]
        .into_iter()
        .collect(),
    };
    let recording = Recording::new(gyro_names, metadata).map_err(|source| CsvError::Recording {
        path: origin.into(),
        source,
    })?;
    Ok((plan, Assembly::new(recording)))
}

/// The names of the plan's gyro columns (its inputs left out).
pub(crate) fn recording_gyros(header: &[String], plan: &Plan) -> Vec<String> {
    let gyros = plan.gyros.len() - plan.inputs;
    plan.gyros[..gyros]
        .iter()
        .map(|&i| header[i].clone())
        .collect()
}

/// The names of the plan's input columns.
pub(crate) fn recording_inputs(header: &[String], plan: &Plan) -> Vec<String> {
    let gyros = plan.gyros.len() - plan.inputs;
    plan.gyros[gyros..]
        .iter()
        .map(|&i| header[i].clone())
        .collect()
}

/// The recording and its report (rows, gaps with their lines, implausible readings).
fn finish(
    assembly: Assembly,
    origin: &str,
    header: &[String],
    plan: &Plan,
) -> Result<(Recording, ReadReport), CsvError> {
    if assembly.rows == 0 {
        return Err(CsvError::NoRows {
            path: origin.into(),
        });
    }
    let line_breaks = &assembly.line_breaks;
    let line_of = |row: usize| -> u64 {
        match line_breaks.partition_point(|&(r, _)| r <= row) {
            0 => row as u64 + 2,
            k => {
                let (r, l) = line_breaks[k - 1];
                l + (row - r) as u64
            }
        }
    };
    let mut recording = assembly
        .recording
        .split_inputs(plan.inputs)
        .map_err(|source| CsvError::Recording {
            path: origin.into(),
            source,
        })?;
    if plan.inputs > 0 {
        let extra = &mut recording.metadata_mut().extra;
        extra.insert(
            "gyro_columns".into(),
            recording_gyros(header, plan).join(","),
        );
        extra.insert(
            "input_columns".into(),
            recording_inputs(header, plan).join(","),
        );
    }
    let gaps = gaps_in_halves(recording.time_s(), line_of);
    Ok((
        recording,
        ReadReport {
            rows: assembly.rows,
            gaps,
            gyro_columns: recording_gyros(header, plan),
            implausible: assembly.implausible,
        },
    ))
}

/// The gaps of `time_s` (at least one time) against its median step, as [`find_gaps`] gives
/// them for the whole, each of the two passes (the steps' counts, the gap search) on two
/// halves at once: the other workers are idle once the last block is in. The halves share
/// the middle time, so that every step is in exactly one.
fn gaps_in_halves(time_s: &[f64], line_of: impl Fn(usize) -> u64 + Sync) -> Vec<TimeGap> {
    let mid = time_s.len() / 2;
    let (first, second) = (&time_s[..=mid], &time_s[mid..]);
    let counts = rayon::join(
        || raig_core::StepCounts::of(first),
        || raig_core::StepCounts::of(second),
    );
    let period_s = match counts {
        (Some(a), Some(b)) => a.merge(&b),
        _ => None,
    }
    // More than 64 distinct steps: the selection among all.
    .map_or_else(|| raig_core::median_step_s(time_s), |c| c.median_s());
    let (mut gaps, later) = rayon::join(
        || find_gaps(first, period_s, &line_of),
        || find_gaps(second, period_s, |row| line_of(mid + row)),
    );
    gaps.extend(later);
    gaps
}
