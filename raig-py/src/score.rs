//! Scoring from Python (`raig_fuse::score`): orientation (BROAD's measure), gravity
//! consistency across rests, the heading's drift through them, heading, each returned as the JSON `raig score --json` writes.

use numpy::{PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use raig_core::attitude::Quaternion;
use raig_fuse::score::{
    Align, GravityReference, HoldThresholds, saturated_samples, score_heading, score_orientation,
};

use crate::convert::value_error_in;

/// The rows of a `(samples, width)` float64 array, checked.
fn rows<const W: usize>(array: &PyReadonlyArray2<'_, f64>, name: &str) -> PyResult<Vec<[f64; W]>> {
    let view = array.as_array();
    if view.ncols() != W {
        return Err(PyValueError::new_err(format!(
            "{name}: expected {W} columns, found {}",
            view.ncols()
        )));
    }
    Ok(view
        .rows()
        .into_iter()
        .map(|r| std::array::from_fn(|i| r[i]))
        .collect())
}

fn slice<'a>(array: &'a PyReadonlyArray1<'_, f64>, name: &str) -> PyResult<&'a [f64]> {
    array
        .as_slice()
        .map_err(|_| PyValueError::new_err(format!("{name}: expected a contiguous float64 array")))
}

fn json<T: serde::Serialize>(value: &T) -> PyResult<String> {
    serde_json::to_string(value).map_err(|e| PyValueError::new_err(e.to_string()))
}

/// BROAD's orientation measure (the native half of `raig.score_orientation`).
#[pyfunction]
#[pyo3(signature = (t, estimate, truth, moving, align))]
pub(crate) fn score_orientation_json(
    py: Python<'_>,
    t: PyReadonlyArray1<'_, f64>,
    estimate: PyReadonlyArray2<'_, f64>,
    truth: PyReadonlyArray2<'_, f64>,
    moving: Option<PyReadonlyArray1<'_, f64>>,
    align: &str,
) -> PyResult<String> {
    let align = match align {
        "full" => Align::Full,
        "heading" => Align::Heading,
        "none" => Align::None,
        other => {
            return Err(PyValueError::new_err(format!(
                "align: expected \"full\", \"heading\" or \"none\", found {other:?}"
            )));
        }
    };
    let t = slice(&t, "t")?;
    let estimate: Vec<Quaternion> = rows(&estimate, "estimate")?;
    let truth: Vec<Quaternion> = rows(&truth, "truth")?;
    let moving: Option<Vec<bool>> = match &moving {
        Some(m) => Some(slice(m, "moving")?.iter().map(|v| *v != 0.0).collect()),
        None => None,
    };
    if let Some(m) = &moving
        && m.len() != t.len()
    {
        return Err(PyValueError::new_err(format!(
            "moving: {} values for {} samples",
            m.len(),
            t.len()
        )));
    }
    let score = py
        .detach(|| score_orientation(&estimate, &truth, moving.as_deref(), align, t))
        .map_err(|e| value_error_in("estimate", &e))?;
    json(&score)
}

/// A recording's rests from Python's arrays: its times, the mean gyro and accelerometer per
/// sample, the rest thresholds and, optionally, the saturated samples (every input checked,
/// naming it).
#[allow(clippy::too_many_arguments)]
fn reference(
    t: &PyReadonlyArray1<'_, f64>,
    gyro_dps: &PyReadonlyArray2<'_, f64>,
    accel_g: &PyReadonlyArray2<'_, f64>,
    rest_gyro_dps: f64,
    rest_accel_g: f64,
    largest_abs_dps: Option<&PyReadonlyArray1<'_, f64>>,
    full_scale_dps: Option<f64>,
    estimate: (&str, usize),
) -> PyResult<GravityReference> {
    for (name, value) in [
        ("rest_gyro_dps", rest_gyro_dps),
        ("rest_accel_g", rest_accel_g),
    ] {
        if !(value.is_finite() && value > 0.0) {
            return Err(PyValueError::new_err(format!(
                "{name}: expected a positive finite number, found {value}"
            )));
        }
    }
    let t = slice(t, "t")?;
    let gyro: Vec<[f64; 3]> = rows(gyro_dps, "gyro_dps")?;
    let accel: Vec<[f64; 3]> = rows(accel_g, "accel_g")?;
    for (name, n) in [
        ("gyro_dps", gyro.len()),
        ("accel_g", accel.len()),
        (estimate.0, estimate.1),
    ] {
        if n != t.len() {
            return Err(PyValueError::new_err(format!(
                "{name}: {n} rows for {} samples",
                t.len()
            )));
        }
    }
    let saturated = match (largest_abs_dps, full_scale_dps) {
        (None, None) => Vec::new(),
        (Some(largest), Some(full_scale)) => {
            if !(full_scale.is_finite() && full_scale > 0.0) {
                return Err(PyValueError::new_err(format!(
                    "full_scale_dps: expected a positive finite number, found {full_scale}"
                )));
            }
            let largest = slice(largest, "largest_abs_dps")?;
            if largest.len() != t.len() {
                return Err(PyValueError::new_err(format!(
                    "largest_abs_dps: {} values for {} samples",
                    largest.len(),
                    t.len()
                )));
            }
            saturated_samples(largest, full_scale)
        }
        _ => {
            return Err(PyValueError::new_err(
                "largest_abs_dps and full_scale_dps: expected both or neither",
            ));
        }
    };
    let thresholds = HoldThresholds {
        gyro_spread_dps: rest_gyro_dps,
        accel_spread_g: rest_accel_g,
        ..HoldThresholds::default()
    };
    Ok(GravityReference::from_samples(
        t.to_vec(),
        &gyro,
        &accel,
        thresholds,
        saturated,
    ))
}

/// The samples that have an estimate (`has` it: a row of NaN is a sample without one, before
/// the filter's start), as times and values: what the scores join to the recording.
fn estimated<T: Copy>(
    time_s: &[f64],
    values: &[T],
    has: impl Fn(&T) -> bool,
) -> (Vec<f64>, Vec<T>) {
    time_s
        .iter()
        .zip(values)
        .filter(|(_, v)| has(v))
        .map(|(t, v)| (*t, *v))
        .unzip()
}

/// Gravity consistency across the rests (the native half of `raig.score_gravity`).
#[pyfunction]
#[pyo3(signature = (t, gyro_dps, accel_g, estimate, rest_gyro_dps, rest_accel_g, largest_abs_dps=None, full_scale_dps=None))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn score_gravity_json(
    py: Python<'_>,
    t: PyReadonlyArray1<'_, f64>,
    gyro_dps: PyReadonlyArray2<'_, f64>,
    accel_g: PyReadonlyArray2<'_, f64>,
    estimate: PyReadonlyArray2<'_, f64>,
    rest_gyro_dps: f64,
    rest_accel_g: f64,
    largest_abs_dps: Option<PyReadonlyArray1<'_, f64>>,
    full_scale_dps: Option<f64>,
) -> PyResult<String> {
    let estimate: Vec<Quaternion> = rows(&estimate, "estimate")?;
    let reference = reference(
        &t,
        &gyro_dps,
        &accel_g,
        rest_gyro_dps,
        rest_accel_g,
        largest_abs_dps.as_ref(),
        full_scale_dps,
        ("estimate", estimate.len()),
    )?;
    let score = py
        .detach(|| {
            let (times, estimated) = estimated(&reference.time_s, &estimate, |q| {
                q.iter().all(|v| v.is_finite())
            });
            reference.score(&times, &estimated)
        })
        .map_err(|e| value_error_in("estimate", &e))?;
    json(&score)
}

