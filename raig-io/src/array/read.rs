//! Reading a body axis from an array's recording: the read plan (which columns, rotated how),
//! the whole file at once or streamed frame by frame.

use raig_core::attitude::{Axis, Rotation};
use raig_core::{Metadata, Recording};
use rayon::prelude::*;

use super::force::mean_body_force;
use super::{ArrayDescription, ArrayError, BodyAxisPlan};
use crate::csv_io::{ColumnSelection, CsvError};
use crate::csv_stream::{CsvFrames, Prefetched, StreamFrame};

/// The body-axis recordings of `plan` from the frames of `raw`, whose column `columns[s].0`
/// times `columns[s].1` is the plan's read slot `s` (identity and 1 for a reader that read
/// the plan's columns scaled; exact either way). The axes are combined on rayon's threads,
/// each axis by itself, so the result is the same for any thread count.
pub(super) fn combine_axes(
    plan: ReadPlan,
    raw: &Recording,
    columns: &[(usize, f64)],
    input: &str,
) -> Result<Vec<Recording>, ArrayError> {
    let origin_array = plan.origin_array.clone();
    let inputs = plan.inputs_of(raw);
    let axes = plan.into_axes();
    let n_raw = raw.n_gyros();
    let one_axis = |read: AxisRead| -> Result<Recording, ArrayError> {
        let AxisRead {
            axis,
            slots: per_imu,
            truth,
            names,
        } = read;
        let recording_error = |source| ArrayError::Recording {
            path: input.to_string(),
            source,
        };
        let mut metadata: Metadata = raw.metadata().clone();
        metadata.extra.insert("array".into(), origin_array.clone());
        metadata
            .extra
            .insert("body_axis".into(), axis.name().to_string());
        let mut recording =
            Recording::with_capacity(names, metadata, raw.len()).map_err(recording_error)?;
        let truth = truth.map(|s| columns[s]);
        let mut rates = vec![0.0; per_imu.len()];
        let heading = (axis == Axis::Z).then(|| raw.truth_heading_deg()).flatten();
        for (k, frame) in raw.rates_dps().chunks_exact(n_raw).enumerate() {
            for (rate, terms) in rates.iter_mut().zip(&per_imu) {
                *rate = combine(terms, |s| frame[columns[s].0] * columns[s].1);
            }
            recording
                .push_frame(
                    raw.time_s()[k],
                    &rates,
                    truth.map(|(c, scale)| frame[c] * scale),
                    heading.map(|h| h[k]),
                )
                .map_err(recording_error)?;
        }
        if !inputs.0.is_empty() {
            recording
                .set_inputs(inputs.0.clone(), inputs.1.clone())
                .map_err(recording_error)?;
        }
        Ok(recording)
    };
    let out: Vec<Result<Recording, ArrayError>> = axes.into_par_iter().map(one_axis).collect();
    out.into_iter().collect()
}

/// One IMU's body-axis reading: `coef * value` for one term (exact for +-1), the sum in
/// sensor-axis order for more.
fn combine(terms: &[(usize, f64)], value: impl Fn(usize) -> f64) -> f64 {
    match terms {
        [(slot, coef)] => coef * value(*slot),
        _ => terms.iter().map(|&(slot, coef)| coef * value(slot)).sum(),
    }
}

/// The columns a read of body axes needs and how each axis is made of them.
pub(super) struct ReadPlan {
    pub(super) plans: Vec<BodyAxisPlan>,
    /// (column, scale, the key that names it), in read order.
    pub(super) needed: Vec<(String, f64, String)>,
    pub(super) selection: ColumnSelection,
    pub(super) scales: Vec<f64>,
    /// Per axis, per contributing IMU: (slot in `needed`, coefficient).
    pub(super) axis_slots: Vec<Vec<Vec<(usize, f64)>>>,
    /// Per axis, the slot of its truth rate.
    pub(super) truth_slots: Vec<Option<usize>>,
    /// Per axis, its gyros' (IMUs') names.
    pub(super) names: Vec<Vec<String>>,
    pub(super) origin_array: String,
}

