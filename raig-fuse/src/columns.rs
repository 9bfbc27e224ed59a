//! The tables a fused run writes: `raig filter`'s columns (`t_s`, `rate_dps`, `heading_deg`,
//! `rate_std_dps`) and a multi-axis run's body rates, per-axis angles and attitude (the rates
//! integrated, or an attitude filter's estimate with its residual biases and rests).

use raig_core::attitude::{Axis, Quaternion, integrate_attitude, rpy_deg};
use raig_core::{AttitudeEstimate, RateSampling};
use raig_filters::FilterOutput;

use crate::prepare::FuseError;

/// The output columns `raig filter` writes, in order: `t_s`, `rate_dps`, `heading_deg` and,
/// when the filter reports one at every step, `rate_std_dps`.
pub fn output_columns(output: &FilterOutput) -> (Vec<&'static str>, Vec<&[f64]>) {
    let names = output_column_names(output.rate_std_dps.is_some());
    let mut columns: Vec<&[f64]> = vec![&output.time_s, &output.rate_dps, &output.heading_deg];
    if let Some(std) = &output.rate_std_dps {
        columns.push(std);
    }
    (names, columns)
}

/// The names of [`output_columns`] (and of a streamed one-axis run's rows), in order.
pub fn output_column_names(with_std: bool) -> Vec<&'static str> {
    let mut names = vec!["t_s", "rate_dps", "heading_deg"];
    if with_std {
        names.push("rate_std_dps");
    }
    names
}

/// The columns of a multi-axis `raig filter`, in order (the one home of the layout): `t_s`,
/// then per axis `rate_{a}_dps`, `rate_std_{a}_dps` (where its filter has one) and
/// `angle_{a}_deg` (its rate integrated alone), and with all three axes the attitude `q_w,
/// q_x, q_y, q_z` and `roll_deg, pitch_deg, yaw_deg`; with an attitude filter
/// (`attitude_filter`) those are its estimate, followed by its residual biases `bias_x_dps,
/// bias_y_dps, bias_z_dps` and `rest` (1 where it takes the body to be at rest, else 0).
pub fn axes_column_names(axes: &[Axis], with_std: &[bool], attitude_filter: bool) -> Vec<String> {
    let mut names = vec!["t_s".to_string()];
    for (axis, &std) in axes.iter().zip(with_std) {
        names.push(format!("rate_{axis}_dps"));
        if std {
            names.push(format!("rate_std_{axis}_dps"));
        }
        names.push(format!("angle_{axis}_deg"));
    }
    if has_all_axes(axes) {
        names.extend(
            [
                "q_w",
                "q_x",
                "q_y",
                "q_z",
                "roll_deg",
                "pitch_deg",
                "yaw_deg",
            ]
            .map(String::from),
        );
        if attitude_filter {
            names.extend(["bias_x_dps", "bias_y_dps", "bias_z_dps", "rest"].map(String::from));
        }
    }
    names
}

/// The attitude part of a multi-axis row: the rates integrated, or an attitude filter's.
#[derive(Clone, Copy, Debug)]
pub(crate) enum RowAttitude {
    /// The body rates integrated (gyros only).
    Integrated(Quaternion),
    /// An attitude filter's estimate.
    Filtered(AttitudeEstimate),
}

pub(crate) fn has_all_axes(axes: &[Axis]) -> bool {
    Axis::ALL.iter().all(|a| axes.contains(a))
}

/// One multi-axis row in [`axes_column_names`]' order into `row` (cleared first): the time,
/// per axis (rate, std where it has one, angle), and the attitude where given.
pub(crate) fn axes_row(
    row: &mut Vec<f64>,
    time_s: f64,
    per_axis: &[(f64, Option<f64>, f64)],
    attitude: Option<RowAttitude>,
) {
    row.clear();
    row.push(time_s);
    for &(rate, std, angle) in per_axis {
        row.push(rate);
        row.extend(std);
        row.push(angle);
    }
    match attitude {
        Some(RowAttitude::Integrated(q)) => {
            row.extend(q);
            row.extend(rpy_deg(q));
        }
        Some(RowAttitude::Filtered(e)) => {
            row.extend(e.q);
            row.extend(rpy_deg(e.q));
            row.extend(e.bias_dps);
            row.push(if e.rest { 1.0 } else { 0.0 });
        }
        None => {}
    }
}

/// The columns of a multi-axis `raig filter` ([`axes_column_names`]) from each axis's output:
/// the attitude is the exact quaternion exponential per step, identity at the first frame, or
/// where given an attitude filter's estimates (one per frame, from [`crate::run_attitude`]).
pub fn axes_columns(
    outputs: &[(Axis, FilterOutput)],
    sampling: RateSampling,
    filtered: Option<&[AttitudeEstimate]>,
) -> Result<Vec<(String, Vec<f64>)>, FuseError> {
    let Some((_, first)) = outputs.first() else {
        return Ok(Vec::new());
    };
    if let Some((axis, _)) = outputs.iter().find(|(_, o)| o.time_s != first.time_s) {
        return Err(FuseError::AxisFrames {
            axis: *axis,
            frames: outputs.iter().map(|(_, o)| o.time_s.len()).collect(),
        });
    }
    let axes: Vec<Axis> = outputs.iter().map(|(a, _)| *a).collect();
    let with_std: Vec<bool> = outputs
        .iter()
        .map(|(_, o)| o.rate_std_dps.is_some())
        .collect();
    let filtered = filtered.filter(|_| has_all_axes(&axes));
    let names = axes_column_names(&axes, &with_std, filtered.is_some());
    let rate = |axis: Axis| {
        outputs
            .iter()
            .find(|(a, _)| *a == axis)
            .map(|(_, o)| o.rate_dps.as_slice())
    };
    let attitude = match (rate(Axis::X), rate(Axis::Y), rate(Axis::Z), filtered) {
        (_, _, _, Some(estimates)) => {
            if estimates.len() != first.time_s.len() {
                return Err(FuseError::AttitudeFrames {
                    estimates: estimates.len(),
                    frames: first.time_s.len(),
                });
            }
            None
        }
        (Some(x), Some(y), Some(z), None) => {
            Some(integrate_attitude(&first.time_s, [x, y, z], sampling))
        }
        _ => None,
    };
    let mut columns = vec![Vec::with_capacity(first.time_s.len()); names.len()];
    let mut row = Vec::with_capacity(names.len());
    let mut per_axis = Vec::with_capacity(outputs.len());
    for (k, &t) in first.time_s.iter().enumerate() {
        per_axis.clear();
        per_axis.extend(outputs.iter().map(|(_, o)| {
            (
                o.rate_dps[k],
                o.rate_std_dps.as_ref().map(|s| s[k]),
                o.heading_deg[k],
            )
        }));
        let at = match (&attitude, filtered) {
            (_, Some(e)) => Some(RowAttitude::Filtered(e[k])),
            (Some(q), None) => Some(RowAttitude::Integrated(q[k])),
            (None, None) => None,
        };
        axes_row(&mut row, t, &per_axis, at);
        for (column, &v) in columns.iter_mut().zip(&row) {
            column.push(v);
        }
    }
    Ok(names.into_iter().zip(columns).collect())
}
