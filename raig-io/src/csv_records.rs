//! Records through the csv crate for what the block parser leaves to it (quoted fields, lone
//! carriage returns), each with the file line it starts on, and the longest line a recording
//! may have.

use std::collections::VecDeque;
use std::io::{self, Read};

use crate::csv_error::CsvError;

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
