//! Recordings of a gyro array: one contiguous frame-major buffer of rates (deg/s), the times,
//! optional ground truth and provenance. A `Frame` is a borrowed view of one timestep.

use std::collections::BTreeMap;
use std::ops::Range;

use serde::{Deserialize, Serialize};

use crate::error::RecordingError;

/// Where a recording came from and what was done to it on the way in.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Metadata {
    /// Free-form provenance: the file, the simulator preset and seed, the licence...
    pub source: String,
    /// Factor that turned the stored readings into deg/s (1 when they were deg/s already).
    pub scale_to_dps: f64,
    /// Anything else worth carrying along (key -> value), kept sorted for stable output.
    pub extra: BTreeMap<String, String>,
}

/// One logged timestep, borrowed from a [`Recording`]: no allocation per frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame<'a> {
    /// Time of the frame, s.
    pub time_s: f64,
    /// One angular rate per gyro, deg/s.
    pub rates_dps: &'a [f64],
    /// Ground-truth angular rate, deg/s, where the recording has it.
    pub truth_rate_dps: Option<f64>,
    /// Ground-truth heading, deg, where the recording has it.
    pub truth_heading_deg: Option<f64>,
    /// The recording's declared inputs at this frame (commanded velocity, a motors-on flag,
    /// a wheel-odometry rate: signals other than gyros and truth), in the order of
    /// [`Recording::input_names`]; empty when it declares none. The filters hand them to
    /// their models in the step's [`crate::StepContext`].
    pub inputs: &'a [f64],
}

impl<'a> Frame<'a> {
    /// The context of this frame's step, `dt_s` after the previous frame.
    pub fn context(&self, dt_s: f64) -> crate::StepContext<'a> {
        crate::StepContext::new(self.time_s, dt_s).with_inputs(self.inputs)
    }
}

/// No gyro measures beyond this rate, deg/s (about 280 revolutions per second): a reading past
/// it is a unit or scale mistake or a fault of that gyro at that frame. The readers warn with
/// its line; the filters exclude it as they exclude a saturated reading, and no grid is sized
/// to cover it.
pub const PLAUSIBLE_RATE_DPS: f64 = 1e5;

/// A recording of `n` gyros over time.
///
/// Storage is one frame-major `Vec<f64>` (frame `k`'s rates at `k*n .. (k+1)*n`) plus one
/// `Vec<f64>` of times and, optionally, one each of truth rate and heading: 72 gyros for 10 h at
/// 100 Hz is 2.1 GB, with no per-frame heap allocation. Invariants, upheld by every
/// constructor: at least one gyro; times finite and strictly increasing; every rate finite;
/// truth present for all frames or none.
#[derive(Clone, Debug, PartialEq)]
pub struct Recording {
    gyro_names: Vec<String>,
    time_s: Vec<f64>,
    rates_dps: Vec<f64>,
    truth_rate_dps: Option<Vec<f64>>,
    truth_heading_deg: Option<Vec<f64>>,
    input_names: Vec<String>,
    inputs: Vec<f64>,
    metadata: Metadata,
}

/// Check one frame as a [`Recording`] would accept it: `expected_gyros` rates, all finite, a
/// finite time after `previous_s`. `gyro_name(i)` names gyro `i` in the error. Used by
/// [`Recording::push_frame`] and by streaming callers that never build a recording.
pub fn check_frame(
    frame: usize,
    time_s: f64,
    previous_s: Option<f64>,
    rates_dps: &[f64],
    expected_gyros: usize,
    gyro_name: impl Fn(usize) -> String,
) -> Result<(), RecordingError> {
    if rates_dps.len() != expected_gyros {
        return Err(RecordingError::GyroCount {
            frame,
            expected: expected_gyros,
            found: rates_dps.len(),
        });
    }
    if !time_s.is_finite() {
        return Err(RecordingError::NonFinite {
            frame,
            what: "time".into(),
            value: time_s,
        });
    }
    if let Some(previous_s) = previous_s
        && time_s <= previous_s
    {
        return Err(RecordingError::NonIncreasingTime {
            frame,
            time_s,
            previous_s,
        });
    }
    if let Some(gyro) = rates_dps.iter().position(|r| !r.is_finite()) {
        return Err(RecordingError::NonFinite {
            frame,
            what: format!("the rate of gyro `{}`", gyro_name(gyro)),
            value: rates_dps[gyro],
        });
    }
    Ok(())
}

