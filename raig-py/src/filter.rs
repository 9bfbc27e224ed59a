//! Filtering from Python: the batch call over a whole recording and the streaming
//! `NativeFilter` that reads each block in place.

use std::sync::Mutex;

use numpy::{IntoPyArray, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use raig_core::config::FilterConfig;
use raig_core::{Frame, RateFilter, RateSampling, Seconds, check_frame};
use raig_filters::FrameLoop;
use raig_fuse::{self as fuse, FuseError, Prepared};

use crate::convert::*;

/// Fuse a whole recording (the native half of `raig.filter`).
#[pyfunction]
#[pyo3(signature = (rates, t, rate_hz, filter, motion, config_toml, config_origin, overrides, calibration_s, sampling, full_scale_dps=None, input_names=None, inputs=None))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn filter_batch<'py>(
    py: Python<'py>,
    rates: PyReadonlyArray2<'py, f64>,
    t: Option<PyReadonlyArray1<'py, f64>>,
    rate_hz: Option<f64>,
    filter: &str,
    motion: Option<&str>,
    config_toml: Option<&str>,
    config_origin: &str,
    overrides: Option<&Bound<'py, PyDict>>,
    calibration_s: f64,
    sampling: &str,
    full_scale_dps: Option<f64>,
    input_names: Option<Vec<String>>,
    inputs: Option<PyReadonlyArray2<'py, f64>>,
) -> PyResult<Bound<'py, PyDict>> {
    let config = config_from(filter, motion, config_toml, config_origin, overrides)?;
    let sampling = sampling_from(sampling)?;
    let (slice, n) = rates_slice(&rates, "rates")?;
    let frames = rates.shape()[0];
    let t_slice = optional_slice(t.as_ref(), "t")?;
    let inputs = Inputs::from_python(input_names, inputs.as_ref())?;
    let fused = py.detach(|| -> PyResult<fuse::Fused> {
        let time_s = times(frames, t_slice, rate_hz, 0)?;
        let mut recording = recording_from(slice, n, &time_s, "numpy array")?;
        if let Some(inputs) = inputs {
            inputs.attach(&mut recording)?;
        }
        fuse::fuse(
            config.as_ref(),
            &recording,
            Seconds(calibration_s),
            sampling,
            full_scale_dps,
        )
        .map_err(|e| value_error(&e))
    })?;
    let out = PyDict::new(py);
    out.set_item("filter", &fused.filter_name)?;
    let calibration = calibration_dict(py, &fused.calibration)?;
    calibration.set_item("full_scale_dps", fused.full_scale_dps)?;
    out.set_item("calibration", calibration)?;
    let output = fused.output;
    out.set_item(
        "diagnostics",
        output.diagnostics.into_iter().collect::<Vec<_>>(),
    )?;
    out.set_item("t_s", output.time_s.into_pyarray(py))?;
    out.set_item("rate_dps", output.rate_dps.into_pyarray(py))?;
    out.set_item("heading_deg", output.heading_deg.into_pyarray(py))?;
    match output.rate_std_dps {
        Some(s) => out.set_item("rate_std_dps", s.into_pyarray(py))?,
        None => out.set_item("rate_std_dps", py.None())?,
    }
    Ok(out)
}

/// A filter running frame by frame after its calibration.
struct Running {
    filter: Box<dyn RateFilter>,
    frames: FrameLoop,
    stepped: usize,
    /// The inputs the calibration declared, which every stepped frame gives.
    input_names: Vec<String>,
}

/// A stepped block's inputs: `frames` rows of the calibration's inputs, checked finite, or
/// none when it declared none.
fn step_inputs<'a>(
    running: &Running,
    inputs: Option<&'a [f64]>,
    frames: usize,
) -> PyResult<&'a [f64]> {
    let m = running.input_names.len();
    let given = inputs.unwrap_or(&[]);
    if given.len() != m * frames {
        return Err(PyValueError::new_err(format!(
            "inputs: the calibration declared {m} inputs ({}), so each frame needs {m} values; found {} for {frames} frames",
            running.input_names.join(", "),
            given.len()
        )));
    }
    check_inputs(&running.input_names, given, running.stepped)?;
    Ok(given)
}

/// The streaming filter (the native half of `raig.Filter`).
#[pyclass(module = "raig._raig", name = "NativeFilter")]
pub(crate) struct NativeFilter {
    config: Box<dyn FilterConfig>,
    n_gyros: usize,
    rate_hz: Option<f64>,
    calibration_s: f64,
    sampling: RateSampling,
    sample_period_s: Option<f64>,
    full_scale_dps: Option<f64>,
    running: Mutex<Option<Running>>,
}

