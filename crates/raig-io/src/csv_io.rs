//! Reading CSV recordings: `read_csv` (select columns by name or glob, scale to deg/s,
//! validate every field, report gaps and implausible values) and the `CsvError` every CSV
//! reader and writer returns; writing is in `csv_write`.

use std::collections::VecDeque;
use std::fs::File;
use std::io::{self, Read};
use std::path::Path;

use raig_core::{Metadata, Recording};

use crate::csv_rows::{
    Assembly, BLOCK_BYTES, Block, BlockReader, RowParser, Rows, parse_blocks, plain,
};

/// Name of the time column written by raig and looked for by default.
pub const DEFAULT_TIME_COLUMN: &str = "t_s";
/// Name of the truth-rate column raig writes.
pub const TRUTH_RATE_COLUMN: &str = "truth_rate_dps";
/// Name of the truth-heading column raig writes.
pub const TRUTH_HEADING_COLUMN: &str = "truth_heading_deg";
/// Columns whose name starts with this hold a truth, never a gyro: the default gyro set
/// leaves them out.
pub const TRUTH_PREFIX: &str = "truth_";

/// A time step larger than this many nominal periods is reported as a gap.
pub const GAP_FACTOR: f64 = 1.5;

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
}

impl Default for ColumnSelection {
    fn default() -> Self {
        Self {
            time: DEFAULT_TIME_COLUMN.into(),
            gyros: Vec::new(),
            scale: 1.0,
            truth_rate: None,
            truth_heading: None,
        }
    }
}

/// A jump in time larger than [`GAP_FACTOR`] nominal periods.
#[derive(Clone, Debug, PartialEq)]
pub struct TimeGap {
    /// File line of the first row after the gap (the header is line 1).
    pub line: u64,
    /// Time of the row before the gap, s.
    pub from_s: f64,
    /// Time of the row after it, s.
    pub to_s: f64,
    /// The nominal period (median spacing), s.
    pub nominal_period_s: f64,
}

impl std::fmt::Display for TimeGap {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "line {}: time jumps from {} s to {} s ({:.1} nominal periods of {} s)",
            self.line,
            self.from_s,
            self.to_s,
            (self.to_s - self.from_s) / self.nominal_period_s,
            self.nominal_period_s
        )
    }
}

/// What a read found besides the data.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ReadReport {
    /// Data rows read.
    pub rows: usize,
    /// Gaps in time (kept in the data as they are, never filled in).
    pub gaps: Vec<TimeGap>,
    /// The gyro columns chosen, in order.
    pub gyro_columns: Vec<String>,
    /// Readings beyond any gyro's range ([`PLAUSIBLE_RATE_DPS`] after scaling): the first
    /// [`LISTED_IMPLAUSIBLE`] as (line, column name, value in deg/s); kept in the data.
    pub implausible: Vec<(u64, String, f64)>,
    /// How many readings were beyond the range in all.
    pub implausible_count: usize,
}

/// No gyro measures beyond this rate, deg/s: a reading past it is a unit or scale mistake, and
/// the reader warns with its line (raig-core's constant, also the filters' bound).
pub use raig_core::PLAUSIBLE_RATE_DPS;

/// Implausible readings listed in a [`ReadReport`].
pub const LISTED_IMPLAUSIBLE: usize = 5;

pub use crate::csv_error::CsvError;

/// Read the recording in the CSV file at `path`.
pub fn read_csv(
    path: &Path,
    columns: &ColumnSelection,
) -> Result<(Recording, ReadReport), CsvError> {
    let (file, origin) = open(path)?;
    let bytes = file.metadata().ok().map(|m| m.len());
    // Unbuffered: the reader asks for whole blocks (`BLOCK_BYTES`).
    read_csv_with(file, &origin, columns, None, bytes, BLOCK_BYTES, true)
}

/// The file at `path` and its name for errors.
fn open(path: &Path) -> Result<(File, String), CsvError> {
    let origin = path.display().to_string();
    let file = File::open(path).map_err(|source| CsvError::Io {
        path: origin.clone(),
        source,
    })?;
    Ok((file, origin))
}