impl ReadPlan {
    /// The inputs of `raw` the array declares (names matching its `inputs` patterns, in
    /// `raw`'s order) and their values, frame-major.
    fn inputs_of(&self, raw: &Recording) -> (Vec<String>, Vec<f64>) {
        let patterns: Vec<glob::Pattern> = self
            .selection
            .inputs
            .iter()
            .filter_map(|p| glob::Pattern::new(p).ok())
            .collect();
        let names = raw.input_names();
        let keep: Vec<usize> = (0..names.len())
            .filter(|&i| patterns.iter().any(|p| p.matches(&names[i])))
            .collect();
        if keep.is_empty() {
            return (Vec::new(), Vec::new());
        }
        let m = names.len();
        let values = raw
            .inputs()
            .chunks_exact(m)
            .flat_map(|row| keep.iter().map(move |&i| row[i]))
            .collect();
        (keep.iter().map(|&i| names[i].clone()).collect(), values)
    }
}

/// One body axis of a [`ReadPlan`]: what its readings are made of.
struct AxisRead {
    axis: Axis,
    /// Per contributing IMU: (slot in the read columns, coefficient).
    slots: Vec<Vec<(usize, f64)>>,
    /// The slot of its truth rate.
    truth: Option<usize>,
    /// Its gyros' (IMUs') names.
    names: Vec<String>,
}

impl ReadPlan {
    /// Read `columns` ((column, scale, the key that names it)) as well: their slots, a column
    /// the plan reads already (same name) keeping its slot.
    pub(super) fn want_all(&mut self, columns: Vec<(String, f64, String)>) -> Vec<usize> {
        columns
            .into_iter()
            .map(|(column, scale, key)| {
                match self.needed.iter().position(|(c, _, _)| *c == column) {
                    Some(slot) => slot,
                    None => {
                        self.selection.gyros.push(glob::Pattern::escape(&column));
                        self.scales.push(scale);
                        self.needed.push((column, scale, key));
                        self.needed.len() - 1
                    }
                }
            })
            .collect()
    }

    /// The plan's axes, each with its slots, truth and names.
    fn into_axes(self) -> Vec<AxisRead> {
        self.plans
            .iter()
            .zip(self.axis_slots)
            .zip(self.truth_slots)
            .zip(self.names)
            .map(|(((p, slots), truth), names)| AxisRead {
                axis: p.axis,
                slots,
                truth,
                names,
            })
            .collect()
    }

    /// A reader's error, with a missing column named by the array key that names it.
    pub(super) fn csv_error(&self, e: CsvError, input: &str) -> ArrayError {
        named_column_error(e, &self.needed, &self.origin_array, input)
    }
}

/// The index among `raw`'s columns of each of the columns `needed` ((column, scale, the array
/// key that names it)), by name; a missing one is named by its key.
pub(super) fn column_indices(
    raw: &Recording,
    needed: &[(String, f64, String)],
    origin_array: &str,
) -> Result<Vec<usize>, ArrayError> {
    needed
        .iter()
        .map(|(column, _, key)| {
            raw.gyro_names()
                .iter()
                .position(|g| g == column)
                .ok_or_else(|| ArrayError::UnknownColumn {
                    array: origin_array.into(),
                    key: key.clone(),
                    column: column.clone(),
                    input: raw.metadata().source.clone(),
                    header: raw.gyro_names().join(", "),
                })
        })
        .collect()
}

/// A reader's error for a read of the columns `needed` ((column, scale, the array key that
/// names it)): a missing column is named by its key.
pub(super) fn named_column_error(
    e: CsvError,
    needed: &[(String, f64, String)],
    origin_array: &str,
    input: &str,
) -> ArrayError {
    match e {
        CsvError::NoMatch {
            pattern,
            header,
            role,
            ..
        } => match needed
            .iter()
            .find(|(c, _, _)| glob::Pattern::escape(c) == pattern)
        {
            Some((column, _, key)) => ArrayError::UnknownColumn {
                array: origin_array.into(),
                key: key.clone(),
                column: column.clone(),
                input: input.into(),
                header,
            },
            None => ArrayError::Csv(CsvError::NoMatch {
                path: input.into(),
                role,
                pattern,
                header,
            }),
        },
        other => ArrayError::Csv(other),
    }
}