fn not_calibrated() -> PyErr {
    PyValueError::new_err("the filter is not calibrated yet: call calibrate(block) first")
}

/// Validate a block of frames against the last stepped time; returns the frames' times.
fn block_times(
    block: &[f64],
    n: usize,
    t: Option<&[f64]>,
    rate_hz: Option<f64>,
    running: &Running,
) -> PyResult<Vec<f64>> {
    let frames = block.len() / n;
    let time_s = times(frames, t, rate_hz, running.stepped)?;
    let mut previous = running.frames.last_time_s();
    for (k, (frame, &t)) in block.chunks_exact(n).zip(&time_s).enumerate() {
        check_frame(running.stepped + k, t, previous, frame, n, |g| {
            g.to_string()
        })
        .map_err(|e| value_error_in("frame", &e))?;
        previous = Some(t);
    }
    Ok(time_s)
}

impl NativeFilter {
    /// A block of frames of this filter's array, as one frame-major slice.
    fn block_slice<'a>(
        &self,
        block: &'a PyReadonlyArray2<'_, f64>,
    ) -> PyResult<(&'a [f64], usize)> {
        let (slice, n) = rates_slice(block, "block")?;
        if n != self.n_gyros {
            return Err(PyValueError::new_err(format!(
                "block: expected {} gyros (columns), found {n}",
                self.n_gyros
            )));
        }
        Ok((slice, n))
    }
}

