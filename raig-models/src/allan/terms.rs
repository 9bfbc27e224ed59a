//! IEEE Std 952 noise terms from an Allan-deviation curve, two ways: read off the curve (a line
//! of the term's slope fitted over the taus where the curve has that slope, evaluated at the
//! term's reading tau), and a weighted non-negative least-squares fit of the five-term model
//! `sigma^2 = 3Q^2/tau^2 + N^2/tau + (2 ln2/pi) B^2 + K^2 tau/3 + R^2 tau^2/2`.
//! Units: Q in deg, N in deg/sqrt(h), B in deg/h, K in deg/h/sqrt(h), R in deg/h^2; plus the
//! continuous-time Kalibr parameters.

use faer::Mat;
use faer::linalg::solvers::SolveLstsqCore;
use serde::Serialize;

use super::deviation::AllanCurve;

pub use raig_core::units::FLICKER_FLOOR;
use raig_core::units::{
    RRW_FACTOR, SECONDS_PER_HOUR as HOUR, arw_deg_per_sqrt_h, arw_density_dps_per_sqrt_hz,
    bias_instability_deg_per_h, deg_per_h, rrw_deg_per_h_per_sqrt_h, rrw_dps_per_sqrt_s,
};

/// A slope counts as a term's own when within this of the term's slope.
pub const SLOPE_TOLERANCE: f64 = 0.12;

/// One term read off the curve.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ReadOffTerm {
    /// The value, in the unit named by the field holding it.
    pub value: f64,
    /// The tau range whose points the line was fitted to, s.
    pub tau_range_s: (f64, f64),
    /// Points in that range.
    pub points: usize,
}

/// Terms fitted by weighted least squares (non-negative coefficients; a term the data does not
/// support comes out 0).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FittedTerms {
    /// Quantization noise Q, deg.
    pub quantization_deg: f64,
    /// Angle random walk N, deg/sqrt(h).
    pub arw_deg_per_sqrt_h: f64,
    /// Bias instability B, deg/h.
    pub bias_instability_deg_per_h: f64,
    /// Rate random walk K, deg/h/sqrt(h).
    pub rrw_deg_per_h_per_sqrt_h: f64,
    /// Rate ramp R, deg/h^2.
    pub rate_ramp_deg_per_h2: f64,
    /// The tau range fitted, s.
    pub tau_range_s: (f64, f64),
    /// RMS of the weighted relative residuals (about 1 for a good fit).
    pub weighted_rms_residual: f64,
}

impl FittedTerms {
    /// The fitted model's Allan deviation at `tau_s`, deg/s.
    pub fn sigma_dps(&self, tau_s: f64) -> f64 {
        let c = [
            self.quantization_deg.powi(2),
            arw_density_dps_per_sqrt_hz(self.arw_deg_per_sqrt_h).powi(2),
            raig_core::units::dps_from_deg_per_h(self.bias_instability_deg_per_h).powi(2),
            rrw_dps_per_sqrt_s(self.rrw_deg_per_h_per_sqrt_h).powi(2),
            (self.rate_ramp_deg_per_h2 / (HOUR * HOUR)).powi(2),
        ];
        basis(tau_s)
            .iter()
            .zip(c)
            .map(|(f, c)| f * c)
            .sum::<f64>()
            .sqrt()
    }
}

/// The continuous-time parameters Kalibr's `imu.yaml` takes for a gyroscope.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct KalibrImu {
    /// White-noise density, rad/s/sqrt(Hz) (the angle random walk).
    pub gyroscope_noise_density: f64,
    /// Bias random-walk density, rad/s^2/sqrt(Hz) (the rate random walk).
    pub gyroscope_random_walk: f64,
    /// Sample rate, Hz.
    pub update_rate: f64,
}

impl KalibrImu {
    /// The `imu.yaml` text (gyroscope part, and the rate). Accelerometer fields are left for the
    /// user, with a comment saying so.
    pub fn to_yaml(&self, source: &str) -> String {
        format!(
            "# Kalibr IMU noise parameters for the gyroscope, from raig's Allan analysis of {source}.\n\
             # gyroscope_noise_density: angle random walk; gyroscope_random_walk: rate random walk.\n\
             # Accelerometer parameters are not estimated by raig; fill them in from your own analysis.\n\
             gyroscope_noise_density: {:e}   # [ rad / s / sqrt(Hz) ]\n\
             gyroscope_random_walk: {:e}     # [ rad / s^2 / sqrt(Hz) ]\n\
             update_rate: {}                  # [ Hz ]\n",
            self.gyroscope_noise_density, self.gyroscope_random_walk, self.update_rate
        )
    }
}

