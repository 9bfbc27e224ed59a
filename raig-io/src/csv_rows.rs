//! The data rows of a CSV recording, parsed in parallel blocks of whole lines: one row parser
//! (field checks in a fixed order, so the first error is the same however the input is cut),
//! a block parser for the common case (no quotes, `\n` or `\r\n` line ends) that runs on every
//! core, the csv crate for everything else, and one assembly that appends parsed rows to the
//! recording in file order. The result does not depend on the block size or thread count.

use std::io::{self, Read};

use raig_core::Recording;
use rayon::prelude::*;

use crate::checks::Implausible;
use crate::csv_error::CsvError;
use crate::csv_plan::{Plan, Role};
use crate::csv_records::{CsvRecords, MAX_LINE_BYTES};

/// Bytes of whole lines per block (the last line of a block is completed past it). Small
/// enough that a batch of blocks is still in the cache when the workers parse it (the read
/// copies them in just before): 256 KiB read a 9-million-row file 9% faster on 2 threads
/// than 4 MiB (`cargo xtask bench csv`, best of 10, 0.28 s against 0.31 s).
pub(crate) const BLOCK_BYTES: usize = 256 << 10;

/// What every row of one file is checked against.
pub(crate) struct RowParser<'a> {
    pub(crate) plan: &'a Plan,
    pub(crate) header: &'a [String],
    pub(crate) origin: &'a str,
    pub(crate) scale: f64,
}

/// The trimmed fields of one row, from the block parser or the csv crate.
pub(crate) trait Fields {
    fn len(&self) -> usize;
    fn get(&self, i: usize) -> &[u8];
}

/// A line's fields as trimmed byte ranges of its text (a caller's reused scratch).
struct Split<'a> {
    text: &'a [u8],
    ranges: &'a [(usize, usize)],
}

impl Fields for Split<'_> {
    fn len(&self) -> usize {
        self.ranges.len()
    }
    fn get(&self, i: usize) -> &[u8] {
        let (from, to) = self.ranges[i];
        &self.text[from..to]
    }
}

impl Fields for csv::ByteRecord {
    fn len(&self) -> usize {
        csv::ByteRecord::len(self)
    }
    fn get(&self, i: usize) -> &[u8] {
        &self[i]
    }
}

/// Rows parsed from consecutive lines, up to the first bad one.
#[derive(Debug, Default)]
pub(crate) struct Rows {
    pub(crate) time_s: Vec<f64>,
    pub(crate) rates_dps: Vec<f64>,
    pub(crate) truth_rate_dps: Vec<f64>,
    pub(crate) truth_heading_deg: Vec<f64>,
    /// The file line of each row, where it is not the line after the previous row's (blank
    /// lines, quoted line breaks), with the first row's always: `(row in this block, line)`.
    pub(crate) lines: Vec<(usize, u64)>,
    pub(crate) implausible: Implausible,
    /// The first row's time, when it parsed (also if a later field of that row did not): the
    /// time order across blocks is checked before that row's other fields, as in one pass.
    first_time_s: Option<(f64, u64)>,
    /// The first bad row's error; no row after it was read.
    error: Option<CsvError>,
}

impl Rows {
    /// Empty, keeping the buffers' capacity (for the next block).
    pub(crate) fn clear(&mut self) {
        self.time_s.clear();
        self.rates_dps.clear();
        self.truth_rate_dps.clear();
        self.truth_heading_deg.clear();
        self.lines.clear();
        self.implausible.clear();
        self.first_time_s = None;
        self.error = None;
    }
}

impl<'a> RowParser<'a> {
    /// The parser of rows under `header`, with the column `plan` (which holds each gyro
    /// column's scale) and the truth rate's unit `scale`.
    pub(crate) fn new(plan: &'a Plan, header: &'a [String], origin: &'a str, scale: f64) -> Self {
        Self {
            plan,
            header,
            origin,
            scale,
        }
    }