/// The heading's drift through the rests (the native half of `raig.score_rest_drift`).
#[pyfunction]
#[pyo3(signature = (t, gyro_dps, accel_g, heading_deg, rest_gyro_dps, rest_accel_g))]
pub(crate) fn score_rest_drift_json(
    py: Python<'_>,
    t: PyReadonlyArray1<'_, f64>,
    gyro_dps: PyReadonlyArray2<'_, f64>,
    accel_g: PyReadonlyArray2<'_, f64>,
    heading_deg: PyReadonlyArray1<'_, f64>,
    rest_gyro_dps: f64,
    rest_accel_g: f64,
) -> PyResult<String> {
    let heading = slice(&heading_deg, "heading_deg")?;
    let reference = reference(
        &t,
        &gyro_dps,
        &accel_g,
        rest_gyro_dps,
        rest_accel_g,
        None,
        None,
        ("heading_deg", heading.len()),
    )?;
    let score = py
        .detach(|| {
            let (times, estimated) = estimated(&reference.time_s, heading, |h| h.is_finite());
            reference.rest_drift(&times, &estimated)
        })
        .map_err(|e| value_error_in("heading_deg", &e))?;
    json(&score)
}

/// Heading error against a truth heading (the native half of `raig.score_heading`).
#[pyfunction]
pub(crate) fn score_heading_json(
    estimate_deg: PyReadonlyArray1<'_, f64>,
    truth_deg: PyReadonlyArray1<'_, f64>,
) -> PyResult<String> {
    let score = score_heading(
        slice(&estimate_deg, "estimate_deg")?,
        slice(&truth_deg, "truth_deg")?,
    )
    .map_err(|e| value_error_in("estimate_deg", &e))?;
    json(&score)
}
