//! `raig._raig`: the native module of the Python package. Thin PyO3 glue over the same crates
//! the `raig` command uses (the fusing pipeline of `raig_fuse`, the Allan kernels of
//! `raig_models::allan`, the simulator of `raig_sim`, and with the `lab` feature the experiment
//! runner of `raig_bench`); the Python
//! layer in `python/raig/__init__.py` checks shapes and dtypes and shapes the results.
//!
//! Arrays come in as float64 numpy arrays and are read in place (rates are copied once into a
//! `Recording` for the batch call, which owns its frames; the streaming `Filter` reads each
//! block in place). Results are handed to numpy without a copy. The GIL is released while
//! Rust works. Every error is a `ValueError` whose message is the library's, with its causes.

use std::sync::Mutex;

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyString};
use raig_core::config::FilterConfig;
use raig_core::{
    Frame, Metadata, RateFilter, RateSampling, Recording, RecordingColumns, Seconds, check_frame,
};
use raig_filters::{Calibration, FrameLoop};
use raig_fuse::{self as fuse, FilterChoice, FuseError, Prepared};
use raig_models::allan::{AllanCurve, Deviation, ONE_SIGMA, Phase, TauSet, noise_report};

/// A library error with its causes, as the CLI prints them (`error: a: b: c`).
fn message(error: &dyn std::error::Error) -> String {
    let mut text = error.to_string();
    let mut source = error.source();
    while let Some(s) = source {
        text.push_str(": ");
        text.push_str(&s.to_string());
        source = s.source();
    }
    text
}

fn value_error(error: &dyn std::error::Error) -> PyErr {
    PyValueError::new_err(message(error))
}

fn value_error_in(argument: &str, error: &dyn std::error::Error) -> PyErr {
    PyValueError::new_err(format!("{argument}: {}", message(error)))
}

/// The time of frame `k` of a log sampled at `rate_hz` (the first frame at 0 s): the one rule
/// for frames given without times, batch and streaming alike.
fn frame_time_s(k: usize, rate_hz: f64) -> f64 {
    k as f64 / rate_hz
}

fn check_rate_hz(rate_hz: f64) -> PyResult<f64> {
    if rate_hz.is_finite() && rate_hz > 0.0 {
        Ok(rate_hz)
    } else {
        Err(PyValueError::new_err(format!(
            "rate_hz: expected a positive finite sample rate in Hz, found {rate_hz}"
        )))
    }
}

fn sampling_from(name: &str) -> PyResult<RateSampling> {
    match name {
        "instantaneous" => Ok(RateSampling::Instantaneous),
        "interval-mean" => Ok(RateSampling::IntervalMean),
        other => Err(PyValueError::new_err(format!(
            "sampling: expected `instantaneous` or `interval-mean`, found `{other}`"
        ))),
    }
}

/// Rates as one frame-major slice with its gyro count (float64, C order).
fn rates_slice<'a>(
    rates: &'a PyReadonlyArray2<'_, f64>,
    argument: &str,
) -> PyResult<(&'a [f64], usize)> {
    let shape = rates.shape();
    let slice = rates.as_slice().map_err(|_| {
        PyValueError::new_err(format!(
            "{argument}: expected a C-contiguous float64 array (numpy.ascontiguousarray)"
        ))
    })?;
    if shape[1] == 0 {
        return Err(PyValueError::new_err(format!(
            "{argument}: expected at least one gyro (column), found shape ({}, 0)",
            shape[0]
        )));
    }
    Ok((slice, shape[1]))
}

/// Times of `frames` frames: the given array (checked for length) or `k / rate_hz`.
fn times(
    frames: usize,
    t: Option<&[f64]>,
    rate_hz: Option<f64>,
    first_index: usize,
) -> PyResult<Vec<f64>> {
    match (t, rate_hz) {
        (Some(t), _) if t.len() != frames => Err(PyValueError::new_err(format!(
            "t: expected {frames} times (one per frame of rates), found {}",
            t.len()
        ))),
        (Some(t), _) => Ok(t.to_vec()),
        (None, Some(hz)) => {
            let hz = check_rate_hz(hz)?;
            Ok((0..frames)
                .map(|k| frame_time_s(first_index + k, hz))
                .collect())
        }
        (None, None) => Err(PyValueError::new_err(
            "t: give the frame times (t=...) or the sample rate (rate_hz=...)",
        )),
    }
}