    /// Parse one row of `fields` (already trimmed) on file line `line` into `out`, after a
    /// row at `previous_s` (`None`: the block's first row, checked when blocks are joined).
    /// Checks, in order: the field count, the time, the time order, each gyro in column
    /// order, the truth rate, the truth heading.
    pub(crate) fn row<F: Fields + ?Sized>(
        &self,
        fields: &F,
        line: u64,
        previous_s: Option<f64>,
        rates: &mut [f64],
        out: &mut Rows,
    ) -> Result<(), CsvError> {
        if fields.len() != self.header.len() {
            return Err(CsvError::Ragged {
                path: self.origin.into(),
                line,
                expected: self.header.len(),
                found: fields.len(),
            });
        }
        let time_s = self.field(fields, self.plan.time, line)?;
        self.order(time_s, line, previous_s, out)?;
        for ((rate, &column), &scale) in rates
            .iter_mut()
            .zip(&self.plan.gyros)
            .zip(&self.plan.gyro_scales)
        {
            *rate = self.field(fields, column, line)? * scale;
        }
        let truth_rate = self
            .plan
            .truth_rate
            .map(|c| self.field(fields, c, line).map(|v| v * self.scale))
            .transpose()?;
        let truth_heading = self
            .plan
            .truth_heading
            .map(|c| self.field(fields, c, line))
            .transpose()?;
        self.push(line, time_s, rates, truth_rate, truth_heading, out);
        Ok(())
    }

    /// The time order check of a row at `time_s` after one at `previous_s` (`None`: the
    /// block's first row, whose time is kept for the check when blocks are joined).
    #[inline(always)]
    fn order(
        &self,
        time_s: f64,
        line: u64,
        previous_s: Option<f64>,
        out: &mut Rows,
    ) -> Result<(), CsvError> {
        match previous_s {
            None => {
                if out.time_s.is_empty() {
                    out.first_time_s = Some((time_s, line));
                }
                Ok(())
            }
            Some(previous_s) if time_s <= previous_s => Err(CsvError::NonIncreasingTime {
                path: self.origin.into(),
                line,
                time_s,
                previous_s,
            }),
            Some(_) => Ok(()),
        }
    }

    /// Append a parsed row (rates scaled) to `out`, noting implausible readings.
    #[inline(always)]
    fn push(
        &self,
        line: u64,
        time_s: f64,
        rates: &[f64],
        truth_rate: Option<f64>,
        truth_heading: Option<f64>,
        out: &mut Rows,
    ) {
        let gyros = self.plan.gyros.len() - self.plan.inputs;
        for (&rate, &column) in rates[..gyros].iter().zip(&self.plan.gyros) {
            out.implausible
                .check(line, || self.header[column].clone(), rate);
        }
        let row = out.time_s.len();
        let expected = match out.lines.last() {
            Some(&(r, l)) => l + (row - r) as u64,
            None => u64::MAX,
        };
        if line != expected {
            out.lines.push((row, line));
        }
        out.time_s.push(time_s);
        if let [rate] = rates {
            // One gyro (the common two-column file): no copy call for one value.
            out.rates_dps.push(*rate);
        } else {
            out.rates_dps.extend_from_slice(rates);
        }
        if let Some(v) = truth_rate {
            out.truth_rate_dps.push(v);
        }
        if let Some(v) = truth_heading {
            out.truth_heading_deg.push(v);
        }
    }

    /// One pass over the line at `block[start..]` for the common row: every column's field in
    /// order, a read one a number fast-float2 takes whole (finite) between optional blanks, commas
    /// between, the line ending in `\n`, `\r\n` or the block's end. Returns the time, the
    /// truth rate and heading (scaled), the rates in `rates` (scaled), and where the next line
    /// starts; `None` for anything else (a blank line, a ragged row, a bad or non-finite field,
    /// other whitespace), which [`RowParser::row`] then reads field by field. What this
    /// accepts, `row` reads to the same values (the block property tests check it).
    #[inline]
    fn scan(
        &self,
        roles: &[Role],
        block: &[u8],
        start: usize,
        rates: &mut [f64],
    ) -> Option<(f64, Option<f64>, Option<f64>, usize)> {
        let blank = |b: u8| b == b' ' || b == b'\t';
        let mut p = start;
        let (mut time_s, mut truth_rate, mut truth_heading) = (0.0, None, None);
        let last = roles.len() - 1;
        for (c, role) in roles.iter().enumerate() {
            if *role == Role::Skip {
                while p < block.len() && block[p] != b',' && block[p] != b'\n' {
                    p += 1;
                }
            } else {
                while p < block.len() && blank(block[p]) {
                    p += 1;
                }
                // A plain decimal is finite and takes at least one byte.
                let (value, used) = match plain_decimal(&block[p..]) {
                    Some(found) => found,
                    None => {
                        let (v, used) = fast_float2::parse_partial::<f64, _>(&block[p..]).ok()?;
                        if used == 0 || !v.is_finite() {
                            return None;
                        }
                        (v, used)
                    }
                };
                p += used;
                while p < block.len() && blank(block[p]) {
                    p += 1;
                }
                match *role {
                    Role::Time => time_s = value,
                    Role::Gyro(k) => rates[k] = value * self.plan.gyro_scales[k],
                    Role::TruthRate => truth_rate = Some(value * self.scale),
                    Role::TruthHeading => truth_heading = Some(value),
                    Role::Skip => {}
                }
            }
            if c < last {
                if block.get(p) != Some(&b',') {
                    return None;
                }
                p += 1;
            }
        }
        let next = match block.get(p..p + 2) {
            _ if p == block.len() => p,
            Some(b"\r\n") => p + 2,
            _ if block[p] == b'\n' => p + 1,
            _ if block[p] == b'\r' && p + 1 == block.len() => p + 1,
            _ => return None,
        };
        Some((time_s, truth_rate, truth_heading, next))
    }

