//! Conversions between Python and the library: errors as `ValueError`s with their causes,
//! numpy slices and times, recordings, TOML overrides and configs, the calibration dict.

use numpy::{IntoPyArray, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyString};
use raig_core::config::FilterConfig;
use raig_core::{Metadata, RateSampling, Recording};
use raig_filters::Calibration;
use raig_fuse::FilterChoice;

/// A library error with its causes, as the CLI prints them (`error: a: b: c`).
pub(crate) fn message(error: &dyn std::error::Error) -> String {
    let mut text = error.to_string();
    let mut source = error.source();
    while let Some(s) = source {
        text.push_str(": ");
        text.push_str(&s.to_string());
        source = s.source();
    }
    text
}

pub(crate) fn value_error(error: &dyn std::error::Error) -> PyErr {
    PyValueError::new_err(message(error))
}

pub(crate) fn value_error_in(argument: &str, error: &dyn std::error::Error) -> PyErr {
    PyValueError::new_err(format!("{argument}: {}", message(error)))
}

/// The time of frame `k` of a log sampled at `rate_hz` (the first frame at 0 s): the one rule
/// for frames given without times, batch and streaming alike.
pub(crate) fn frame_time_s(k: usize, rate_hz: f64) -> f64 {
    k as f64 / rate_hz
}

pub(crate) fn check_rate_hz(rate_hz: f64) -> PyResult<f64> {
    if rate_hz.is_finite() && rate_hz > 0.0 {
        Ok(rate_hz)
    } else {
        Err(PyValueError::new_err(format!(
            "rate_hz: expected a positive finite sample rate in Hz, found {rate_hz}"
        )))
    }
}

pub(crate) fn sampling_from(name: &str) -> PyResult<RateSampling> {
    match name {
        "instantaneous" => Ok(RateSampling::Instantaneous),
        "interval-mean" => Ok(RateSampling::IntervalMean),
        other => Err(PyValueError::new_err(format!(
            "sampling: expected `instantaneous` or `interval-mean`, found `{other}`"
        ))),
    }
}

/// Rates as one frame-major slice with its gyro count (float64, C order).
pub(crate) fn rates_slice<'a>(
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
pub(crate) fn times(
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
pub(crate) fn optional_slice<'a>(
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

pub(crate) fn recording_from(
    rates: &[f64],
    n: usize,
    time_s: &[f64],
    source: &str,
) -> PyResult<Recording> {
    recording_named(
        rates,
        (0..n).map(|g| g.to_string()).collect(),
        time_s,
        source,
    )
}

/// A recording of `rates` (frame-major, one column per name) at `time_s`.
pub(crate) fn recording_named(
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
pub(crate) fn toml_literal(key: &str, value: &Bound<'_, PyAny>) -> PyResult<String> {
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
pub(crate) fn overrides_from(overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Vec<String>> {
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
pub(crate) fn config_from(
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

pub(crate) fn calibration_dict<'py>(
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

/// Declared inputs from Python: their names and values (frame-major), checked finite.
pub(crate) struct Inputs {
    names: Vec<String>,
    values: Vec<f64>,
}

impl Inputs {
    /// `names` and the array of their values (one row per frame, a column per name), or
    /// none when neither is given.
    pub(crate) fn from_python(
        names: Option<Vec<String>>,
        values: Option<&PyReadonlyArray2<'_, f64>>,
    ) -> PyResult<Option<Self>> {
        let (names, values) = match (names, values) {
            (None, None) => return Ok(None),
            (Some(n), Some(v)) => (n, v),
            _ => {
                return Err(PyValueError::new_err(
                    "inputs: give the input names and their values together",
                ));
            }
        };
        let shape = values.shape();
        if shape[1] != names.len() {
            return Err(PyValueError::new_err(format!(
                "inputs: expected {} columns ({}), found {}",
                names.len(),
                names.join(", "),
                shape[1]
            )));
        }
        let slice = values
            .as_slice()
            .map_err(|_| PyValueError::new_err("inputs: expected a C-contiguous float64 array"))?;
        check_inputs(&names, slice, 0)?;
        Ok(Some(Self {
            names,
            values: slice.to_vec(),
        }))
    }

    /// Attach them to `recording`, one row per frame.
    pub(crate) fn attach(self, recording: &mut Recording) -> PyResult<()> {
        let rows = self.values.len() / self.names.len().max(1);
        if rows != recording.len() {
            return Err(PyValueError::new_err(format!(
                "inputs: expected {} frames (the rates' rows), found {rows}",
                recording.len()
            )));
        }
        recording
            .set_inputs(self.names, self.values)
            .map_err(|e| value_error_in("inputs", &e))
    }
}

/// Every input value finite (frame-major, frames counted from `first_frame`), or an error
/// naming the input and the frame.
pub(crate) fn check_inputs(names: &[String], values: &[f64], first_frame: usize) -> PyResult<()> {
    if names.is_empty() {
        return Ok(());
    }
    if let Some(k) = values.iter().position(|v| !v.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "inputs[{:?}]: frame {}: expected a finite number, found {}",
            names[k % names.len()],
            first_frame + k / names.len(),
            values[k]
        )));
    }
    Ok(())
}