/// An optional 1-D array as a slice (float64, contiguous).
fn optional_slice<'a>(
    array: Option<&'a PyReadonlyArray1<'_, f64>>,
    argument: &str,
) -> PyResult<Option<&'a [f64]>> {
    array
        .map(|a| {
            a.as_slice().map_err(|_| {
                PyValueError::new_err(format!("{argument}: expected a contiguous float64 array"))
            })
        })
        .transpose()
}

fn recording_from(rates: &[f64], n: usize, time_s: &[f64], source: &str) -> PyResult<Recording> {
    recording_named(
        rates,
        (0..n).map(|g| g.to_string()).collect(),
        time_s,
        source,
    )
}

/// A recording of `rates` (frame-major, one column per name) at `time_s`.
fn recording_named(
    rates: &[f64],
    names: Vec<String>,
    time_s: &[f64],
    source: &str,
) -> PyResult<Recording> {
    let n = names.len();
    let metadata = Metadata {
        source: source.to_string(),
        scale_to_dps: 1.0,
        ..Metadata::default()
    };
    let mut recording = Recording::with_capacity(names, metadata, time_s.len())
        .map_err(|e| value_error_in("rates", &e))?;
    for (frame, &t) in rates.chunks_exact(n).zip(time_s) {
        recording
            .push_frame(t, frame, None, None)
            .map_err(|e| value_error_in("rates", &e))?;
    }
    Ok(recording)
}

/// One override value as TOML (`true`, `3`, `0.25`, `"text"`).
fn toml_literal(key: &str, value: &Bound<'_, PyAny>) -> PyResult<String> {
    let v = if value.is_instance_of::<PyBool>() {
        toml::Value::Boolean(value.extract::<bool>()?)
    } else if value.is_instance_of::<PyInt>() {
        toml::Value::Integer(value.extract::<i64>()?)
    } else if value.is_instance_of::<PyFloat>() {
        toml::Value::Float(value.extract::<f64>()?)
    } else if value.is_instance_of::<PyString>() {
        toml::Value::String(value.extract::<String>()?)
    } else {
        return Err(PyValueError::new_err(format!(
            "{key}: expected a bool, int, float or str override, found {}",
            value.get_type().name()?
        )));
    };
    Ok(v.to_string())
}

/// `key=value` overrides from a dict (keys as `raig filter --set` takes them).
fn overrides_from(overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Vec<String>> {
    let mut out = Vec::new();
    if let Some(dict) = overrides {
        for (key, value) in dict.iter() {
            let key: String = key.extract()?;
            out.push(format!("{key}={}", toml_literal(&key, &value)?));
        }
    }
    Ok(out)
}

/// The filter config from the Python arguments (one path with the CLI: `FilterChoice`).
fn config_from(
    filter: &str,
    motion: Option<&str>,
    config_toml: Option<&str>,
    config_origin: &str,
    overrides: Option<&Bound<'_, PyDict>>,
) -> PyResult<Box<dyn FilterConfig>> {
    let overrides = overrides_from(overrides)?;
    FilterChoice {
        name: filter,
        motion,
        toml: config_toml.map(|t| (t, config_origin)),
        overrides: &overrides,
    }
    .config()
    .map_err(|e| value_error(&e))
}

fn calibration_dict<'py>(
    py: Python<'py>,
    calibration: &Calibration,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item(
        "biases_dps",
        calibration.initial.biases_dps.clone().into_pyarray(py),
    )?;
    d.set_item(
        "noise_std_dps",
        calibration.initial.noise_std_dps.clone().into_pyarray(py),
    )?;
    d.set_item("sample_period_s", calibration.initial.sample_period_s)?;
    d.set_item("frames", calibration.frames)?;
    d.set_item("period_s", calibration.period_s)?;
    let warnings: Vec<String> = calibration.warnings.iter().map(|w| w.to_string()).collect();
    d.set_item("warnings", warnings)?;
    Ok(d)
}