    fn field<F: Fields + ?Sized>(
        &self,
        fields: &F,
        column: usize,
        line: u64,
    ) -> Result<f64, CsvError> {
        let bytes = fields.get(column);
        match parse_f64(bytes) {
            Some(v) if v.is_finite() => Ok(v),
            Some(_) => Err(CsvError::NonFinite {
                path: self.origin.into(),
                line,
                column: column + 1,
                name: self.header[column].clone(),
                field: String::from_utf8_lossy(bytes).into_owned(),
            }),
            None => Err(CsvError::NotNumeric {
                path: self.origin.into(),
                line,
                column: column + 1,
                name: self.header[column].clone(),
                field: String::from_utf8_lossy(bytes).into_owned(),
            }),
        }
    }

    /// Parse a block of whole lines (no quotes, no lone `\r`) whose first line is file line
    /// `first_line`: blank lines are skipped, fields split at commas and trimmed of ASCII
    /// whitespace (what the csv crate does with these options).
    pub(crate) fn block(&self, block: &[u8], first_line: u64, out: &mut Rows) {
        out.clear();
        // About as many rows as the first line's length divides into the block.
        let first_len = memchr::memchr(b'\n', block).map_or(block.len(), |i| i + 1);
        let rows = block.len() / first_len.max(1) + 1;
        out.time_s.reserve(rows);
        out.rates_dps.reserve(rows * self.plan.gyros.len());
        if self.plan.truth_rate.is_some() {
            out.truth_rate_dps.reserve(rows);
        }
        if self.plan.truth_heading.is_some() {
            out.truth_heading_deg.reserve(rows);
        }
        let mut rates = vec![0.0; self.plan.gyros.len()];
        let mut ranges = Vec::with_capacity(self.header.len());
        let mut previous = None;
        let mut start = 0;
        let mut line = first_line;
        while start < block.len() {
            match self.line(block, start, line, previous, &mut rates, &mut ranges, out) {
                Ok(next) => start = next,
                Err(e) => {
                    out.error = Some(e);
                    break;
                }
            }
            line += 1;
            previous = out.time_s.last().copied();
        }
    }

    /// Parse the line at `block[start..]` (plain: no quote, no lone `\r`), file line `line`,
    /// into `out` after a row at `previous_s`; where the next line starts. A blank line adds
    /// no row. The common row in one pass ([`RowParser::scan`]), any other field by field:
    /// split at commas, trimmed of ASCII whitespace (what the csv crate does with these
    /// options) into `ranges`, the caller's scratch.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn line(
        &self,
        block: &[u8],
        start: usize,
        line: u64,
        previous_s: Option<f64>,
        rates: &mut [f64],
        ranges: &mut Vec<(usize, usize)>,
        out: &mut Rows,
    ) -> Result<usize, CsvError> {
        if let Some(roles) = self.plan.roles.as_deref()
            && let Some((time_s, truth_rate, truth_heading, next)) =
                self.scan(roles, block, start, rates)
        {
            self.order(time_s, line, previous_s, out)?;
            self.push(line, time_s, rates, truth_rate, truth_heading, out);
            return Ok(next);
        }
        let end = memchr::memchr(b'\n', &block[start..]).map_or(block.len(), |i| start + i);
        let raw = &block[start..end];
        let text = raw.strip_suffix(b"\r").unwrap_or(raw);
        if !text.is_empty() {
            // A field's range, trimmed of ASCII whitespace.
            let trimmed = |from: usize, to: usize| {
                let field = &text[from..to];
                let lead = field.len() - field.trim_ascii_start().len();
                let trail = field.len() - field.trim_ascii_end().len();
                (from + lead, (to - trail).max(from + lead))
            };
            ranges.clear();
            let mut from = 0;
            for comma in memchr::memchr_iter(b',', text) {
                ranges.push(trimmed(from, comma));
                from = comma + 1;
            }
            ranges.push(trimmed(from, text.len()));
            let fields = Split { text, ranges };
            self.row(&fields, line, previous_s, rates, out)?;
        }
        Ok(end + 1)
    }
}