/// Distinct steps [`StepCounts`] counts (and [`median_step_s`] before it falls back to
/// selecting among all).
const FEW_STEPS: usize = 64;

/// Slots of [`StepCounts`]'s table of distinct steps: a power of two, twice
/// [`FEW_STEPS`] (open addressing stays short at half load).
const STEP_SLOTS: usize = 2 * FEW_STEPS;

/// The median of the steps `time_s[k + 1] - time_s[k]` (of an even count, the upper one),
/// ordered by `f64::total_cmp`; `None` for fewer than two times. One pass and no copy when the
/// steps take at most 64 distinct values (as a logger's decimal time stamps do: the rounding
/// leaves a few dozen), counted by [`StepCounts`], else a selection among a copy of them; the
/// same value either way (a property test checks it against the selection).
pub fn median_step_s(time_s: &[f64]) -> Option<f64> {
    if time_s.len() < 2 {
        return None;
    }
    if let Some(median) = StepCounts::of(time_s).and_then(|c| c.median_s()) {
        return Some(median);
    }
    let rank = (time_s.len() - 1) / 2;
    let mut all: Vec<f64> = time_s.windows(2).map(|w| w[1] - w[0]).collect();
    Some(*all.select_nth_unstable_by(rank, f64::total_cmp).1)
}

/// The steps `time_s[k + 1] - time_s[k]` of a stretch of times, counted per distinct value
/// (by its bits), while there are at most 64 distinct ones: the part of [`median_step_s`]
/// that stretches can do apart. Two stretches that share their boundary time
/// (`time_s[..=k]` and `time_s[k..]`) merge into the counts of the whole.
#[derive(Clone, Debug)]
pub struct StepCounts {
    /// Open addressing with linear probing: (bits, count), a count of 0 marking a free slot.
    table: [(u64, usize); STEP_SLOTS],
    distinct: usize,
    steps: usize,
}

impl StepCounts {
    /// The counts of `time_s`'s steps; `None` when they take more than 64 distinct values.
    pub fn of(time_s: &[f64]) -> Option<Self> {
        let mut counts = Self {
            table: [(0, 0); STEP_SLOTS],
            distinct: 0,
            steps: 0,
        };
        let (mut last_bits, mut last_slot) = (None, 0);
        for w in time_s.windows(2) {
            let bits = (w[1] - w[0]).to_bits();
            if last_bits == Some(bits) {
                counts.table[last_slot].1 += 1;
                counts.steps += 1;
                continue;
            }
            last_slot = counts.add(bits, 1)?;
            last_bits = Some(bits);
        }
        Some(counts)
    }

    /// Count `count` more steps of `bits`; the slot, or `None` past 64 distinct values.
    fn add(&mut self, bits: u64, count: usize) -> Option<usize> {
        // Fibonacci hashing: the top bits of the product spread nearby doubles.
        let mut slot = (bits.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 57) as usize % STEP_SLOTS;
        loop {
            let (key, n) = self.table[slot];
            if n == 0 || key == bits {
                break;
            }
            slot = (slot + 1) % STEP_SLOTS;
        }
        if self.table[slot].1 == 0 {
            if self.distinct == FEW_STEPS {
                return None;
            }
            self.distinct += 1;
            self.table[slot].0 = bits;
        }
        self.table[slot].1 += count;
        self.steps += count;
        Some(slot)
    }

    /// The counts of both stretches together; `None` past 64 distinct values.
    pub fn merge(mut self, other: &StepCounts) -> Option<Self> {
        for &(bits, count) in &other.table {
            if count > 0 {
                self.add(bits, count)?;
            }
        }
        Some(self)
    }

    /// How many steps were counted.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// The median step (of an even count, the upper one), s; `None` when none was counted.
    pub fn median_s(&self) -> Option<f64> {
        let rank = self.steps / 2;
        let mut counted: Vec<(f64, usize)> = self
            .table
            .iter()
            .filter(|(_, count)| *count > 0)
            .map(|&(bits, count)| (f64::from_bits(bits), count))
            .collect();
        counted.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut seen = 0;
        for (value, count) in counted {
            seen += count;
            if seen > rank {
                return Some(value);
            }
        }
        None
    }
}