/// The taus a noise-term read-off uses for a requested set: octave spacing is too sparse to
/// fit the slopes, so it becomes 10 log-spaced points per decade; any other set is kept.
/// (`raig noise` and the Python package's `raig.noise_terms`.)
pub fn noise_taus(requested: &super::TauSet) -> super::TauSet {
    match requested {
        super::TauSet::Octave => super::TauSet::LogPerDecade(10),
        other => other.clone(),
    }
}

/// The paper's two headline figures of one gyro (Fig. 5): the angle random walk read as the
/// overlapping Allan deviation at tau = 1 s, and the bias stability as the curve's minimum.
/// The one definition `raig noise`, `raig scaling`, the reproduction and the tests use.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PaperFigures {
    /// OADEV at tau = 1 s, deg/sqrt(h) (None when the curve has no 1-s point).
    pub arw_deg_per_sqrt_h: Option<f64>,
    /// The curve's minimum, deg/h.
    pub bias_stability_deg_per_h: f64,
    /// Tau of the minimum, s.
    pub tau_at_minimum_s: f64,
}

/// The curve the paper's figures are read from: the overlapping Allan deviation of `rates_dps`
/// (sampled every `tau0_s`) at 10 taus per decade, 1-sigma intervals.
pub fn paper_curve(rates_dps: &[f64], tau0_s: f64) -> Result<AllanCurve, super::AllanError> {
    AllanCurve::compute(
        &super::Phase::from_rates(rates_dps, tau0_s)?,
        super::Deviation::Oadev,
        &super::TauSet::LogPerDecade(10),
        super::ONE_SIGMA,
    )
}

/// [`PaperFigures`] of a curve (None when it is empty).
pub fn paper_figures(curve: &AllanCurve) -> Option<PaperFigures> {
    let minimum = curve.minimum()?;
    Some(PaperFigures {
        arw_deg_per_sqrt_h: curve.at_tau(1.0).map(arw_deg_per_sqrt_h),
        bias_stability_deg_per_h: deg_per_h(minimum.dev_dps),
        tau_at_minimum_s: minimum.tau_s,
    })
}

/// Every noise term of one curve.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct NoiseReport {
    /// Quantization noise Q, deg (slope -1, read at tau = sqrt(3)).
    pub quantization_deg: Option<ReadOffTerm>,
    /// Angle random walk N, deg/sqrt(h) (slope -1/2, read at tau = 1 s).
    pub arw_deg_per_sqrt_h: Option<ReadOffTerm>,
    /// Bias instability B = floor / 0.664, deg/h.
    pub bias_instability_deg_per_h: ReadOffTerm,
    /// Bias stability: the Allan-deviation minimum itself, deg/h (the paper's "bias stability").
    pub bias_stability_deg_per_h: f64,
    /// Tau of the minimum, s: the averaging period for bias calibration.
    pub tau_at_minimum_s: f64,
    /// Whether the curve turns up after its minimum (otherwise the floor is not reached and
    /// the minimum is an upper bound on the floor).
    pub floor_reached: bool,
    /// The deviation at tau = 1 s itself, deg/sqrt(h) (the paper's ARW read-off).
    pub adev_at_1s_deg_per_sqrt_h: Option<f64>,
    /// Rate random walk K, deg/h/sqrt(h) (slope +1/2, read at tau = 3 s).
    pub rrw_deg_per_h_per_sqrt_h: Option<ReadOffTerm>,
    /// Rate ramp R, deg/h^2 (slope +1, read at tau = sqrt(2)).
    pub rate_ramp_deg_per_h2: Option<ReadOffTerm>,
    /// The five-term fit, when the curve has at least five points.
    pub fit: Option<FittedTerms>,
    /// Continuous-time parameters for Kalibr (from the fit where available, else the read-off).
    pub kalibr: KalibrImu,
}