/// A decimal number as Rust's `str::parse::<f64>` reads it (the definition): a plain decimal
/// by [`plain_decimal`], else by fast-float2 where it accepts the text (several times faster
/// than the standard library, and the same value: property tests check both) and by the
/// standard library where it does not.
fn parse_f64(bytes: &[u8]) -> Option<f64> {
    if let Some((v, used)) = plain_decimal(bytes)
        && used == bytes.len()
    {
        return Some(v);
    }
    match fast_float2::parse::<f64, _>(bytes) {
        Ok(v) => Some(v),
        Err(_) => std::str::from_utf8(bytes).ok()?.parse().ok(),
    }
}

/// Append the decimal digits at `bytes[*p..]` to `m` (`m = 10 m + digit`, wrapping), moving
/// `p` past them; how many there were. Eight bytes at a time where eight remain (the digit
/// test and the conversion of up to eight digits in a few word operations), byte by byte
/// near the end.
#[inline(always)]
fn digit_run(bytes: &[u8], p: &mut usize, m: &mut u64) -> usize {
    const LOW_NIBBLES: u64 = 0x0F0F_0F0F_0F0F_0F0F;
    let start = *p;
    while let Some(word) = bytes.get(*p..*p + 8) {
        let word = u64::from_le_bytes(word.try_into().expect("eight bytes"));
        // Each byte XOR '0': a digit becomes 0-9; a byte is not a digit when that is above 9
        // (its low seven bits plus 0x76 reach 0x80, without a carry into the next byte, or its
        // top bit is set).
        let t = word ^ 0x3030_3030_3030_3030;
        let not_digit =
            (((t & 0x7F7F_7F7F_7F7F_7F7F) + 0x7676_7676_7676_7676) | t) & 0x8080_8080_8080_8080;
        let count = (not_digit.trailing_zeros() / 8) as usize;
        if count == 0 {
            break;
        }
        // The `count` digits (the file's first byte is the word's lowest) moved to the top
        // bytes, so the bytes below act as leading zeros; then pairs, quads and the octet
        // combined (the classic SWAR conversion).
        let mut v = (t & LOW_NIBBLES) << (8 * (8 - count as u32));
        v = (v.wrapping_mul(10 * 256 + 1) >> 8) & 0x00FF_00FF_00FF_00FF;
        v = (v.wrapping_mul(100 * 65536 + 1) >> 16) & 0x0000_FFFF_0000_FFFF;
        v = v.wrapping_mul(10000 * (1 << 32) + 1) >> 32;
        *m = m
            .wrapping_mul(EXACT_POWERS_OF_TEN_U64[count])
            .wrapping_add(v);
        *p += count;
        if count < 8 {
            return *p - start;
        }
    }
    while let Some(d) = bytes.get(*p).map(|b| b.wrapping_sub(b'0'))
        && d < 10
    {
        *m = m.wrapping_mul(10).wrapping_add(u64::from(d));
        *p += 1;
    }
    *p - start
}

/// 10^0 to 10^8 as integers (a digit run's scale).
const EXACT_POWERS_OF_TEN_U64: [u64; 9] = [
    1,
    10,
    100,
    1_000,
    10_000,
    100_000,
    1_000_000,
    10_000_000,
    100_000_000,
];

/// The powers of ten a double holds exactly: 10^0 to 10^22.
const EXACT_POWERS_OF_TEN: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
];