/// A recording taken apart (see [`Recording::into_columns`]).
#[derive(Clone, Debug, PartialEq)]
pub struct RecordingColumns {
    /// Gyro names.
    pub gyro_names: Vec<String>,
    /// Times, s.
    pub time_s: Vec<f64>,
    /// Frame-major rates, deg/s (`len() * n_gyros` values).
    pub rates_dps: Vec<f64>,
    /// Truth rate per frame, deg/s.
    pub truth_rate_dps: Option<Vec<f64>>,
    /// Truth heading per frame, deg.
    pub truth_heading_deg: Option<Vec<f64>>,
    /// Names of the declared inputs.
    pub input_names: Vec<String>,
    /// Frame-major inputs (`len() * input_names.len()` values).
    pub inputs: Vec<f64>,
    /// Provenance.
    pub metadata: Metadata,
}

impl Recording {
    /// An empty recording of the named gyros.
    pub fn new(gyro_names: Vec<String>, metadata: Metadata) -> Result<Self, RecordingError> {
        if gyro_names.is_empty() {
            return Err(RecordingError::NoGyros);
        }
        Ok(Self {
            gyro_names,
            time_s: Vec::new(),
            rates_dps: Vec::new(),
            truth_rate_dps: None,
            truth_heading_deg: None,
            input_names: Vec::new(),
            inputs: Vec::new(),
            metadata,
        })
    }

    /// Attach the declared inputs to every frame: `values` frame-major, one per name per
    /// frame, each finite. Inputs are attached last: frames cannot be appended afterwards
    /// (they would have none). Replaces any inputs attached before.
    pub fn set_inputs(
        &mut self,
        names: Vec<String>,
        values: Vec<f64>,
    ) -> Result<(), RecordingError> {
        let expected = self.len() * names.len();
        if values.len() != expected {
            return Err(RecordingError::OutOfRange {
                what: "inputs",
                detail: format!(
                    "{} values for {} frames of {} inputs (expected {expected})",
                    values.len(),
                    self.len(),
                    names.len()
                ),
            });
        }
        if let Some(k) = values.iter().position(|v| !v.is_finite()) {
            return Err(RecordingError::NonFinite {
                frame: k / names.len(),
                what: format!("input `{}`", names[k % names.len()]),
                value: values[k],
            });
        }
        self.input_names = names;
        self.inputs = values;
        Ok(())
    }

    /// The same recording with its last `count` gyro columns made its inputs (a reader that
    /// parsed and checked them as it does gyros), the rates compacted in place. At least one
    /// gyro stays; no inputs may be attached already.
    pub fn split_inputs(mut self, count: usize) -> Result<Self, RecordingError> {
        if count == 0 {
            return Ok(self);
        }
        let n = self.n_gyros();
        if count >= n || !self.input_names.is_empty() {
            return Err(RecordingError::OutOfRange {
                what: "inputs",
                detail: format!("{count} of {n} columns as inputs"),
            });
        }
        let gyros = n - count;
        let frames = self.len();
        let mut inputs = Vec::with_capacity(frames * count);
        for k in 0..frames {
            inputs.extend_from_slice(&self.rates_dps[k * n + gyros..(k + 1) * n]);
            self.rates_dps.copy_within(k * n..k * n + gyros, k * gyros);
        }
        self.rates_dps.truncate(frames * gyros);
        self.input_names = self.gyro_names.split_off(gyros);
        self.inputs = inputs;
        Ok(self)
    }

    /// Names of the declared inputs (empty: none).
    pub fn input_names(&self) -> &[String] {
        &self.input_names
    }

    /// Every frame's inputs, frame-major (`input_names().len()` per frame).
    pub fn inputs(&self) -> &[f64] {
        &self.inputs
    }

    /// No frame can be appended once inputs are attached.
    fn appendable(&self) -> Result<(), RecordingError> {
        if self.input_names.is_empty() {
            Ok(())
        } else {
            Err(RecordingError::OutOfRange {
                what: "frames",
                detail: "frames cannot be appended once inputs are attached (attach them last)"
                    .into(),
            })
        }
    }