/// Fit a line of slope `slope` in log-log over the longest run of points whose local slope is
/// within [`SLOPE_TOLERANCE`] of it, and evaluate it at `tau_read`.
fn read_off(curve: &AllanCurve, slope: f64, tau_read: f64) -> Option<ReadOffTerm> {
    let p = &curve.points;
    if p.len() < 2 {
        return None;
    }
    let seg = |i: usize| {
        (p[i + 1].dev_dps.ln() - p[i].dev_dps.ln()) / (p[i + 1].tau_s.ln() - p[i].tau_s.ln())
    };
    // A point belongs when a neighbouring segment on each side it has is within tolerance.
    let ok = |i: usize| {
        let left = (i > 0).then(|| seg(i - 1));
        let right = (i + 1 < p.len()).then(|| seg(i));
        let near = |s: f64| (s - slope).abs() <= SLOPE_TOLERANCE;
        match (left, right) {
            (Some(l), Some(r)) => near(l) || near(r),
            (Some(l), None) => near(l),
            (None, Some(r)) => near(r),
            (None, None) => false,
        }
    };
    let mut best: Option<(usize, usize)> = None;
    let mut i = 0;
    while i < p.len() {
        if ok(i) {
            let start = i;
            while i < p.len() && ok(i) {
                i += 1;
            }
            if best.is_none_or(|(s, e)| i - start > e - s) {
                best = Some((start, i));
            }
        } else {
            i += 1;
        }
    }
    let (start, end) = best?;
    if end - start < 2 {
        return None;
    }
    let points = &p[start..end];
    let intercept = points
        .iter()
        .map(|q| q.dev_dps.ln() - slope * q.tau_s.ln())
        .sum::<f64>()
        / points.len() as f64;
    Some(ReadOffTerm {
        value: (intercept + slope * tau_read.ln()).exp(),
        tau_range_s: (points[0].tau_s, points[points.len() - 1].tau_s),
        points: points.len(),
    })
}

fn scaled(term: Option<ReadOffTerm>, factor: f64) -> Option<ReadOffTerm> {
    term.map(|t| ReadOffTerm {
        value: t.value * factor,
        ..t
    })
}

/// Relative model error assumed in the fit's weights (5% in sigma^2).
pub const MODEL_ERROR: f64 = 0.05;

/// The basis of the five-term model of sigma^2 at `tau`.
fn basis(tau: f64) -> [f64; 5] {
    [
        3.0 / (tau * tau),
        1.0 / tau,
        FLICKER_FLOOR * FLICKER_FLOOR,
        tau / 3.0,
        tau * tau / 2.0,
    ]
}