/// Fuse a whole recording (the native half of `raig.filter`).
#[pyfunction]
#[pyo3(signature = (rates, t, rate_hz, filter, motion, config_toml, config_origin, overrides, calibration_s, sampling, full_scale_dps=None))]
#[allow(clippy::too_many_arguments)]
fn filter_batch<'py>(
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
) -> PyResult<Bound<'py, PyDict>> {
    let config = config_from(filter, motion, config_toml, config_origin, overrides)?;
    let sampling = sampling_from(sampling)?;
    let (slice, n) = rates_slice(&rates, "rates")?;
    let frames = rates.shape()[0];
    let t_slice = optional_slice(t.as_ref(), "t")?;
    let fused = py.detach(|| -> PyResult<fuse::Fused> {
        let time_s = times(frames, t_slice, rate_hz, 0)?;
        let recording = recording_from(slice, n, &time_s, "numpy array")?;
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
}

/// The streaming filter (the native half of `raig.Filter`).
#[pyclass(module = "raig._raig", name = "NativeFilter")]
struct NativeFilter {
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
    #[pyo3(signature = (block, t=None))]
    fn calibrate<'py>(
        &self,
        py: Python<'py>,
        block: PyReadonlyArray2<'py, f64>,
        t: Option<PyReadonlyArray1<'py, f64>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let (slice, n) = self.block_slice(&block)?;
        let t_slice = optional_slice(t.as_ref(), "t")?;
        let frames = block.shape()[0];
        let prepared = py.detach(|| -> PyResult<Prepared> {
            let time_s = times(frames, t_slice, self.rate_hz, 0)?;
            let recording = recording_from(slice, n, &time_s, "calibration block")?;
            fuse::prepare(
                self.config.as_ref(),
                &recording,
                Seconds(self.calibration_s),
                self.sample_period_s,
                self.full_scale_dps,
            )
            .map_err(|e: FuseError| value_error(&e))
        })?;
        let info = calibration_dict(py, &prepared.calibration)?;
        info.set_item("filter", prepared.filter.name())?;
        let mut running = self.running.lock().map_err(|_| not_calibrated())?;
        *running = Some(Running {
            filter: prepared.filter,
            frames: FrameLoop::new(self.sampling, prepared.calibration.initial.sample_period_s),
            stepped: 0,
        });
        Ok(info)
    }

    /// Step one frame; returns `(rate_dps, rate_std_dps or None, heading_deg)`.
    #[pyo3(signature = (frame, t=None))]
    fn step(
        &self,
        frame: PyReadonlyArray1<'_, f64>,
        t: Option<f64>,
    ) -> PyResult<(f64, Option<f64>, f64)> {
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
        let (estimate, heading) = running.frames.step(
            &mut running.filter,
            &Frame {
                time_s: t_s,
                rates_dps: rates,
                truth_rate_dps: None,
                truth_heading_deg: None,
            },
        );
        running.stepped += 1;
        Ok((estimate.rate_dps, estimate.rate_std_dps, heading))
    }

    /// Step every frame of `block` (frames, gyros); returns a dict of arrays.
    #[pyo3(signature = (block, t=None))]
    fn step_many<'py>(
        &self,
        py: Python<'py>,
        block: PyReadonlyArray2<'py, f64>,
        t: Option<PyReadonlyArray1<'py, f64>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let (slice, n) = self.block_slice(&block)?;
        let t_slice = optional_slice(t.as_ref(), "t")?;
        type Columns = (Vec<f64>, Vec<f64>, Option<Vec<f64>>, Vec<f64>);
        let (time_s, rate, std, heading) = py.detach(|| -> PyResult<Columns> {
            let mut guard = self.running.lock().map_err(|_| not_calibrated())?;
            let running = guard.as_mut().ok_or_else(not_calibrated)?;
            let time_s = block_times(slice, n, t_slice, self.rate_hz, running)?;
            let frames = time_s.len();
            let mut rate = Vec::with_capacity(frames);
            let mut std = Vec::with_capacity(frames);
            let mut all_std = true;
            let mut heading = Vec::with_capacity(frames);
            for (rates, &t_s) in slice.chunks_exact(n).zip(&time_s) {
                let (estimate, h) = running.frames.step(
                    &mut running.filter,
                    &Frame {
                        time_s: t_s,
                        rates_dps: rates,
                        truth_rate_dps: None,
                        truth_heading_deg: None,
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

fn tau_set(name: Option<&str>, taus_s: Option<&[f64]>, rate: f64) -> PyResult<TauSet> {
    match (name, taus_s) {
        (_, Some(taus)) => {
            let mut factors = Vec::with_capacity(taus.len());
            for &tau in taus {
                let m = (tau * rate).round();
                if !(tau.is_finite() && m >= 1.0) {
                    return Err(PyValueError::new_err(format!(
                        "taus: {tau} s is not a positive multiple of the sample period {} s",
                        1.0 / rate
                    )));
                }
                factors.push(m as usize);
            }
            Ok(TauSet::Factors(factors))
        }
        (Some(name), None) => name
            .parse::<TauSet>()
            .map_err(|e| PyValueError::new_err(format!("taus: {e}"))),
        (None, None) => Ok(TauSet::Octave),
    }
}

fn phase_from(y: &[f64], rate: f64, data_type: &str) -> PyResult<Phase> {
    if !(rate.is_finite() && rate > 0.0) {
        return Err(PyValueError::new_err(format!(
            "rate: expected a positive finite sample rate in Hz, found {rate}"
        )));
    }
    let tau0 = 1.0 / rate;
    match data_type {
        "freq" => Phase::from_rates(y, tau0).map_err(|e| value_error_in("y", &e)),
        "phase" => Phase::from_angles(y.to_vec(), tau0).map_err(|e| value_error_in("y", &e)),
        other => Err(PyValueError::new_err(format!(
            "data_type: expected `freq` (rates) or `phase` (angles), found `{other}`"
        ))),
    }
}

/// Deviations of `y` (the native half of `raig.allan`).
#[pyfunction]
#[pyo3(signature = (y, rate, kind, taus_name, taus_s, data_type))]
#[allow(clippy::type_complexity)]
fn allan_native<'py>(
    py: Python<'py>,
    y: PyReadonlyArray1<'py, f64>,
    rate: f64,
    kind: &str,
    taus_name: Option<&str>,
    taus_s: Option<PyReadonlyArray1<'py, f64>>,
    data_type: &str,
) -> PyResult<(
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<u64>>,
)> {
    let deviation: Deviation = kind
        .parse()
        .map_err(|e: String| PyValueError::new_err(format!("kind: {e}")))?;
    let y = y
        .as_slice()
        .map_err(|_| PyValueError::new_err("y: expected a contiguous float64 array"))?;
    let taus_slice = optional_slice(taus_s.as_ref(), "taus")?;
    type Columns = (Vec<f64>, Vec<f64>, Vec<f64>, Vec<u64>);
    let (taus, devs, errs, ns) = py.detach(|| -> PyResult<Columns> {
        let set = tau_set(taus_name, taus_slice, rate)?;
        let phase = phase_from(y, rate, data_type)?;
        let max_m = phase.max_factor(deviation);
        let factors = match &set {
            TauSet::Factors(_) => {
                let factors = set.factors(usize::MAX);
                if let Some(&m) = factors.iter().find(|&&m| m > max_m) {
                    return Err(PyValueError::new_err(format!(
                        "taus: {} s is beyond the longest tau with enough terms for {} ({} s of {} samples)",
                        m as f64 / rate,
                        deviation.name(),
                        max_m as f64 / rate,
                        y.len()
                    )));
                }
                factors
            }
            _ => set.factors(max_m),
        };
        let values = phase.deviations(deviation, &factors);
        let tau0 = phase.tau0_s();
        Ok((
            values.iter().map(|v| v.0 as f64 * tau0).collect(),
            values.iter().map(|v| v.1).collect(),
            values.iter().map(|v| v.1 / (v.2 as f64).sqrt()).collect(),
            values.iter().map(|v| v.2 as u64).collect(),
        ))
    })?;
    Ok((
        taus.into_pyarray(py),
        devs.into_pyarray(py),
        errs.into_pyarray(py),
        ns.into_pyarray(py),
    ))
}

/// IEEE-952 noise terms of `y` as JSON (the native half of `raig.noise_terms`).
#[pyfunction]
#[pyo3(signature = (y, rate, taus_name, data_type))]
fn noise_terms_json(
    py: Python<'_>,
    y: PyReadonlyArray1<'_, f64>,
    rate: f64,
    taus_name: Option<&str>,
    data_type: &str,
) -> PyResult<String> {
    let y = y
        .as_slice()
        .map_err(|_| PyValueError::new_err("y: expected a contiguous float64 array"))?;
    py.detach(|| {
        let taus = raig_models::allan::noise_taus(&tau_set(taus_name, None, rate)?);
        let phase = phase_from(y, rate, data_type)?;
        let curve = AllanCurve::compute(&phase, Deviation::Oadev, &taus, ONE_SIGMA)
            .map_err(|e| value_error_in("y", &e))?;
        let report = noise_report(&curve)
            .ok_or_else(|| PyValueError::new_err("y: the Allan curve is empty"))?;
        serde_json::to_string(&report).map_err(|e| PyValueError::new_err(e.to_string()))
    })
}

/// Simulate the testbed (the native half of `raig.simulate`).
#[pyfunction]
#[pyo3(signature = (preset, config_toml, duration, seed, gyros))]
fn simulate_native<'py>(
    py: Python<'py>,
    preset: &str,
    config_toml: Option<&str>,
    duration: Option<&str>,
    seed: Option<u64>,
    gyros: Option<usize>,
) -> PyResult<Bound<'py, PyDict>> {
    let duration = match duration {
        Some(d) => Some(
            d.parse::<Seconds>()
                .map_err(|e| PyValueError::new_err(format!("duration: {e}")))?,
        ),
        None => None,
    };
    let config = match config_toml {
        Some(text) => raig_core::config::from_toml_str::<raig_sim::SimConfig>(text, "config")
            .map_err(|e| value_error(&e))?,
        None => raig_sim::SimConfig::preset(preset).map_err(|e| {
            PyValueError::new_err(format!(
                "preset: {}; choose one of {}",
                message(&e),
                raig_sim::PRESETS.join(", ")
            ))
        })?,
    }
    .with_overrides(duration, seed, gyros);
    let config_text = toml::to_string_pretty(&config).unwrap_or_default();
    let recording = py.detach(|| raig_sim::simulate(config).map_err(|e| value_error(&e)))?;
    let n = recording.n_gyros();
    let RecordingColumns {
        gyro_names,
        time_s,
        rates_dps,
        truth_rate_dps,
        truth_heading_deg,
        metadata,
    } = recording.into_columns();
    let frames = time_s.len();
    let rates = Array2::from_shape_vec((frames, n), rates_dps)
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    let out = PyDict::new(py);
    out.set_item("t_s", time_s.into_pyarray(py))?;
    out.set_item("rates_dps", rates.into_pyarray(py))?;
    out.set_item("truth_rate_dps", truth_rate_dps.map(|v| v.into_pyarray(py)))?;
    out.set_item(
        "truth_heading_deg",
        truth_heading_deg.map(|v| v.into_pyarray(py)),
    )?;
    out.set_item("gyro_names", gyro_names)?;
    out.set_item("source", metadata.source)?;
    out.set_item("config_toml", config_text)?;
    Ok(out)
}

/// Body axes of an array (the native half of `raig.body_axes`): `block` (frames, columns)
/// holds the columns named `columns`; `array_toml` is an array file's text.
#[pyfunction]
#[pyo3(signature = (block, columns, array_toml, axes))]
fn body_axes_native<'py>(
    py: Python<'py>,
    block: PyReadonlyArray2<'py, f64>,
    columns: Vec<String>,
    array_toml: &str,
    axes: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let (slice, n) = rates_slice(&block, "block")?;
    if columns.len() != n {
        return Err(PyValueError::new_err(format!(
            "columns: expected {n} names (one per column of block), found {}",
            columns.len()
        )));
    }
    let axes = raig_core::attitude::Axis::parse_list(axes)
        .map_err(|e| PyValueError::new_err(format!("axes: {e}")))?;
    let description = raig_io::ArrayDescription::from_toml(array_toml, "array")
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    let frames = block.shape()[0];
    let out_axes = py.detach(|| -> PyResult<Vec<Recording>> {
        // Frame indices stand in for times: the rotation does not look at them.
        let time_s: Vec<f64> = (0..frames).map(|k| k as f64).collect();
        let recording = recording_named(slice, columns, &time_s, "block")?;
        description
            .body_axes_of(&recording, &axes, "array")
            .map_err(|e| PyValueError::new_err(e.to_string()))
    })?;
    let out = PyDict::new(py);
    for (axis, recording) in axes.iter().zip(out_axes) {
        let k = recording.n_gyros();
        let names = recording.gyro_names().to_vec();
        let RecordingColumns { rates_dps, .. } = recording.into_columns();
        let rates = Array2::from_shape_vec((frames, k), rates_dps)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        let entry = PyDict::new(py);
        entry.set_item("rates_dps", rates.into_pyarray(py))?;
        entry.set_item("gyro_names", names)?;
        out.set_item(axis.name(), entry)?;
    }
    Ok(out)
}

/// Run an experiment file; returns its output (summary, claims, figures) as JSON. Part of the
/// package's `lab` feature (raig-bench).
#[cfg(feature = "lab")]
#[pyfunction]
#[pyo3(signature = (path, out, quick, threads))]
fn run_experiment_json(
    py: Python<'_>,
    path: std::path::PathBuf,
    out: std::path::PathBuf,
    quick: bool,
    threads: usize,
) -> PyResult<String> {
    raig_filters::link_registered_configs();
    py.detach(|| {
        let experiment = raig_bench::experiment::Experiment::load(&path, quick, &out)
            .map_err(|e| value_error(&e))?;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        let output = pool
            .install(|| experiment.run())
            .map_err(|e| value_error(&e))?;
        serde_json::to_string(&output).map_err(|e| PyValueError::new_err(e.to_string()))
    })
}

/// A config given as a Python dict (JSON text) as TOML text, for the config loaders (the
/// `toml` crate writes it; a value TOML has no form for, such as None, is refused).
#[pyfunction]
fn toml_from_json(json: &str) -> PyResult<String> {
    let value: toml::Value =
        serde_json::from_str(json).map_err(|e| PyValueError::new_err(format!("config: {e}")))?;
    toml::to_string(&value).map_err(|e| PyValueError::new_err(format!("config: {e}")))
}

/// The registered filter names with one line on each.
#[pyfunction]
fn filter_names() -> Vec<(&'static str, &'static str)> {
    raig_fuse::registry::filter_names().collect()
}

/// The full config of a named filter as TOML, with every default (as `raig config NAME`).
#[pyfunction]
fn filter_config_toml(name: &str) -> PyResult<String> {
    let config = FilterChoice {
        name,
        ..FilterChoice::default()
    }
    .config()
    .map_err(|e| value_error(&e))?;
    raig_core::config::to_toml_string(&config).map_err(|e| value_error(&e))
}

#[pymodule]
fn _raig(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_function(wrap_pyfunction!(filter_batch, m)?)?;
    m.add_function(wrap_pyfunction!(allan_native, m)?)?;
    m.add_function(wrap_pyfunction!(noise_terms_json, m)?)?;
    m.add_function(wrap_pyfunction!(simulate_native, m)?)?;
    m.add_function(wrap_pyfunction!(body_axes_native, m)?)?;
    #[cfg(feature = "lab")]
    m.add_function(wrap_pyfunction!(run_experiment_json, m)?)?;
    m.add_function(wrap_pyfunction!(filter_names, m)?)?;
    m.add_function(wrap_pyfunction!(toml_from_json, m)?)?;
    m.add_function(wrap_pyfunction!(filter_config_toml, m)?)?;
    m.add_class::<NativeFilter>()?;
    Ok(())
}