    /// The inputs of the frames in `range`.
    fn inputs_in(&self, range: Range<usize>) -> Vec<f64> {
        let m = self.input_names.len();
        self.inputs[range.start * m..range.end * m].to_vec()
    }

    /// An empty recording with room for `frames` frames.
    pub fn with_capacity(
        gyro_names: Vec<String>,
        metadata: Metadata,
        frames: usize,
    ) -> Result<Self, RecordingError> {
        let mut recording = Self::new(gyro_names, metadata)?;
        recording.time_s.reserve(frames);
        recording.rates_dps.reserve(frames * recording.n_gyros());
        Ok(recording)
    }

    /// Make room for `frames` more frames where the memory allows (the truth columns too,
    /// where the recording has them), as a reader that knows about how many will come does:
    /// the columns then grow without reallocating. Only a hint: a room that cannot be had is
    /// not taken, and the columns grow as frames come.
    pub fn reserve(&mut self, frames: usize) {
        let n = self.n_gyros();
        // Best effort by design: a failed reservation changes nothing.
        let _ = self.time_s.try_reserve(frames);
        let _ = self.rates_dps.try_reserve(frames.saturating_mul(n));
        for column in [&mut self.truth_rate_dps, &mut self.truth_heading_deg]
            .into_iter()
            .flatten()
        {
            let _ = column.try_reserve(frames);
        }
    }

    /// Append one frame. Checks every invariant of the type.
    pub fn push_frame(
        &mut self,
        time_s: f64,
        rates_dps: &[f64],
        truth_rate_dps: Option<f64>,
        truth_heading_deg: Option<f64>,
    ) -> Result<(), RecordingError> {
        self.appendable()?;
        let frame = self.time_s.len();
        let names = &self.gyro_names;
        check_frame(
            frame,
            time_s,
            self.time_s.last().copied(),
            rates_dps,
            names.len(),
            |g| names[g].clone(),
        )?;
        let non_finite =
            |what: String, value: f64| RecordingError::NonFinite { frame, what, value };
        for (value, what) in [
            (truth_rate_dps, "truth rate"),
            (truth_heading_deg, "truth heading"),
        ] {
            if let Some(v) = value
                && !v.is_finite()
            {
                return Err(non_finite(what.into(), v));
            }
        }
        Self::push_truth(
            &mut self.truth_rate_dps,
            truth_rate_dps,
            frame,
            "truth rate",
        )?;
        Self::push_truth(
            &mut self.truth_heading_deg,
            truth_heading_deg,
            frame,
            "truth heading",
        )?;
        self.time_s.push(time_s);
        self.rates_dps.extend_from_slice(rates_dps);
        Ok(())
    }

    /// Append consecutive frames at once: `time_s[k]` with the rates
    /// `rates_dps[k * n_gyros..(k + 1) * n_gyros]` and, when given, the truth columns' `k`-th
    /// values. The same checks and errors as [`Recording::push_frame`] frame by frame (a
    /// column too short is a frame without it, values left over are a frame with them); on an
    /// error the frames before the bad one are appended.
    pub fn extend_frames(
        &mut self,
        time_s: &[f64],
        rates_dps: &[f64],
        truth_rate_dps: Option<&[f64]>,
        truth_heading_deg: Option<&[f64]>,
    ) -> Result<(), RecordingError> {
        self.appendable()?;
        let n = self.n_gyros();
        let frames = time_s.len();
        let fits = |v: Option<&[f64]>, have: bool| match v {
            Some(v) => {
                v.len() == frames && (have || self.is_empty()) && v.iter().all(|x| x.is_finite())
            }
            None => !have || frames == 0,
        };
        let mut previous = self.time_s.last().copied();
        let in_order = time_s.iter().all(|&t| {
            let ok = t.is_finite() && previous.is_none_or(|p| t > p);
            previous = Some(t);
            ok
        });
        if rates_dps.len() == frames * n
            && in_order
            && rates_dps.iter().all(|r| r.is_finite())
            && fits(truth_rate_dps, self.truth_rate_dps.is_some())
            && fits(truth_heading_deg, self.truth_heading_deg.is_some())
        {
            // The common case, checked in a few passes: the columns extended at once.
            self.time_s.extend_from_slice(time_s);
            self.rates_dps.extend_from_slice(rates_dps);
            for (column, values) in [
                (&mut self.truth_rate_dps, truth_rate_dps),
                (&mut self.truth_heading_deg, truth_heading_deg),
            ] {
                if let Some(values) = values.filter(|v| !v.is_empty()) {
                    column
                        .get_or_insert_with(Vec::new)
                        .extend_from_slice(values);
                }
            }
            return Ok(());
        }
        // Something is wrong: frame by frame, for the first error as pushes give it.
        for (k, &t) in time_s.iter().enumerate() {
            let from = (k * n).min(rates_dps.len());
            let rates = &rates_dps[from..((k + 1) * n).min(rates_dps.len())];
            self.push_frame(
                t,
                rates,
                truth_rate_dps.and_then(|v| v.get(k).copied()),
                truth_heading_deg.and_then(|v| v.get(k).copied()),
            )?;
        }
        if rates_dps.len() > frames * n {
            return Err(RecordingError::GyroCount {
                frame: self.len(),
                expected: n,
                found: rates_dps.len() - frames * n,
            });
        }
        for (values, what) in [
            (truth_rate_dps, "truth rate"),
            (truth_heading_deg, "truth heading"),
        ] {
            if values.is_some_and(|v| v.len() > frames) {
                return Err(RecordingError::TruthPresence {
                    frame: self.len(),
                    what,
                    presence: "present",
                });
            }
        }
        Ok(())
    }

