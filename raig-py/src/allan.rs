//! Allan deviations and IEEE-952 noise terms from Python (`raig_models::allan`).

use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use raig_models::allan::{AllanCurve, Deviation, ONE_SIGMA, Phase, TauSet, noise_report};

use crate::convert::*;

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
pub(crate) fn allan_native<'py>(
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
pub(crate) fn noise_terms_json(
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