/// The plain decimal at the start of `bytes` (`[-]digits[.digits]`, what loggers write: at
/// most 19 digits, whose integer `m` is at most 2^53, not followed by an exponent), with the
/// bytes it takes; `None` for anything else (the caller asks fast-float2).
///
/// With `f` digits after the point the value is `m / 10^f`, and both operands are exact
/// doubles (`m <= 2^53`, `f <= 19 < 23`), so the one division rounds correctly: the value is
/// the correctly rounded decimal, which `str::parse` and fast-float2 also give (Clinger's
/// fast path). A few instructions per digit, against fast-float2's general algorithm.
#[inline(always)]
fn plain_decimal(bytes: &[u8]) -> Option<(f64, usize)> {
    let negative = bytes.first() == Some(&b'-');
    let mut p = usize::from(negative);
    // Wrapping arithmetic: more than 19 digits are refused below, whatever `m` became.
    let mut m = 0u64;
    let int_digits = digit_run(bytes, &mut p, &mut m);
    let mut frac_digits = 0;
    if bytes.get(p) == Some(&b'.') {
        p += 1;
        frac_digits = digit_run(bytes, &mut p, &mut m);
    }
    let digits = int_digits + frac_digits;
    if digits == 0 || digits > 19 || m > 1 << 53 || matches!(bytes.get(p), Some(b'e' | b'E')) {
        return None;
    }
    let v = m as f64 / EXACT_POWERS_OF_TEN[frac_digits];
    // The sign set without a branch (signs of logged rates are as random as the noise: a
    // branch on them mispredicts about every other reading).
    let v = f64::from_bits(v.to_bits() | (u64::from(negative) << 63));
    Some((v, p))
}

/// A block the fast parser reads exactly like the csv crate: no quote, and every `\r` ends a
/// line together with a `\n` (a block ends at a `\n`, or at the end of the input, where a
/// last `\r` also just ends the line).
pub(crate) fn plain(block: &[u8]) -> bool {
    if memchr::memchr(b'"', block).is_some() {
        return false;
    }
    memchr::memchr_iter(b'\r', block).all(|i| i + 1 == block.len() || block[i + 1] == b'\n')
}

/// Reads whole-line blocks of about [`BLOCK_BYTES`], counting lines.
pub(crate) struct BlockReader<R> {
    inner: R,
    carry: Vec<u8>,
    /// The file line the next block starts on.
    pub(crate) line: u64,
    block_bytes: usize,
    done: bool,
}

/// A block and the line it starts on.
pub(crate) struct Block {
    pub(crate) bytes: Vec<u8>,
    pub(crate) first_line: u64,
}

impl<R: Read> BlockReader<R> {
    pub(crate) fn new(inner: R, block_bytes: usize) -> Self {
        Self {
            inner,
            carry: Vec::new(),
            line: 1,
            block_bytes: block_bytes.max(1),
            done: false,
        }
    }

    /// The next block of whole lines (`None` at the end); a line longer than
    /// [`MAX_LINE_BYTES`] is an error naming it.
    pub(crate) fn next_block(&mut self, origin: &str) -> Result<Option<Block>, CsvError> {
        self.next_block_in(origin, Vec::new())
    }

    /// [`BlockReader::next_block`] into the buffer `buf` (its contents dropped, its capacity
    /// reused: a block already parsed, so that reading touches no fresh memory).
    pub(crate) fn next_block_in(
        &mut self,
        origin: &str,
        mut buf: Vec<u8>,
    ) -> Result<Option<Block>, CsvError> {
        buf.clear();
        buf.extend_from_slice(&self.carry);
        self.carry.clear();
        let mut scanned = 0;
        loop {
            if buf.len() >= self.block_bytes || self.done {
                if let Some(end) = memchr::memrchr(b'\n', &buf[scanned.min(buf.len())..]) {
                    let end = scanned + end + 1;
                    self.carry.extend_from_slice(&buf[end..]);
                    buf.truncate(end);
                    break;
                }
                if self.done {
                    break;
                }
                scanned = buf.len();
                let partial = buf.len() - memchr::memrchr(b'\n', &buf).map_or(0, |i| i + 1);
                if partial as u64 > MAX_LINE_BYTES {
                    return Err(CsvError::LineTooLong {
                        path: origin.into(),
                        line: self.line + memchr::memchr_iter(b'\n', &buf).count() as u64,
                        max: MAX_LINE_BYTES,
                    });
                }
            }
            // Up to a block more, into the buffer's spare capacity (no zero-filling).
            let want = self.block_bytes.max(1 << 16) as u64;
            buf.reserve(want as usize);
            let read = (&mut self.inner)
                .take(want)
                .read_to_end(&mut buf)
                .map_err(|source| CsvError::Io {
                    path: origin.into(),
                    source,
                })?;
            if read == 0 {
                self.done = true;
            }
        }
        if buf.is_empty() {
            return Ok(None);
        }
        let first_line = self.line;
        self.line += memchr::memchr_iter(b'\n', &buf).count() as u64;
        Ok(Some(Block {
            bytes: buf,
            first_line,
        }))
    }