/// Where each recording field comes from in a row.
pub(crate) struct Plan {
    pub(crate) time: usize,
    pub(crate) gyros: Vec<usize>,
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
            if scales.len() != self.gyros.len() {
                return Err(CsvError::ScaleCount {
                    path: origin.into(),
                    scales: scales.len(),
                    columns: self.gyros.len(),
                });
            }
            self.gyro_scales = scales.to_vec();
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
    let reserved = |i: usize| i == time || Some(i) == truth_rate || Some(i) == truth_heading;

    let mut gyros = Vec::new();
    if columns.gyros.is_empty() {
        // Every other column but those named as truth (`truth_q_w`, `truth_rate_x_dps`, ...).
        gyros.extend(
            (0..header.len()).filter(|&i| !reserved(i) && !header[i].starts_with(TRUTH_PREFIX)),
        );
    } else {
        let mut taken = vec![false; header.len()];
        for pattern in &columns.gyros {
            let glob = glob::Pattern::new(pattern).map_err(|e| CsvError::BadPattern {
                pattern: pattern.clone(),
                message: e.to_string(),
            })?;
            let before = gyros.len();
            let mut reserved_match = None;
            for (i, name) in header.iter().enumerate() {
                if !glob.matches(name) {
                    continue;
                }
                if reserved(i) {
                    reserved_match.get_or_insert(name.clone());
                } else if !taken[i] {
                    taken[i] = true;
                    gyros.push(i);
                }
            }
            if gyros.len() == before {
                return Err(match reserved_match {
                    Some(name) => CsvError::ReservedMatch {
                        path: origin.into(),
                        pattern: pattern.clone(),
                        name,
                    },
                    None => CsvError::NoMatch {
                        path: origin.into(),
                        pattern: pattern.clone(),
                        header: header_list(),
                    },
                });
            }
        }
    }
    if gyros.is_empty() {
        return Err(CsvError::NoGyros {
            path: origin.into(),
            header: header_list(),
        });
    }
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
        gyro_scales: vec![columns.scale; gyros.len()],
        gyros,
        truth_rate,
        truth_heading,
        roles,
    })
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
    let (file, origin) = open(path)?;
    let bytes = file.metadata().ok().map(|m| m.len());
    read_csv_with(
        file,
        &origin,
        columns,
        Some(gyro_scales),
        bytes,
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
    let recording = assembly.recording;
    let gaps = gaps_in_halves(recording.time_s(), line_of);
    Ok((
        recording,
        ReadReport {
            rows: assembly.rows,
            gaps,
            gyro_columns: plan.gyros.iter().map(|&i| header[i].clone()).collect(),
            implausible: assembly.implausible,
            implausible_count: assembly.implausible_count,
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

/// Records through the csv crate, each with the file line it starts on (counted by a
/// [`LineTracker`], since the parser's own line numbers are off after blank lines and CRLF).
pub(crate) struct CsvRecords<R> {
    reader: csv::Reader<LineTracker<R>>,
    /// The last record read.
    pub(crate) record: csv::ByteRecord,
    origin: String,
}

impl<R: Read> CsvRecords<R> {
    /// Records of `inner`, whose first byte is on file line `first_line`.
    pub(crate) fn new(inner: R, origin: &str, first_line: u64) -> Self {
        let reader = csv::ReaderBuilder::new()
            .has_headers(false)
            .flexible(true)
            .trim(csv::Trim::All)
            .from_reader(LineTracker::new(inner, first_line));
        Self {
            reader,
            record: csv::ByteRecord::new(),
            origin: origin.into(),
        }
    }

    /// Read the next record into `record`; its line, or `None` at the end.
    pub(crate) fn next(&mut self) -> Result<Option<u64>, CsvError> {
        let origin = &self.origin;
        let malformed = |e: csv::Error| {
            let line = e.position().map_or(0, |p| p.line());
            match e.into_kind() {
                csv::ErrorKind::Io(source) => match source
                    .get_ref()
                    .and_then(|e| e.downcast_ref::<LineTooLongMarker>())
                {
                    Some(marker) => CsvError::LineTooLong {
                        path: origin.clone(),
                        line: marker.0,
                        max: MAX_LINE_BYTES,
                    },
                    None => CsvError::Io {
                        path: origin.clone(),
                        source,
                    },
                },
                other => CsvError::Malformed {
                    path: origin.clone(),
                    line,
                    message: format!("{other:?}"),
                },
            }
        };
        if !self
            .reader
            .read_byte_record(&mut self.record)
            .map_err(malformed)?
        {
            return Ok(None);
        }
        let byte = self.record.position().map_or(0, |p| p.byte());
        Ok(Some(self.reader.get_mut().line_at(byte)))
    }
}

/// Counts lines as the bytes pass to the CSV parser (whose own line numbers are off after
/// blank lines and CRLF endings): remembers where each non-blank line starts, for the lines
/// read ahead but not yet parsed (bounded by the parser's buffer).
/// The longest line a CSV recording may have: 64 MB (a million columns of 60 characters).
pub const MAX_LINE_BYTES: u64 = 64_000_000;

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

struct LineTracker<R> {
    inner: R,
    offset: u64,
    line_start_offset: u64,
    line: u64,
    at_line_start: bool,
    starts: VecDeque<(u64, u64)>,
}

impl<R> LineTracker<R> {
    fn new(inner: R, first_line: u64) -> Self {
        Self {
            inner,
            offset: 0,
            line_start_offset: 0,
            line: first_line,
            at_line_start: true,
            starts: VecDeque::new(),
        }
    }

    /// The line of the first non-blank line starting at or after byte `byte`.
    fn line_at(&mut self, byte: u64) -> u64 {
        while let Some(&(start, _)) = self.starts.front() {
            if start >= byte {
                break;
            }
            self.starts.pop_front();
        }
        self.starts.front().map_or(self.line, |&(_, line)| line)
    }
}

impl<R: Read> Read for LineTracker<R> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let read = self.inner.read(buf)?;
        for (i, &b) in buf[..read].iter().enumerate() {
            if b == b'\n' {
                self.line += 1;
                self.at_line_start = true;
                self.line_start_offset = self.offset + i as u64 + 1;
            } else if self.at_line_start && b != b'\r' {
                self.starts.push_back((self.offset + i as u64, self.line));
                self.at_line_start = false;
            }
        }
        self.offset += read as u64;
        if self.offset - self.line_start_offset > MAX_LINE_BYTES {
            return Err(io::Error::new(
                io::ErrorKind::InvalidData,
                LineTooLongMarker(self.line),
            ));
        }
        Ok(read)
    }
}

/// The reason a [`LineTracker`] stopped reading (turned into [`CsvError::LineTooLong`]).
#[derive(Debug)]
struct LineTooLongMarker(u64);

impl std::fmt::Display for LineTooLongMarker {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "line {} is longer than {MAX_LINE_BYTES} bytes", self.0)
    }
}

impl std::error::Error for LineTooLongMarker {}

fn find_gaps(
    time_s: &[f64],
    nominal_period_s: Option<f64>,
    line_of: impl Fn(usize) -> u64,
) -> Vec<TimeGap> {
    let Some(nominal_period_s) = nominal_period_s else {
        return Vec::new();
    };
    let limit = GAP_FACTOR * nominal_period_s;
    let mut gaps = Vec::new();
    // Chunks of steps tested at once without a branch (it vectorises; a gap is rare), each
    // chunk with a gap then step by step.
    const CHUNK: usize = 64;
    let steps = time_s.len().saturating_sub(1);
    for from in (0..steps).step_by(CHUNK) {
        let to = (from + CHUNK).min(steps);
        let (before, after) = (&time_s[from..to], &time_s[from + 1..to + 1]);
        let any = before
            .iter()
            .zip(after)
            .fold(false, |any, (a, b)| any | (b - a > limit));
        if !any {
            continue;
        }
        for k in from..to {
            let (a, b) = (time_s[k], time_s[k + 1]);
            if b - a > limit {
                gaps.push(TimeGap {
                    line: line_of(k + 1),
                    from_s: a,
                    to_s: b,
                    nominal_period_s,
                });
            }
        }
    }
    gaps
}