    fn push_truth(
        column: &mut Option<Vec<f64>>,
        value: Option<f64>,
        frame: usize,
        what: &'static str,
    ) -> Result<(), RecordingError> {
        match (column.as_mut(), value) {
            (Some(values), Some(v)) => values.push(v),
            (None, None) => {}
            (None, Some(v)) if frame == 0 => *column = Some(vec![v]),
            (None, Some(_)) => {
                return Err(RecordingError::TruthPresence {
                    frame,
                    what,
                    presence: "present",
                });
            }
            (Some(_), None) => {
                return Err(RecordingError::TruthPresence {
                    frame,
                    what,
                    presence: "missing",
                });
            }
        }
        Ok(())
    }

    /// Take the recording apart into its buffers, without copying them (for handing them to
    /// other owners, such as numpy arrays).
    pub fn into_columns(self) -> RecordingColumns {
        RecordingColumns {
            gyro_names: self.gyro_names,
            time_s: self.time_s,
            rates_dps: self.rates_dps,
            truth_rate_dps: self.truth_rate_dps,
            truth_heading_deg: self.truth_heading_deg,
            input_names: self.input_names,
            inputs: self.inputs,
            metadata: self.metadata,
        }
    }

    /// Number of gyros.
    pub fn n_gyros(&self) -> usize {
        self.gyro_names.len()
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.time_s.len()
    }

    /// Whether there are no frames.
    pub fn is_empty(&self) -> bool {
        self.time_s.is_empty()
    }

    /// Gyro names, in column order.
    pub fn gyro_names(&self) -> &[String] {
        &self.gyro_names
    }

    /// Provenance.
    pub fn metadata(&self) -> &Metadata {
        &self.metadata
    }

    /// Provenance, for amending.
    pub fn metadata_mut(&mut self) -> &mut Metadata {
        &mut self.metadata
    }

    /// Frame times, s.
    pub fn time_s(&self) -> &[f64] {
        &self.time_s
    }

    /// All rates, frame-major (`n_gyros` per frame), deg/s.
    pub fn rates_dps(&self) -> &[f64] {
        &self.rates_dps
    }

    /// Ground-truth rates, deg/s, if recorded.
    pub fn truth_rate_dps(&self) -> Option<&[f64]> {
        self.truth_rate_dps.as_deref()
    }

    /// Ground-truth headings, deg, if recorded.
    pub fn truth_heading_deg(&self) -> Option<&[f64]> {
        self.truth_heading_deg.as_deref()
    }

