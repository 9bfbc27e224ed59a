//! Reading a CSV recording frame by frame in bounded memory (`CsvFrames`): the header and
//! column plan of `read_csv`, then one line at a time through the block reader's line parser
//! (the same values and the same errors, with their lines), and from the first quoted field or
//! lone carriage return on through the csv crate, as `read_csv` does; from a file or a pipe. A
//! row is returned as soon as its line is complete, so a robot can pipe a serial reader in.
//! `Prefetched` reads a file's frames a batch ahead on a thread of its own.

use std::io::{self, BufRead, BufReader, Read};

use crate::checks::Implausible;
use crate::csv_error::CsvError;
use crate::csv_io::plain_header;
use crate::csv_plan::{ColumnSelection, Plan, check_scales, plan_columns};
use crate::csv_records::{CsvRecords, MAX_LINE_BYTES};
use crate::csv_rows::{RowParser, Rows, plain};

/// The bytes left once the csv crate takes over: those already read, then the reader.
type Rest<R> = io::Chain<io::Cursor<Vec<u8>>, BufReader<R>>;

/// Where the rows come from: plain lines, or the csv crate from the first line that is not.
enum Source<R: Read> {
    Lines {
        reader: BufReader<R>,
        /// The file line the next line is.
        line: u64,
        buf: Vec<u8>,
    },
    Records(Box<CsvRecords<Rest<R>>>),
    /// Only while switching from lines to records.
    Switching,
}

/// Append the next line of `reader` (up to and with its `\n`) to `buf`; the bytes read (0 at
/// the end). A line longer than [`MAX_LINE_BYTES`] is an error naming it (file line `line`).
fn read_line<R: Read>(
    reader: &mut BufReader<R>,
    buf: &mut Vec<u8>,
    origin: &str,
    line: u64,
) -> Result<usize, CsvError> {
    let read = reader
        .by_ref()
        .take(MAX_LINE_BYTES + 1)
        .read_until(b'\n', buf)
        .map_err(|source| CsvError::Io {
            path: origin.into(),
            source,
        })?;
    if read as u64 > MAX_LINE_BYTES && buf.last() != Some(&b'\n') {
        return Err(CsvError::LineTooLong {
            path: origin.into(),
            line,
            max: MAX_LINE_BYTES,
        });
    }
    Ok(read)
}

/// One frame read from the stream (borrowed until the next read).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StreamFrame<'a> {
    /// File line of the row.
    pub line: u64,
    /// Time, s.
    pub time_s: f64,
    /// One rate per selected gyro column, deg/s.
    pub rates_dps: &'a [f64],
    /// Truth rate, deg/s, where selected.
    pub truth_rate_dps: Option<f64>,
    /// Truth heading, deg, where selected.
    pub truth_heading_deg: Option<f64>,
    /// The declared inputs' values (`ColumnSelection::inputs`), in the order of
    /// [`CsvFrames::input_names`]; empty when none are declared.
    pub inputs: &'a [f64],
}

/// Frames of a CSV recording, one row at a time.
pub struct CsvFrames<R: Read> {
    source: Source<R>,
    header: Vec<String>,
    plan: Plan,
    origin: String,
    truth_scale: f64,
    row: Rows,
    rates: Vec<f64>,
    /// The line parser's scratch for a line's field ranges.
    ranges: Vec<(usize, usize)>,
    previous_s: Option<f64>,
    frames: usize,
    implausible: Implausible,
}

impl<R: Read> CsvFrames<R> {
    /// Read the header of `reader` (named `origin` in errors) and plan `columns`; with
    /// `gyro_scales`, each selected gyro column's own factor into deg/s (as
    /// [`crate::read_csv_scaled`]).
    pub fn new(
        reader: R,
        origin: &str,
        columns: &ColumnSelection,
        gyro_scales: Option<&[f64]>,
    ) -> Result<Self, CsvError> {
        check_scales(columns, gyro_scales)?;
        let mut reader = BufReader::with_capacity(1 << 16, reader);
        // The lines up to the first non-blank one: the header, as the block reader reads it
        // when they are plain, else through the csv crate.
        let mut head = Vec::new();
        let mut line = 1;
        let header = loop {
            let read = read_line(&mut reader, &mut head, origin, line)?;
            let found = plain_header(&head);
            if read == 0 || found.is_some() {
                break found;
            }
            line += 1;
        };
        let (header, source) = match header {
            // The header is the buffer's last line: the data start after it.
            Some((header, _, data_line)) if plain(&head) => {
                let source = Source::Lines {
                    reader,
                    line: data_line,
                    buf: Vec::new(),
                };
                (header, source)
            }
            _ => {
                let rest = io::Cursor::new(head).chain(reader);
                let mut records = CsvRecords::new(rest, origin, 1);
                if records.next()?.is_none() {
                    return Err(CsvError::Empty {
                        path: origin.into(),
                    });
                }
                let mut header: Vec<String> = records
                    .record
                    .iter()
                    .map(|f| String::from_utf8_lossy(f).into_owned())
                    .collect();
                if let Some(first) = header.first_mut()
                    && let Some(rest) = first.strip_prefix('\u{feff}')
                {
                    *first = rest.to_string();
                }
                (header, Source::Records(Box::new(records)))
            }
        };
        let mut plan = plan_columns(&header, columns, origin)?;
        plan.set_gyro_scales(gyro_scales, origin)?;
        let n = plan.gyros.len();
        Ok(Self {
            source,
            header,
            plan,
            origin: origin.into(),
            truth_scale: columns.scale,
            row: Rows::default(),
            rates: vec![0.0; n],
            ranges: Vec::new(),
            previous_s: None,
            frames: 0,
            implausible: Implausible::default(),
        })
    }