#[pymethods]
impl NativeFilter {
    #[new]
    #[pyo3(signature = (n_gyros, rate_hz, filter, motion, config_toml, config_origin, overrides, calibration_s, sampling, sample_period_s, full_scale_dps=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        n_gyros: usize,
        rate_hz: Option<f64>,
        filter: &str,
        motion: Option<&str>,
        config_toml: Option<&str>,
        config_origin: &str,
        overrides: Option<&Bound<'_, PyDict>>,
        calibration_s: f64,
        sampling: &str,
        sample_period_s: Option<f64>,
        full_scale_dps: Option<f64>,
    ) -> PyResult<Self> {
        if n_gyros == 0 {
            return Err(PyValueError::new_err(
                "n_gyros: expected at least one gyro, found 0",
            ));
        }
        if let Some(hz) = rate_hz {
            check_rate_hz(hz)?;
        }
        Ok(Self {
            config: config_from(filter, motion, config_toml, config_origin, overrides)?,
            n_gyros,
            rate_hz,
            calibration_s,
            sampling: sampling_from(sampling)?,
            sample_period_s,
            full_scale_dps,
            running: Mutex::new(None),
        })
    }

    /// Calibrate on the first `calibration_s` of `block` and (re)start the filter.
    #[pyo3(signature = (block, t=None, input_names=None, inputs=None))]
    fn calibrate<'py>(
        &self,
        py: Python<'py>,
        block: PyReadonlyArray2<'py, f64>,
        t: Option<PyReadonlyArray1<'py, f64>>,
        input_names: Option<Vec<String>>,
        inputs: Option<PyReadonlyArray2<'py, f64>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let (slice, n) = self.block_slice(&block)?;
        let t_slice = optional_slice(t.as_ref(), "t")?;
        let frames = block.shape()[0];
        let inputs = Inputs::from_python(input_names, inputs.as_ref())?;
        let (prepared, names) = py.detach(|| -> PyResult<(Prepared, Vec<String>)> {
            let time_s = times(frames, t_slice, self.rate_hz, 0)?;
            let mut recording = recording_from(slice, n, &time_s, "calibration block")?;
            if let Some(inputs) = inputs {
                inputs.attach(&mut recording)?;
            }
            let prepared = fuse::prepare(
                self.config.as_ref(),
                &recording,
                Seconds(self.calibration_s),
                self.sample_period_s,
                self.full_scale_dps,
            )
            .map_err(|e: FuseError| value_error(&e))?;
            Ok((prepared, recording.input_names().to_vec()))
        })?;
        let info = calibration_dict(py, &prepared.calibration)?;
        info.set_item("filter", prepared.filter.name())?;
        let mut running = self.running.lock().map_err(|_| not_calibrated())?;
        *running = Some(Running {
            filter: prepared.filter,
            frames: FrameLoop::new(self.sampling, prepared.calibration.initial.sample_period_s),
            stepped: 0,
            input_names: names,
        });
        Ok(info)
    }

    /// Step one frame; returns `(rate_dps, rate_std_dps or None, heading_deg)`.
    #[pyo3(signature = (frame, t=None, inputs=None))]
    fn step(
        &self,
        frame: PyReadonlyArray1<'_, f64>,
        t: Option<f64>,
        inputs: Option<PyReadonlyArray1<'_, f64>>,
    ) -> PyResult<(f64, Option<f64>, f64)> {
        let inputs = optional_slice(inputs.as_ref(), "inputs")?;
        let rates = frame
            .as_slice()
            .map_err(|_| PyValueError::new_err("frame: expected a contiguous float64 array"))?;
        let mut guard = self.running.lock().map_err(|_| not_calibrated())?;
        let running = guard.as_mut().ok_or_else(not_calibrated)?;
        let t_s = match t {
            Some(t) => t,
            None => match self.rate_hz {
                Some(hz) => frame_time_s(running.stepped, hz),
                None => {
                    return Err(PyValueError::new_err(
                        "t: give the frame's time (t=...) or build the filter with rate_hz",
                    ));
                }
            },
        };
        check_frame(
            running.stepped,
            t_s,
            running.frames.last_time_s(),
            rates,
            self.n_gyros,
            |g| g.to_string(),
        )
        .map_err(|e| value_error_in("frame", &e))?;
        let inputs = step_inputs(running, inputs, 1)?;
        let (estimate, heading) = running.frames.step(
            &mut running.filter,
            &Frame {
                time_s: t_s,
                rates_dps: rates,
                truth_rate_dps: None,
                truth_heading_deg: None,
                inputs,
            },
        );
        running.stepped += 1;
        Ok((estimate.rate_dps, estimate.rate_std_dps, heading))
    }

    /// Step every frame of `block` (frames, gyros); returns a dict of arrays.
    #[pyo3(signature = (block, t=None, inputs=None))]
    fn step_many<'py>(
        &self,
        py: Python<'py>,
        block: PyReadonlyArray2<'py, f64>,
        t: Option<PyReadonlyArray1<'py, f64>>,
        inputs: Option<PyReadonlyArray2<'py, f64>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let (slice, n) = self.block_slice(&block)?;
        let input_values: Option<&[f64]> = match &inputs {
            Some(a) => Some(a.as_slice().map_err(|_| {
                PyValueError::new_err("inputs: expected a C-contiguous float64 array")
            })?),
            None => None,
        };
        let t_slice = optional_slice(t.as_ref(), "t")?;
        type Columns = (Vec<f64>, Vec<f64>, Option<Vec<f64>>, Vec<f64>);
        let (time_s, rate, std, heading) = py.detach(|| -> PyResult<Columns> {
            let mut guard = self.running.lock().map_err(|_| not_calibrated())?;
            let running = guard.as_mut().ok_or_else(not_calibrated)?;
            let time_s = block_times(slice, n, t_slice, self.rate_hz, running)?;
            let frames = time_s.len();
            let inputs = step_inputs(running, input_values, frames)?;
            let m = running.input_names.len();
            let mut rate = Vec::with_capacity(frames);
            let mut std = Vec::with_capacity(frames);
            let mut all_std = true;
            let mut heading = Vec::with_capacity(frames);
            for (k, (rates, &t_s)) in slice.chunks_exact(n).zip(&time_s).enumerate() {
                let (estimate, h) = running.frames.step(
                    &mut running.filter,
                    &Frame {
                        time_s: t_s,
                        rates_dps: rates,
                        truth_rate_dps: None,
                        truth_heading_deg: None,
                        inputs: &inputs[k * m..(k + 1) * m],
                    },
                );
                rate.push(estimate.rate_dps);
                match estimate.rate_std_dps {
                    Some(s) => std.push(s),
                    None => all_std = false,
                }
                heading.push(h);
            }
            running.stepped += frames;
            Ok((
                time_s,
                rate,
                (all_std && frames > 0).then_some(std),
                heading,
            ))
        })?;
        let out = PyDict::new(py);
        out.set_item("t_s", time_s.into_pyarray(py))?;
        out.set_item("rate_dps", rate.into_pyarray(py))?;
        out.set_item("heading_deg", heading.into_pyarray(py))?;
        match std {
            Some(s) => out.set_item("rate_std_dps", s.into_pyarray(py))?,
            None => out.set_item("rate_std_dps", py.None())?,
        }
        Ok(out)
    }

    /// The filter's diagnostics since calibration, as (name, value) pairs.
    fn diagnostics(&self) -> PyResult<Vec<(String, f64)>> {
        let guard = self.running.lock().map_err(|_| not_calibrated())?;
        let running = guard.as_ref().ok_or_else(not_calibrated)?;
        Ok(running.filter.diagnostics().into_iter().collect())
    }

    /// Frames stepped since calibration.
    #[getter]
    fn frames_stepped(&self) -> PyResult<usize> {
        let guard = self.running.lock().map_err(|_| not_calibrated())?;
        Ok(guard.as_ref().map_or(0, |r| r.stepped))
    }
}