/// Weighted non-negative least squares of the five-term model, exactly: every subset of
/// active terms is solved (32 small least-squares problems by QR) and the best feasible one
/// kept. Weights: each sigma^2 has relative variance 2/edf plus [`MODEL_ERROR`] squared.
fn fit_five_terms(curve: &AllanCurve) -> Option<FittedTerms> {
    let p = &curve.points;
    if p.len() < 5 {
        return None;
    }
    let rows = p.len();
    // Rows scaled to relative residuals over their standard error: sampling (2/edf) plus a
    // model-error floor, since real curves are not exactly the five-term shape.
    let row_weight: Vec<f64> = p
        .iter()
        .map(|q| 1.0 / ((2.0 / q.edf + MODEL_ERROR * MODEL_ERROR).sqrt() * q.dev_dps * q.dev_dps))
        .collect();
    let a_full = Mat::<f64>::from_fn(rows, 5, |i, k| basis(p[i].tau_s)[k] * row_weight[i]);
    let b_full: Vec<f64> = p
        .iter()
        .zip(&row_weight)
        .map(|(q, w)| q.dev_dps * q.dev_dps * w)
        .collect();
    // Column scales for conditioning (the basis spans many decades).
    let col_scale: Vec<f64> = (0..5)
        .map(|k| {
            let n = (0..rows)
                .map(|i| a_full[(i, k)].powi(2))
                .sum::<f64>()
                .sqrt();
            if n > 0.0 { n } else { 1.0 }
        })
        .collect();

    let mut best: Option<([f64; 5], f64)> = None;
    for subset in 1u32..32 {
        let cols: Vec<usize> = (0..5).filter(|k| subset & (1 << k) != 0).collect();
        if cols.len() > rows {
            continue;
        }
        let a = Mat::<f64>::from_fn(rows, cols.len(), |i, j| {
            a_full[(i, cols[j])] / col_scale[cols[j]]
        });
        let mut rhs = Mat::<f64>::from_fn(rows, 1, |i, _| b_full[i]);
        a.qr()
            .solve_lstsq_in_place_with_conj(faer::Conj::No, rhs.as_mut());
        let mut coef = [0.0; 5];
        let mut feasible = true;
        for (j, &k) in cols.iter().enumerate() {
            let c = rhs[(j, 0)] / col_scale[k];
            if !(c.is_finite() && c >= 0.0) {
                feasible = false;
            }
            coef[k] = c;
        }
        if !feasible {
            continue;
        }
        let residual: f64 = (0..rows)
            .map(|i| {
                let model: f64 = (0..5).map(|k| a_full[(i, k)] * coef[k]).sum();
                (model - b_full[i]).powi(2)
            })
            .sum();
        if best.is_none_or(|(_, r)| residual < r) {
            best = Some((coef, residual));
        }
    }
    let (c, residual) = best?;
    Some(FittedTerms {
        quantization_deg: c[0].sqrt(),
        arw_deg_per_sqrt_h: arw_deg_per_sqrt_h(c[1].sqrt()),
        bias_instability_deg_per_h: deg_per_h(c[2].sqrt()),
        rrw_deg_per_h_per_sqrt_h: rrw_deg_per_h_per_sqrt_h(c[3].sqrt()),
        rate_ramp_deg_per_h2: c[4].sqrt() * HOUR * HOUR,
        tau_range_s: (p[0].tau_s, p[rows - 1].tau_s),
        weighted_rms_residual: (residual / rows as f64).sqrt(),
    })
}

/// All noise terms of an Allan-deviation curve (deg/s), with the Kalibr parameters.
pub fn noise_report(curve: &AllanCurve) -> Option<NoiseReport> {
    let paper = paper_figures(curve)?;
    let minimum = curve.minimum()?;
    let last = curve.points.last()?;
    let floor_reached = minimum.tau_s < last.tau_s;
    let quantization = read_off(curve, -1.0, 3f64.sqrt());
    let arw = read_off(curve, -0.5, 1.0);
    let rrw = read_off(curve, 0.5, 3.0);
    let ramp = read_off(curve, 1.0, 2f64.sqrt());
    let fit = fit_five_terms(curve);
    let deg_to_rad = std::f64::consts::PI / 180.0;
    // N in deg/sqrt(s) is the density in deg/s/sqrt(Hz); K in deg/s/sqrt(s) likewise.
    let (n_deg_sqrt_s, k_deg_s_sqrt_s) = match &fit {
        Some(f) => (
            arw_density_dps_per_sqrt_hz(f.arw_deg_per_sqrt_h),
            rrw_dps_per_sqrt_s(f.rrw_deg_per_h_per_sqrt_h),
        ),
        None => (
            arw.as_ref().map_or(0.0, |t| t.value),
            rrw.as_ref().map_or(0.0, |t| t.value),
        ),
    };
    Some(NoiseReport {
        quantization_deg: quantization,
        arw_deg_per_sqrt_h: scaled(arw, raig_core::units::SQRT_SECONDS_PER_SQRT_HOUR),
        bias_instability_deg_per_h: ReadOffTerm {
            value: bias_instability_deg_per_h(minimum.dev_dps),
            tau_range_s: (minimum.tau_s, minimum.tau_s),
            points: 1,
        },
        bias_stability_deg_per_h: paper.bias_stability_deg_per_h,
        tau_at_minimum_s: paper.tau_at_minimum_s,
        floor_reached,
        adev_at_1s_deg_per_sqrt_h: paper.arw_deg_per_sqrt_h,
        rrw_deg_per_h_per_sqrt_h: scaled(rrw, RRW_FACTOR),
        rate_ramp_deg_per_h2: scaled(ramp, HOUR * HOUR),
        fit,
        kalibr: KalibrImu {
            gyroscope_noise_density: n_deg_sqrt_s * deg_to_rad,
            gyroscope_random_walk: k_deg_s_sqrt_s * deg_to_rad,
            update_rate: 1.0 / curve.tau0_s,
        },
    })
}
