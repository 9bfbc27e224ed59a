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

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use raig_core::{Recording, RecordingColumns, Seconds};
use raig_fuse::FilterChoice;

mod allan;
mod attitude;
mod convert;
mod filter;
mod score;

use allan::{allan_native, noise_terms_json};
use convert::*;
use filter::{NativeFilter, filter_batch};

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
        ..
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

/// Body axes of an array read from a ROS 2 bag (the native half of `raig.read_bag`): the
/// IMU topics of `array_toml` (an array file's text whose IMUs name topics) read from the
/// bag at `path` and rotated into the body frame. Per axis `rates_dps` (frames, IMUs),
/// `gyro_names`, `t_s` (seconds after the first frame's stamp) and `start_stamp_ns`.
#[pyfunction]
#[pyo3(signature = (path, array_toml, axes))]
fn read_bag_native<'py>(
    py: Python<'py>,
    path: std::path::PathBuf,
    array_toml: &str,
    axes: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let axes = raig_core::attitude::Axis::parse_list(axes)
        .map_err(|e| PyValueError::new_err(format!("axes: {e}")))?;
    let description = raig_io::ArrayDescription::from_toml(array_toml, "array")
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    let (start_stamp_ns, out_axes) = py.detach(|| -> PyResult<(i64, Vec<Recording>)> {
        let (raw, report) = raig_io::bag::read_bag(&path, &description, "array")
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        let axes = description
            .body_axes_of(&raw, &axes, "array")
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok((report.start_stamp_ns, axes))
    })?;
    let out = PyDict::new(py);
    for (axis, recording) in axes.iter().zip(out_axes) {
        let (frames, k) = (recording.len(), recording.n_gyros());
        let names = recording.gyro_names().to_vec();
        let RecordingColumns {
            time_s, rates_dps, ..
        } = recording.into_columns();
        let rates = Array2::from_shape_vec((frames, k), rates_dps)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        let entry = PyDict::new(py);
        entry.set_item("rates_dps", rates.into_pyarray(py))?;
        entry.set_item("gyro_names", names)?;
        entry.set_item("t_s", time_s.into_pyarray(py))?;
        entry.set_item("start_stamp_ns", start_stamp_ns)?;
        out.set_item(axis.name(), entry)?;
    }
    Ok(out)
}

/// The accelerometers of an array (the native half of `raig.specific_force`): `block`
/// (frames, columns) holds the columns named `columns`; `array_toml` is an array file's text.
/// Returns the IMUs with an accelerometer, per IMU its body-frame specific force (IMUs,
/// frames, 3) and their mean (frames, 3), m/s^2.
#[pyfunction]
#[pyo3(signature = (block, columns, array_toml))]
fn specific_force_native<'py>(
    py: Python<'py>,
    block: PyReadonlyArray2<'py, f64>,
    columns: Vec<String>,
    array_toml: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let (slice, n) = rates_slice(&block, "block")?;
    if columns.len() != n {
        return Err(PyValueError::new_err(format!(
            "columns: expected {n} names (one per column of block), found {}",
            columns.len()
        )));
    }
    let description = raig_io::ArrayDescription::from_toml(array_toml, "array")
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    let frames = block.shape()[0];
    let force = py.detach(|| -> PyResult<raig_io::SpecificForce> {
        // Frame indices stand in for times: the rotation does not look at them.
        let time_s: Vec<f64> = (0..frames).map(|k| k as f64).collect();
        let recording = recording_named(slice, columns, &time_s, "block")?;
        description
            .specific_force_of(&recording, "array")
            .map_err(|e| PyValueError::new_err(e.to_string()))
    })?;
    let imus = force.imus.len();
    let per_imu: Vec<f64> = force
        .per_imu_mps2
        .iter()
        .flatten()
        .flatten()
        .copied()
        .collect();
    let per_imu = numpy::ndarray::Array3::from_shape_vec((imus, frames, 3), per_imu)
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    let mean: Vec<f64> = force.mean_mps2.iter().flatten().copied().collect();
    let mean = Array2::from_shape_vec((frames, 3), mean)
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    let out = PyDict::new(py);
    out.set_item("imus", force.imus)?;
    out.set_item("per_imu_mps2", per_imu.into_pyarray(py))?;
    out.set_item("mean_mps2", mean.into_pyarray(py))?;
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

/// Train a learned motion model from a truth rate (deg/s, one value per frame,
/// `sample_period_s` apart) on the default grid; the model file's JSON (what `raig
/// train-motion` writes), its sample period stored.
#[pyfunction]
#[pyo3(signature = (truth_rate_dps, sample_period_s, bin_dps, kernel_dps, exact_zero, trained_from))]
fn train_motion_json(
    py: Python<'_>,
    truth_rate_dps: numpy::PyReadonlyArray1<'_, f64>,
    sample_period_s: f64,
    bin_dps: f64,
    kernel_dps: f64,
    exact_zero: bool,
    trained_from: &str,
) -> PyResult<String> {
    let truth = truth_rate_dps.as_slice().map_err(|_| {
        PyValueError::new_err("truth_rate_dps: expected a C-contiguous float64 array")
    })?;
    if let Some(k) = truth.iter().position(|v| !v.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "truth_rate_dps: sample {k}: expected a finite rate in deg/s, found {}",
            truth[k]
        )));
    }
    py.detach(|| {
        let model = raig_models::LearnedMotion::train_with(
            truth,
            sample_period_s,
            raig_core::RateGrid::default(),
            bin_dps,
            kernel_dps,
            exact_zero,
            trained_from,
        )
        .map_err(|e| value_error(&e))?;
        model.to_json().map_err(|e| value_error(&e))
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
    m.add_function(wrap_pyfunction!(read_bag_native, m)?)?;
    m.add_function(wrap_pyfunction!(specific_force_native, m)?)?;
    #[cfg(feature = "lab")]
    m.add_function(wrap_pyfunction!(run_experiment_json, m)?)?;
    m.add_function(wrap_pyfunction!(filter_names, m)?)?;
    m.add_function(wrap_pyfunction!(train_motion_json, m)?)?;
    m.add_function(wrap_pyfunction!(toml_from_json, m)?)?;
    m.add_function(wrap_pyfunction!(filter_config_toml, m)?)?;
    m.add_function(wrap_pyfunction!(score::score_orientation_json, m)?)?;
    m.add_function(wrap_pyfunction!(score::score_gravity_json, m)?)?;
    m.add_function(wrap_pyfunction!(score::score_rest_drift_json, m)?)?;
    m.add_function(wrap_pyfunction!(score::score_heading_json, m)?)?;
    m.add_class::<NativeFilter>()?;
    m.add_class::<attitude::NativeAttitude>()?;
    Ok(())
}