/// Body axes of an array, frame by frame from a CSV stream ([`CsvFrames`]): each frame's IMU
/// readings rotated as [`ArrayDescription::read_body_axes`] rotates them, bit for bit.
pub struct BodyAxisFrames<R: std::io::Read> {
    frames: Frames<R>,
    axes: Vec<AxisStream>,
    /// The last frame's line, time and truth heading.
    current: (u64, f64, Option<f64>),
    /// The array's declared inputs: their names, and the last frame's values.
    input_names: Vec<String>,
    inputs: Vec<f64>,
    /// The accelerometers, when streamed with them.
    force: Option<ForceStream>,
}

/// The accelerometers of a [`BodyAxisFrames`]: each IMU's mounting and read slots (x, y, z
/// in turn), and the last frame's mean specific force in the body frame.
struct ForceStream {
    imus: Vec<String>,
    mountings: Vec<Rotation>,
    slots: Vec<usize>,
    mean_mps2: [f64; 3],
}

/// The CSV frames of a [`BodyAxisFrames`]: read on demand, or ahead on their own thread.
enum Frames<R: std::io::Read> {
    Direct(Box<CsvFrames<R>>),
    Ahead(Box<Prefetched>),
}

/// One axis of a [`BodyAxisFrames`].
struct AxisStream {
    axis: Axis,
    slots: Vec<Vec<(usize, f64)>>,
    truth: Option<usize>,
    names: Vec<String>,
    rates: Vec<f64>,
    truth_rate: Option<f64>,
}

impl ArrayDescription {
    /// Stream body axis `axis` of the CSV text `reader` yields (named `input` in errors).
    pub fn stream_body_axis<R: std::io::Read>(
        &self,
        reader: R,
        input: &str,
        axis: Axis,
        origin_array: &str,
    ) -> Result<BodyAxisFrames<R>, ArrayError> {
        self.stream_body_axes(reader, input, &[axis], origin_array)
    }

    /// Stream body axes `axes` of the CSV text `reader` yields, every axis from one read.
    pub fn stream_body_axes<R: std::io::Read>(
        &self,
        reader: R,
        input: &str,
        axes: &[Axis],
        origin_array: &str,
    ) -> Result<BodyAxisFrames<R>, ArrayError> {
        self.stream_axes(reader, input, axes, origin_array, false)
    }

    /// Stream body axes `axes` and the accelerometers' specific force (what
    /// [`ArrayDescription::read_specific_force`] reads of the same frames) from one read: an
    /// error when no enabled IMU declares an accelerometer, or naming the key of a column the
    /// stream lacks.
    pub fn stream_body_axes_with_force<R: std::io::Read>(
        &self,
        reader: R,
        input: &str,
        axes: &[Axis],
        origin_array: &str,
    ) -> Result<BodyAxisFrames<R>, ArrayError> {
        self.stream_axes(reader, input, axes, origin_array, true)
    }

    fn stream_axes<R: std::io::Read>(
        &self,
        reader: R,
        input: &str,
        axes: &[Axis],
        origin_array: &str,
        with_force: bool,
    ) -> Result<BodyAxisFrames<R>, ArrayError> {
        let mut plan = self.read_plan(axes, origin_array)?;
        let force = if with_force {
            let (imus, columns) = self.accel_plan(origin_array)?;
            let slots = plan.want_all(columns);
            Some(ForceStream {
                imus: imus.iter().map(|i| i.name.clone()).collect(),
                mountings: imus.iter().map(|i| i.mounting).collect(),
                slots,
                mean_mps2: [f64::NAN; 3],
            })
        } else {
            None
        };
        let frames = CsvFrames::new(reader, input, &plan.selection, Some(&plan.scales))
            .map_err(|e| plan.csv_error(e, input))?;
        let input_names = frames.input_names();
        let axes = plan
            .into_axes()
            .into_iter()
            .map(|a| AxisStream {
                axis: a.axis,
                rates: vec![0.0; a.slots.len()],
                slots: a.slots,
                truth: a.truth,
                names: a.names,
                truth_rate: None,
            })
            .collect();
        Ok(BodyAxisFrames {
            frames: Frames::Direct(Box::new(frames)),
            axes,
            current: (0, 0.0, None),
            inputs: vec![0.0; input_names.len()],
            input_names,
            force,
        })
    }
}