    /// The selected gyro columns' names, in order (the inputs left out).
    pub fn gyro_names(&self) -> Vec<String> {
        crate::csv_io::recording_gyros(&self.header, &self.plan)
    }

    /// The declared input columns' names, in order.
    pub fn input_names(&self) -> Vec<String> {
        crate::csv_io::recording_inputs(&self.header, &self.plan)
    }

    /// Whether a truth rate / truth heading column is selected.
    pub fn has_truth(&self) -> (bool, bool) {
        (
            self.plan.truth_rate.is_some(),
            self.plan.truth_heading.is_some(),
        )
    }

    /// The next frame, `None` at the end of the input; a bad row is an error naming its line
    /// and column, as [`crate::read_csv`] gives it.
    pub fn next_frame(&mut self) -> Result<Option<StreamFrame<'_>>, CsvError> {
        let parser = RowParser::new(&self.plan, &self.header, &self.origin, self.truth_scale);
        let out = &mut self.row;
        let line = loop {
            out.clear();
            match &mut self.source {
                Source::Lines { reader, line, buf } => {
                    buf.clear();
                    if read_line(reader, buf, &self.origin, *line)? == 0 {
                        break None;
                    }
                    let this_line = *line;
                    if !plain(buf) {
                        // A quote or a lone `\r`: the csv crate reads from this line on.
                        let Source::Lines { reader, buf, .. } =
                            std::mem::replace(&mut self.source, Source::Switching)
                        else {
                            unreachable!("matched above")
                        };
                        let rest = io::Cursor::new(buf).chain(reader);
                        self.source = Source::Records(Box::new(CsvRecords::new(
                            rest,
                            &self.origin,
                            this_line,
                        )));
                        continue;
                    }
                    *line += 1;
                    parser.line(
                        buf,
                        0,
                        this_line,
                        self.previous_s,
                        &mut self.rates,
                        &mut self.ranges,
                        out,
                    )?;
                    if !out.time_s.is_empty() {
                        break Some(this_line);
                    }
                }
                Source::Records(records) => {
                    let Some(line) = records.next()? else {
                        break None;
                    };
                    parser.row(&records.record, line, self.previous_s, &mut self.rates, out)?;
                    break Some(line);
                }
                Source::Switching => unreachable!("the source is set again before use"),
            }
        };
        let Some(line) = line else {
            if self.frames == 0 {
                return Err(CsvError::NoRows {
                    path: self.origin.clone(),
                });
            }
            return Ok(None);
        };
        self.implausible.absorb(&mut out.implausible);
        let time_s = out.time_s[0];
        self.previous_s = Some(time_s);
        self.frames += 1;
        // The row holds the gyros, then the inputs (parsed and checked alike).
        let (rates_dps, inputs) = out
            .rates_dps
            .split_at(self.plan.gyros.len() - self.plan.inputs);
        Ok(Some(StreamFrame {
            line,
            time_s,
            rates_dps,
            truth_rate_dps: out.truth_rate_dps.first().copied(),
            truth_heading_deg: out.truth_heading_deg.first().copied(),
            inputs,
        }))
    }

    /// Frames read so far.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Readings beyond any gyro's range so far (as [`crate::ReadReport`]).
    pub fn implausible(&self) -> &Implausible {
        &self.implausible
    }
}

/// Frames per batch of a [`Prefetched`] source.
const PREFETCH_FRAMES: usize = 4096;

/// Batches a [`Prefetched`] source reads ahead (the rest of the memory it holds).
const PREFETCH_BATCHES: usize = 2;