    /// What is left unread: the carried bytes, then the rest of the input.
    pub(crate) fn into_rest(self) -> impl Read {
        io::Cursor::new(self.carry).chain(self.inner)
    }
}

/// Parse `blocks` on every core into `rows` (one per block, in order; their buffers reused).
pub(crate) fn parse_blocks(parser: &RowParser<'_>, blocks: &[Block], rows: &mut Vec<Rows>) {
    rows.resize_with(blocks.len(), Rows::default);
    blocks
        .par_iter()
        .zip(rows.par_iter_mut())
        .for_each(|(b, out)| parser.block(&b.bytes, b.first_line, out));
}

/// The recording being built, row blocks appended in file order.
pub(crate) struct Assembly {
    pub(crate) recording: Recording,
    pub(crate) rows: usize,
    /// `(row, line)` wherever a row's line is not the one after the previous row's.
    pub(crate) line_breaks: Vec<(usize, u64)>,
    pub(crate) implausible: Implausible,
    next_line: u64,
}

impl Assembly {
    pub(crate) fn new(recording: Recording) -> Self {
        Self {
            recording,
            rows: 0,
            line_breaks: Vec::new(),
            implausible: Implausible::default(),
            // The header is line 1: a first row on line 2 needs no entry.
            next_line: 2,
        }
    }

    /// Append a block's rows; its error (or a time order broken at its first row) ends the
    /// read.
    pub(crate) fn append(&mut self, rows: &mut Rows, origin: &str) -> Result<(), CsvError> {
        if let (Some((time_s, line)), Some(&previous_s)) =
            (rows.first_time_s, self.recording.time_s().last())
            && time_s <= previous_s
        {
            return Err(CsvError::NonIncreasingTime {
                path: origin.into(),
                line,
                time_s,
                previous_s,
            });
        }
        // Where a row's line is not the one after the previous row's: the block's later
        // entries are such rows already; its first row's entry is one when the previous
        // block's lines do not lead to it.
        for &(row, line) in &rows.lines {
            if row > 0 || line != self.next_line {
                self.line_breaks.push((self.rows + row, line));
            }
        }
        fn truth(v: &[f64]) -> Option<&[f64]> {
            (!v.is_empty()).then_some(v)
        }
        self.recording
            .extend_frames(
                &rows.time_s,
                &rows.rates_dps,
                truth(&rows.truth_rate_dps),
                truth(&rows.truth_heading_deg),
            )
            .map_err(|source| CsvError::Recording {
                path: origin.into(),
                source,
            })?;
        let appended = rows.time_s.len();
        if appended > 0 {
            let (r, l) = rows.lines.last().copied().unwrap_or((0, self.next_line));
            self.next_line = l + (appended - r) as u64;
        }
        self.rows += appended;
        self.implausible.absorb(&mut rows.implausible);
        match rows.error.take() {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }

    /// Every remaining record of `records` (quoted fields, lone `\r`: what the block parser
    /// leaves to the csv crate), row by row.
    pub(crate) fn append_records<R: Read>(
        &mut self,
        parser: &RowParser<'_>,
        records: &mut CsvRecords<R>,
    ) -> Result<(), CsvError> {
        let mut rates = vec![0.0; parser.plan.gyros.len()];
        let mut out = Rows::default();
        while let Some(line) = records.next()? {
            let previous = out
                .time_s
                .last()
                .or(self.recording.time_s().last())
                .copied();
            if let Err(e) = parser.row(&records.record, line, previous, &mut rates, &mut out) {
                out.error = Some(e);
                break;
            }
            if out.time_s.len() >= ROWS_PER_APPEND {
                self.append(&mut out, parser.origin)?;
                out.clear();
            }
        }
        self.append(&mut out, parser.origin)
    }
}

/// Rows the csv-crate path gathers before appending them.
const ROWS_PER_APPEND: usize = 1 << 14;

#[cfg(test)]
mod tests;