impl<R: std::io::Read> BodyAxisFrames<R> {
    /// The first axis's gyros (the contributing IMUs' names).
    pub fn gyro_names(&self) -> &[String] {
        &self.axes[0].names
    }

    /// The array's declared inputs (every axis's frames carry them).
    pub fn input_names(&self) -> &[String] {
        &self.input_names
    }

    /// The IMUs whose accelerometers are streamed (`None`: streamed without them).
    pub fn force_imus(&self) -> Option<&[String]> {
        self.force.as_ref().map(|f| f.imus.as_slice())
    }

    /// The specific force of the frame [`BodyAxisFrames::advance`] read last, in the body
    /// frame, m/s^2: its accelerometers' mean (`None`: streamed without them).
    pub fn specific_force_mps2(&self) -> Option<[f64; 3]> {
        self.force.as_ref().map(|f| f.mean_mps2)
    }

    /// The streamed axes, in order.
    pub fn axes(&self) -> Vec<Axis> {
        self.axes.iter().map(|a| a.axis).collect()
    }

    /// Axis `index`'s gyros.
    pub fn axis_gyro_names(&self, index: usize) -> &[String] {
        &self.axes[index].names
    }

    /// Read the next frame into every axis; `false` at the end.
    pub fn advance(&mut self) -> Result<bool, CsvError> {
        let frame = match &mut self.frames {
            Frames::Direct(frames) => frames.next_frame()?,
            Frames::Ahead(frames) => frames.next_frame()?,
        };
        let Some(frame) = frame else {
            return Ok(false);
        };
        for axis in &mut self.axes {
            for (rate, terms) in axis.rates.iter_mut().zip(&axis.slots) {
                *rate = combine(terms, |s| frame.rates_dps[s]);
            }
            axis.truth_rate = axis.truth.map(|s| frame.rates_dps[s]);
        }
        if let Some(force) = &mut self.force {
            let slots = &force.slots;
            force.mean_mps2 =
                mean_body_force(&force.mountings, |j| frame.rates_dps[slots[j]], |_, _| {});
        }
        self.current = (frame.line, frame.time_s, frame.truth_heading_deg);
        self.inputs.copy_from_slice(frame.inputs);
        Ok(true)
    }

    /// Axis `index` of the frame [`BodyAxisFrames::advance`] read last (the truth heading
    /// goes with body z alone).
    pub fn axis_frame(&self, index: usize) -> StreamFrame<'_> {
        let axis = &self.axes[index];
        let (line, time_s, heading) = self.current;
        StreamFrame {
            line,
            time_s,
            rates_dps: &axis.rates,
            truth_rate_dps: axis.truth_rate,
            truth_heading_deg: if axis.axis == Axis::Z { heading } else { None },
            inputs: &self.inputs,
        }
    }

    /// The next frame of the first axis, `None` at the end.
    pub fn next_frame(&mut self) -> Result<Option<StreamFrame<'_>>, CsvError> {
        Ok(if self.advance()? {
            Some(self.axis_frame(0))
        } else {
            None
        })
    }

    /// The same frames, the CSV read a batch ahead on its own thread (see [`Prefetched`]): for
    /// files, not for a live pipe.
    pub fn read_ahead(self) -> Self
    where
        R: Send + 'static,
    {
        let frames = match self.frames {
            Frames::Direct(frames) => Frames::Ahead(Box::new(Prefetched::new(*frames))),
            ahead => ahead,
        };
        Self { frames, ..self }
    }
}