/// Frames read ahead by [`Prefetched`], column by column.
#[derive(Default)]
struct FrameBatch {
    lines: Vec<u64>,
    time_s: Vec<f64>,
    rates_dps: Vec<f64>,
    truth_rate_dps: Vec<Option<f64>>,
    truth_heading_deg: Vec<Option<f64>>,
    inputs: Vec<f64>,
    /// How the source ended after these frames, if it did: `Ok` at its end, or its error.
    end: Option<Result<(), CsvError>>,
}

/// A [`CsvFrames`] read on its own thread, a batch of frames ahead of the caller, so that
/// parsing and filtering overlap: the same frames and the same error at the same place as
/// the stream gives them (and after its end or error, nothing more), in memory bounded by a
/// few batches. For files, where the next frame is already there; a pipe from a live sensor
/// should be read directly, since a batch waits for its last frame.
pub struct Prefetched {
    batches: std::sync::mpsc::Receiver<FrameBatch>,
    spent: std::sync::mpsc::Sender<FrameBatch>,
    current: FrameBatch,
    next: usize,
    gyro_names: Vec<String>,
    input_names: Vec<String>,
    origin: String,
}

impl Prefetched {
    /// Read `source` ahead on a new thread.
    pub fn new<R: Read + Send + 'static>(mut source: CsvFrames<R>) -> Self {
        let gyro_names = source.gyro_names();
        let input_names = source.input_names();
        let origin = source.origin.clone();
        let (send, batches) = std::sync::mpsc::sync_channel(PREFETCH_BATCHES);
        let (spent, recycled) = std::sync::mpsc::channel::<FrameBatch>();
        std::thread::spawn(move || {
            loop {
                let mut batch = recycled.try_recv().unwrap_or_default();
                batch.lines.clear();
                batch.time_s.clear();
                batch.rates_dps.clear();
                batch.truth_rate_dps.clear();
                batch.truth_heading_deg.clear();
                batch.inputs.clear();
                while batch.end.is_none() && batch.time_s.len() < PREFETCH_FRAMES {
                    match source.next_frame() {
                        Ok(Some(frame)) => {
                            batch.lines.push(frame.line);
                            batch.time_s.push(frame.time_s);
                            batch.rates_dps.extend_from_slice(frame.rates_dps);
                            batch.truth_rate_dps.push(frame.truth_rate_dps);
                            batch.truth_heading_deg.push(frame.truth_heading_deg);
                            batch.inputs.extend_from_slice(frame.inputs);
                        }
                        Ok(None) => batch.end = Some(Ok(())),
                        Err(e) => batch.end = Some(Err(e)),
                    }
                }
                let ended = batch.end.is_some();
                // A caller that stopped reading ends the thread too.
                if send.send(batch).is_err() || ended {
                    return;
                }
            }
        });
        Self {
            batches,
            spent,
            current: FrameBatch::default(),
            next: 0,
            gyro_names,
            input_names,
            origin,
        }
    }

    /// The selected gyro columns' names, in order.
    pub fn gyro_names(&self) -> &[String] {
        &self.gyro_names
    }

    /// The declared input columns' names, in order.
    pub fn input_names(&self) -> &[String] {
        &self.input_names
    }

    /// The next frame, `None` at the end of the input (see [`CsvFrames::next_frame`]).
    pub fn next_frame(&mut self) -> Result<Option<StreamFrame<'_>>, CsvError> {
        if self.next == self.current.time_s.len() {
            if let Some(end) = self.current.end.take() {
                // The end stays the end (an error is given once, then nothing more).
                self.current.end = Some(Ok(()));
                return end.map(|()| None);
            }
            let batch = self.batches.recv().map_err(|_| CsvError::Io {
                path: self.origin.clone(),
                source: io::Error::other("the reading thread stopped"),
            })?;
            let spent = std::mem::replace(&mut self.current, batch);
            // The reading thread may have ended: then the batch is simply dropped.
            let _ = self.spent.send(spent);
            self.next = 0;
            return self.next_frame();
        }
        let k = self.next;
        self.next += 1;
        let (n, m) = (self.gyro_names.len(), self.input_names.len());
        Ok(Some(StreamFrame {
            line: self.current.lines[k],
            time_s: self.current.time_s[k],
            rates_dps: &self.current.rates_dps[k * n..(k + 1) * n],
            truth_rate_dps: self.current.truth_rate_dps[k],
            truth_heading_deg: self.current.truth_heading_deg[k],
            inputs: &self.current.inputs[k * m..(k + 1) * m],
        }))
    }
}