    /// Frame `index` (panics when out of range, like slice indexing).
    pub fn frame(&self, index: usize) -> Frame<'_> {
        let n = self.n_gyros();
        Frame {
            time_s: self.time_s[index],
            rates_dps: &self.rates_dps[index * n..(index + 1) * n],
            truth_rate_dps: self.truth_rate_dps.as_ref().map(|v| v[index]),
            truth_heading_deg: self.truth_heading_deg.as_ref().map(|v| v[index]),
            inputs: {
                let m = self.input_names.len();
                &self.inputs[index * m..(index + 1) * m]
            },
        }
    }

    /// All frames in order.
    pub fn frames(&self) -> impl ExactSizeIterator<Item = Frame<'_>> + '_ {
        (0..self.len()).map(|k| self.frame(k))
    }

    /// The frames in `range`, in order.
    pub fn frames_in(
        &self,
        range: Range<usize>,
    ) -> Result<impl ExactSizeIterator<Item = Frame<'_>> + '_, RecordingError> {
        if range.start > range.end || range.end > self.len() {
            return Err(RecordingError::OutOfRange {
                what: "frame range",
                detail: format!("{range:?} in a recording of {} frames", self.len()),
            });
        }
        Ok(range.map(|k| self.frame(k)))
    }

    /// The rates of gyro `gyro` over time (a strided view, no copy).
    pub fn gyro_rates_dps(&self, gyro: usize) -> impl ExactSizeIterator<Item = f64> + '_ {
        let n = self.n_gyros();
        self.rates_dps.iter().skip(gyro).step_by(n).copied()
    }

    /// Duration from the first to the last frame, s (0 for fewer than two frames).
    pub fn duration_s(&self) -> f64 {
        match (self.time_s.first(), self.time_s.last()) {
            (Some(first), Some(last)) => last - first,
            _ => 0.0,
        }
    }

    /// The nominal sample period: the median spacing of the times, s. `None` for fewer than
    /// two frames. The median is robust to the odd gap; gaps are reported by the readers.
    pub fn sample_period_s(&self) -> Option<f64> {
        median_step_s(&self.time_s)
    }

    /// The largest absolute plausible reading of any gyro, deg/s (`None` for an empty
    /// recording, or one with only readings beyond [`PLAUSIBLE_RATE_DPS`]): readings beyond
    /// the bound are faults, and neither size a grid nor hide the clipping level.
    pub fn max_abs_rate_dps(&self) -> Option<f64> {
        self.rate_extremes_dps().0
    }

    /// The level the readings are clipped at, deg/s, when that is obvious: the largest absolute
    /// reading is held by one gyro for at least two consecutive frames and reached at least
    /// three times in all (a free-running noisy sensor repeats its extreme value with vanishing
    /// probability; a saturated one sits on it). `None` otherwise.
    pub fn clipping_level_dps(&self) -> Option<f64> {
        self.rate_extremes_dps().1
    }

    /// [`Recording::max_abs_rate_dps`] and [`Recording::clipping_level_dps`] in one pass over
    /// the readings, deg/s.
    pub fn rate_extremes_dps(&self) -> (Option<f64>, Option<f64>) {
        // Two passes without a branch per reading (they vectorise): the largest finite
        // |reading|, then how often it occurs and whether one gyro held it on consecutive
        // frames (the few readings at it are looked at one by one).
        let n = self.n_gyros();
        let (mut top_lanes, tail) =
            crate::lanes::fold::<4>(&self.rates_dps, f64::NEG_INFINITY, |top, r| {
                let a = r.abs();
                if a > top && a <= PLAUSIBLE_RATE_DPS {
                    a
                } else {
                    top
                }
            });
        for r in tail {
            let a = r.abs();
            if a > top_lanes[0] && a <= PLAUSIBLE_RATE_DPS {
                top_lanes[0] = a;
            }
        }
        let top = top_lanes.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        if top == f64::NEG_INFINITY {
            return (None, None);
        }
        let mut count = 0usize;
        let mut plateau = false;
        if top > 0.0 {
            for (block, chunk) in self.rates_dps.chunks(64).enumerate() {
                let at_top = chunk
                    .iter()
                    .fold(0usize, |c, r| c + usize::from(r.abs() == top));
                if at_top == 0 {
                    continue;
                }
                count += at_top;
                for (k, r) in chunk.iter().enumerate() {
                    let index = block * 64 + k;
                    plateau |=
                        r.abs() == top && index >= n && self.rates_dps[index - n].abs() == top;
                }
            }
        }
        (Some(top), (plateau && count >= 3).then_some(top))
    }

    /// The nominal sample rate, Hz (the inverse of [`Recording::sample_period_s`]).
    pub fn sample_rate_hz(&self) -> Option<f64> {
        self.sample_period_s().map(|dt| 1.0 / dt)
    }

    /// The first index whose time is at least `time_s` from the start (`len()` if none).
    pub fn index_after(&self, elapsed_s: f64) -> usize {
        let Some(&t0) = self.time_s.first() else {
            return 0;
        };
        self.time_s.partition_point(|&t| t - t0 < elapsed_s)
    }

    /// A new recording with only the gyros at `indices`, in that order.
    pub fn select_gyros(&self, indices: &[usize]) -> Result<Recording, RecordingError> {
        if let Some(&bad) = indices.iter().find(|&&i| i >= self.n_gyros()) {
            return Err(RecordingError::OutOfRange {
                what: "gyro index",
                detail: format!("{bad} in a recording of {} gyros", self.n_gyros()),
            });
        }
        let names = indices
            .iter()
            .map(|&i| self.gyro_names[i].clone())
            .collect();
        let mut out = Recording::with_capacity(names, self.metadata.clone(), self.len())?;
        let n = self.n_gyros();
        for frame in self.rates_dps.chunks_exact(n) {
            out.rates_dps.extend(indices.iter().map(|&i| frame[i]));
        }
        out.time_s.clone_from(&self.time_s);
        out.truth_rate_dps.clone_from(&self.truth_rate_dps);
        out.truth_heading_deg.clone_from(&self.truth_heading_deg);
        out.input_names.clone_from(&self.input_names);
        out.inputs.clone_from(&self.inputs);
        Ok(out)
    }

    /// A new recording of the frames in `range` and the gyros at `gyros`, in that order (one
    /// copy of just that part).
    pub fn subset(
        &self,
        range: Range<usize>,
        gyros: &[usize],
    ) -> Result<Recording, RecordingError> {
        if range.start > range.end || range.end > self.len() {
            return Err(RecordingError::OutOfRange {
                what: "frame range",
                detail: format!("{range:?} in a recording of {} frames", self.len()),
            });
        }
        if let Some(&bad) = gyros.iter().find(|&&i| i >= self.n_gyros()) {
            return Err(RecordingError::OutOfRange {
                what: "gyro index",
                detail: format!("{bad} in a recording of {} gyros", self.n_gyros()),
            });
        }
        let names = gyros.iter().map(|&i| self.gyro_names[i].clone()).collect();
        let mut out = Recording::with_capacity(names, self.metadata.clone(), range.len())?;
        let n = self.n_gyros();
        for frame in self.rates_dps[range.start * n..range.end * n].chunks_exact(n) {
            out.rates_dps.extend(gyros.iter().map(|&i| frame[i]));
        }
        out.time_s = self.time_s[range.clone()].to_vec();
        out.truth_rate_dps = self
            .truth_rate_dps
            .as_ref()
            .map(|v| v[range.clone()].to_vec());
        out.truth_heading_deg = self
            .truth_heading_deg
            .as_ref()
            .map(|v| v[range.clone()].to_vec());
        out.input_names.clone_from(&self.input_names);
        out.inputs = self.inputs_in(range);
        Ok(out)
    }

    /// A new recording of the frames in `range`.
    pub fn slice(&self, range: Range<usize>) -> Result<Recording, RecordingError> {
        if range.start > range.end || range.end > self.len() {
            return Err(RecordingError::OutOfRange {
                what: "frame range",
                detail: format!("{range:?} in a recording of {} frames", self.len()),
            });
        }
        let n = self.n_gyros();
        Ok(Recording {
            gyro_names: self.gyro_names.clone(),
            time_s: self.time_s[range.clone()].to_vec(),
            rates_dps: self.rates_dps[range.start * n..range.end * n].to_vec(),
            truth_rate_dps: self
                .truth_rate_dps
                .as_ref()
                .map(|v| v[range.clone()].to_vec()),
            truth_heading_deg: self
                .truth_heading_deg
                .as_ref()
                .map(|v| v[range.clone()].to_vec()),
            input_names: self.input_names.clone(),
            inputs: self.inputs_in(range),
            metadata: self.metadata.clone(),
        })
    }
}

#[cfg(test)]
mod tests;
