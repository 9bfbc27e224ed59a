//! The online attitude filter (the native half of `raig.Attitude`): an attitude filter (`6d`
//! or one from TOML) on fused body rates and the specific force, pushed a frame at a time
//! through the `AttitudeRun` that `raig filter --attitude` runs, so the same frames give the
//! same estimates.

use std::sync::Mutex;

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use raig_core::RateSampling;
use raig_core::config::{AttitudeConfig, apply_overrides, from_toml_str};
use raig_fuse::AttitudeRun;

use crate::convert::{overrides_from, sampling_from, value_error};

/// The running attitude filter and the last frame's time.
struct Running {
    run: AttitudeRun,
    last_t_s: Option<f64>,
}

/// The attitude filter (the native half of `raig.Attitude`).
#[pyclass(module = "raig._raig", name = "NativeAttitude")]
pub(crate) struct NativeAttitude {
    running: Mutex<Running>,
}

fn finite3(name: &str, v: [f64; 3]) -> PyResult<()> {
    match v.iter().find(|x| !x.is_finite()) {
        Some(x) => Err(PyValueError::new_err(format!(
            "{name}: expected three finite numbers, found {x}"
        ))),
        None => Ok(()),
    }
}

#[pymethods]
impl NativeAttitude {
    /// The filter `name` (a registered attitude filter) or of `config_toml`, with `overrides`,
    /// for frames `sample_period_s` apart integrated with `sampling`, started level at rest on
    /// `initial_force_mps2` (the calibration's mean specific force, body x, y, z), for gyros
    /// of full scale `full_scale_dps` (body x, y, z, deg/s; `None`: not known).
    #[new]
    #[pyo3(signature = (name, config_toml, config_origin, overrides, sample_period_s, sampling, initial_force_mps2, full_scale_dps=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        name: Option<&str>,
        config_toml: Option<&str>,
        config_origin: &str,
        overrides: Option<&Bound<'_, PyDict>>,
        sample_period_s: f64,
        sampling: &str,
        initial_force_mps2: [f64; 3],
        full_scale_dps: Option<[f64; 3]>,
    ) -> PyResult<Self> {
        let config: Box<dyn AttitudeConfig> = match (name, config_toml) {
            (_, Some(text)) => from_toml_str(text, config_origin).map_err(|e| value_error(&e))?,
            (Some(name), None) => {
                raig_fuse::registry::attitude_config(name).map_err(PyValueError::new_err)?
            }
            (None, None) => {
                return Err(PyValueError::new_err(
                    "filter: give an attitude filter's name (\"6d\") or a config",
                ));
            }
        };
        let config =
            apply_overrides(&config, &overrides_from(overrides)?).map_err(|e| value_error(&e))?;
        if !(sample_period_s.is_finite() && sample_period_s > 0.0) {
            return Err(PyValueError::new_err(format!(
                "sample_period_s: expected a positive number of seconds, found {sample_period_s}"
            )));
        }
        finite3("initial_force_mps2", initial_force_mps2)?;
        if let Some(f) =
            full_scale_dps.and_then(|f| f.into_iter().find(|v| !(v.is_finite() && *v > 0.0)))
        {
            return Err(PyValueError::new_err(format!(
                "full_scale_dps: expected positive finite rates in deg/s, found {f}"
            )));
        }
        let sampling: RateSampling = sampling_from(sampling)?;
        let run = AttitudeRun::new(
            config.as_ref(),
            sample_period_s,
            sampling,
            initial_force_mps2,
            full_scale_dps.map_or([None; 3], |f| f.map(Some)),
        )
        .map_err(|e| value_error(&e))?;
        Ok(Self {
            running: Mutex::new(Running {
                run,
                last_t_s: None,
            }),
        })
    }

    /// The frame at `t` s: fused body rates (deg/s) and specific force (m/s^2, body x, y,
    /// z). Returns `(q_wxyz, bias_dps, rest, accel_used)`.
    fn push(
        &self,
        t: f64,
        rate_dps: [f64; 3],
        specific_force_mps2: [f64; 3],
    ) -> PyResult<([f64; 4], [f64; 3], bool, bool)> {
        finite3("rate_dps", rate_dps)?;
        let mut running = self
            .running
            .lock()
            .map_err(|_| PyValueError::new_err("the attitude filter failed in another thread"))?;
        if !t.is_finite() || running.last_t_s.is_some_and(|p| t < p) {
            return Err(PyValueError::new_err(format!(
                "t: expected a finite time not before the last frame's ({:?} s), found {t}",
                running.last_t_s
            )));
        }
        running.last_t_s = Some(t);
        let e = running.run.push(t, rate_dps, specific_force_mps2);
        Ok((e.q, e.bias_dps, e.rest, e.accel_used))
    }

    /// The filter's registered name.
    #[getter]
    fn name(&self) -> PyResult<String> {
        let running = self
            .running
            .lock()
            .map_err(|_| PyValueError::new_err("the attitude filter failed in another thread"))?;
        Ok(running.run.name().to_string())
    }
}
