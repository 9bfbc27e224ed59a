//! Reading a CSV recording frame by frame in bounded memory (`CsvFrames`): the header and
//! column plan of `read_csv`, then one row at a time through the csv crate and the same row
//! parser (the same values and the same errors, with their lines), from a file or a pipe. A
//! row is returned as soon as its line is complete, so a robot can pipe a serial reader in.

use std::io::Read;

use crate::csv_io::{
    ColumnSelection, CsvError, CsvRecords, LISTED_IMPLAUSIBLE, Plan, check_scales, plan_columns,
};
use crate::csv_rows::{RowParser, Rows};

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
}

/// Frames of a CSV recording, one row at a time.
pub struct CsvFrames<R: Read> {
    records: CsvRecords<R>,
    header: Vec<String>,
    plan: Plan,
    origin: String,
    truth_scale: f64,
    row: Rows,
    rates: Vec<f64>,
    previous_s: Option<f64>,
    frames: usize,
    implausible: Vec<(u64, String, f64)>,
    implausible_count: usize,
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
        let mut records = CsvRecords::new(reader, origin, 1);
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
        let mut plan = plan_columns(&header, columns, origin)?;
        plan.set_gyro_scales(gyro_scales, origin)?;
        let n = plan.gyros.len();
        Ok(Self {
            records,
            header,
            plan,
            origin: origin.into(),
            truth_scale: columns.scale,
            row: Rows::default(),
            rates: vec![0.0; n],
            previous_s: None,
            frames: 0,
            implausible: Vec::new(),
            implausible_count: 0,
        })
    }

    /// The selected gyro columns' names, in order.
    pub fn gyro_names(&self) -> Vec<String> {
        self.plan
            .gyros
            .iter()
            .map(|&i| self.header[i].clone())
            .collect()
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
        let Some(line) = self.records.next()? else {
            if self.frames == 0 {
                return Err(CsvError::NoRows {
                    path: self.origin.clone(),
                });
            }
            return Ok(None);
        };
        let parser = RowParser::new(&self.plan, &self.header, &self.origin, self.truth_scale);
        let out = &mut self.row;
        out.time_s.clear();
        out.rates_dps.clear();
        out.truth_rate_dps.clear();
        out.truth_heading_deg.clear();
        out.lines.clear();
        out.implausible.clear();
        out.implausible_count = 0;
        parser.row(
            &self.records.record,
            line,
            self.previous_s,
            &mut self.rates,
            out,
        )?;
        self.implausible_count += out.implausible_count;
        for item in out.implausible.drain(..) {
            if self.implausible.len() < LISTED_IMPLAUSIBLE {
                self.implausible.push(item);
            }
        }
        let time_s = out.time_s[0];
        self.previous_s = Some(time_s);
        self.frames += 1;
        Ok(Some(StreamFrame {
            line,
            time_s,
            rates_dps: &out.rates_dps,
            truth_rate_dps: out.truth_rate_dps.first().copied(),
            truth_heading_deg: out.truth_heading_deg.first().copied(),
        }))
    }

    /// Frames read so far.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Readings beyond any gyro's range so far: the first few (line, column, deg/s) and the
    /// count (as [`crate::ReadReport`]).
    pub fn implausible(&self) -> (&[(u64, String, f64)], usize) {
        (&self.implausible, self.implausible_count)
    }
}
