//! Allan-family deviations from rate or angle data, each tau in O(N) without allocating N
//! values per tau: the angle (phase) series is formed once by a cumulative sum, and every
//! deviation is a sum over its finite differences. Taus run in parallel (rayon); each tau is
//! summed in a fixed order, so results do not depend on the thread count.

use std::fmt;
use std::str::FromStr;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::edf::{alpha_from_slope, edf_table5, interval};

pub use super::kernels::ANGLE_CHUNK;
use super::kernels::*;

/// The fewest terms behind a reported value. Taus with fewer are skipped and listed.
pub const MIN_TERMS: usize = 2;

/// The fewest independent averaging intervals (record length / tau) a point needs to count for
/// the curve's minimum: with fewer, its uncertainty (EDF of order N/m for white, flicker and
/// random-walk FM) is too large to define a floor.
pub const MIN_FLOOR_INTERVALS: f64 = 20.0;

/// Which deviation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Deviation {
    /// Allan deviation, non-overlapping.
    Adev,
    /// Overlapping Allan deviation (the default everywhere in raig).
    Oadev,
    /// Modified Allan deviation.
    Mdev,
    /// Hadamard deviation, non-overlapping.
    Hdev,
    /// Overlapping Hadamard deviation.
    Ohdev,
}

impl Deviation {
    /// All deviations, in output-column order.
    pub const ALL: [Deviation; 5] = [
        Deviation::Adev,
        Deviation::Oadev,
        Deviation::Mdev,
        Deviation::Hdev,
        Deviation::Ohdev,
    ];

    /// Lower-case name, used as a CSV column (`oadev`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Adev => "adev",
            Self::Oadev => "oadev",
            Self::Mdev => "mdev",
            Self::Hdev => "hdev",
            Self::Ohdev => "ohdev",
        }
    }

    /// Number of terms at averaging factor `m` for `n_phase` angle points (0 when none).
    pub fn n_terms(self, n_phase: usize, m: usize) -> usize {
        if m == 0 {
            return 0;
        }
        let last = n_phase.saturating_sub(1);
        match self {
            Self::Adev if last >= 2 * m => (last - 2 * m) / m + 1,
            Self::Oadev if n_phase >= 2 * m => n_phase - 2 * m,
            Self::Mdev if n_phase + 1 >= 3 * m => n_phase + 1 - 3 * m,
            Self::Hdev if last >= 3 * m => (last - 3 * m) / m + 1,
            Self::Ohdev if n_phase >= 3 * m => n_phase - 3 * m,
            _ => 0,
        }
    }
}

impl fmt::Display for Deviation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Deviation {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Self::ALL
            .into_iter()
            .find(|d| d.name() == s)
            .ok_or_else(|| {
                format!("unknown deviation `{s}`; expected adev, oadev, mdev, hdev or ohdev")
            })
    }
}

/// Which averaging factors `m` (tau = m * tau0) to evaluate.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum TauSet {
    /// 1, 2, 4, 8, ...
    Octave,
    /// 1, 2, 4, 10, 20, 40, 100, ... (Stable32's spacing).
    Decade,
    /// Every factor 1, 2, 3, ...
    All,
    /// N log-spaced factors per decade (distinct integers).
    LogPerDecade(u32),
    /// These factors.
    Factors(Vec<usize>),
}

impl FromStr for TauSet {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "octave" => Ok(Self::Octave),
            "decade" => Ok(Self::Decade),
            "all" => Ok(Self::All),
            other => {
                if let Some(n) = other.strip_prefix("log:") {
                    match n.parse::<u32>() {
                        Ok(n) if n > 0 => Ok(Self::LogPerDecade(n)),
                        _ => Err(format!(
                            "tau set `{other}`: expected log:N with N a positive integer (points per decade)"
                        )),
                    }
                } else {
                    Err(format!(
                        "unknown tau set `{other}`; expected octave, decade, all or log:N"
                    ))
                }
            }
        }
    }
}

impl TauSet {
    /// The factors up to and including `max_m`, ascending and distinct.
    pub fn factors(&self, max_m: usize) -> Vec<usize> {
        let mut out: Vec<usize> = match self {
            Self::Octave => std::iter::successors(Some(1usize), |m| m.checked_mul(2))
                .take_while(|&m| m <= max_m)
                .collect(),
            Self::Decade => {
                let mut v = Vec::new();
                let mut decade = 1usize;
                'outer: loop {
                    for k in [1, 2, 4] {
                        let m = decade * k;
                        if m > max_m {
                            break 'outer;
                        }
                        v.push(m);
                    }
                    decade *= 10;
                }
                v
            }
            Self::All => (1..=max_m).collect(),
            Self::LogPerDecade(n) => {
                let mut v = Vec::new();
                let mut k = 0u32;
                loop {
                    let m = 10f64.powf(f64::from(k) / f64::from(*n)).round() as usize;
                    if m > max_m {
                        break;
                    }
                    v.push(m);
                    k += 1;
                }
                v
            }
            Self::Factors(f) => f.clone(),
        };
        out.sort_unstable();
        out.dedup();
        out.retain(|&m| m >= 1);
        out
    }
}

/// Why a deviation could not be computed.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum AllanError {
    /// No samples.
    #[error("no samples: an Allan deviation needs a record")]
    Empty,
    /// Too few samples for any tau.
    #[error(
        "{samples} samples are too few: {deviation} needs at least {needed} for one tau with {min_terms} terms"
    )]
    TooShort {
        /// Samples given.
        samples: usize,
        /// The deviation asked for.
        deviation: Deviation,
        /// Samples needed.
        needed: usize,
        /// Terms required per tau.
        min_terms: usize,
    },
    /// NaN or infinity in the data.
    #[error("sample {index} is {value}: every sample must be finite")]
    NonFinite {
        /// Index of the sample.
        index: usize,
        /// Its value.
        value: f64,
    },
    /// A sample period that is not positive and finite.
    #[error("sample period {0} s: expected a positive finite period")]
    BadPeriod(f64),
    /// Timestamps too uneven for a fixed sample period.
    #[error(
        "timestamps are not uniform: the step at sample {index} is {step_s} s against a nominal {nominal_s} s ({deviation_pct:.1}% off, tolerance {tolerance_pct}%); Allan deviations need evenly spaced samples"
    )]
    NonUniform {
        /// Index of the first offending step.
        index: usize,
        /// That step, s.
        step_s: f64,
        /// The median step, s.
        nominal_s: f64,
        /// How far off, percent.
        deviation_pct: f64,
        /// Tolerance, percent.
        tolerance_pct: f64,
    },
}

/// Default tolerance on timestamp jitter for [`uniform_sample_period`], as a fraction of the
/// median step.
pub const DEFAULT_JITTER_TOLERANCE: f64 = 0.05;

/// The sample period of `time_s` (its median step), or an error when any step differs from it
/// by more than `tolerance` (a fraction: 0.05 = 5%).
pub fn uniform_sample_period(time_s: &[f64], tolerance: f64) -> Result<f64, AllanError> {
    if time_s.len() < 2 {
        return Err(AllanError::TooShort {
            samples: time_s.len(),
            deviation: Deviation::Oadev,
            needed: 2 * MIN_TERMS + 1,
            min_terms: MIN_TERMS,
        });
    }
    let nominal = raig_core::median_step_s(time_s).unwrap_or(f64::NAN);
    if !(nominal.is_finite() && nominal > 0.0) {
        return Err(AllanError::BadPeriod(nominal));
    }
    for (index, w) in time_s.windows(2).enumerate() {
        let step = w[1] - w[0];
        let off = (step - nominal).abs() / nominal;
        if off.is_nan() || off > tolerance {
            return Err(AllanError::NonUniform {
                index: index + 1,
                step_s: step,
                nominal_s: nominal,
                deviation_pct: off * 100.0,
                tolerance_pct: tolerance * 100.0,
            });
        }
    }
    // Uniform within tolerance: the mean step is the most accurate period (the median of
    // rounded time stamps carries their rounding).
    Ok((time_s[time_s.len() - 1] - time_s[0]) / (time_s.len() - 1) as f64)
}

/// An angle (phase) series, deg, at a fixed sample period: what every deviation is computed
/// from.
#[derive(Clone, Debug, PartialEq)]
pub struct Phase {
    angle_deg: Vec<f64>,
    tau0_s: f64,
}

impl Phase {
    /// From rates (deg/s): the angle is the cumulative sum of `(rate - mean) * tau0`, with a
    /// leading 0 (N rates give N + 1 angles). Removing the mean changes no deviation and keeps
    /// the sum well conditioned.
    pub fn from_rates(rates_dps: &[f64], tau0_s: f64) -> Result<Self, AllanError> {
        let mut buffer = Vec::with_capacity(rates_dps.len() + 1);
        buffer.extend_from_slice(rates_dps);
        Self::from_rates_vec(buffer, tau0_s)
    }

    /// From rates (deg/s) in a buffer the phase may take over: the same angles as
    /// [`Phase::from_rates`] (bit for bit), formed in place, so a long record costs no second
    /// buffer (for 9 million samples, the 72 MB a new buffer costs in page faults alone is
    /// several times the deviation's own work). The angles need one slot more than the rates:
    /// a buffer without spare capacity is grown (and copied) once.
    ///
    /// The record is summed in chunks of [`ANGLE_CHUNK`] rates, in parallel: a first pass finds
    /// each chunk's sum (and any non-finite sample), the mean and so each chunk's starting
    /// angle; a second forms the angles of every chunk from its start. Chunks are fixed, so the
    /// angles do not depend on the thread count.
    pub fn from_rates_vec(mut rates_dps: Vec<f64>, tau0_s: f64) -> Result<Self, AllanError> {
        check_period(tau0_s)?;
        if rates_dps.is_empty() {
            return Err(AllanError::Empty);
        }
        let chunk_sums: Vec<f64> = rates_dps
            .par_chunks(ANGLE_CHUNK)
            .map(|chunk| pulp::Arch::new().dispatch(SumWithFiniteCheck { values: chunk }))
            .collect();
        if chunk_sums.iter().any(|s| s.is_nan()) {
            check_finite(&rates_dps)?;
        }
        let n = rates_dps.len() as f64;
        let mut total = 0.0;
        for s in &chunk_sums {
            total += s;
        }
        if !total.is_finite() {
            // Finite samples (no chunk's probe is NaN) whose sum overflows: a mean that avoids
            // the sum.
            total = rates_dps.iter().map(|r| r / n).sum::<f64>() * n;
        }
        let mean = total / n;
        let mut starts = Vec::with_capacity(chunk_sums.len());
        let mut angle = 0.0;
        for (chunk, s) in rates_dps.chunks(ANGLE_CHUNK).zip(&chunk_sums) {
            starts.push(angle);
            angle += (s - chunk.len() as f64 * mean) * tau0_s;
        }
        // Shift right by one while summing: slot k receives the angle after k rates.
        rates_dps
            .par_chunks_mut(ANGLE_CHUNK)
            .zip(&starts)
            .for_each(|(chunk, &start)| {
                let mut angle = start;
                for slot in chunk.iter_mut() {
                    let rate = std::mem::replace(slot, angle);
                    angle += (rate - mean) * tau0_s;
                }
            });
        rates_dps.push(angle);
        Ok(Self {
            angle_deg: rates_dps,
            tau0_s,
        })
    }

    /// From angles (deg) sampled every `tau0_s`.
    pub fn from_angles(angle_deg: Vec<f64>, tau0_s: f64) -> Result<Self, AllanError> {
        check_period(tau0_s)?;
        check_finite(&angle_deg)?;
        if angle_deg.is_empty() {
            return Err(AllanError::Empty);
        }
        Ok(Self { angle_deg, tau0_s })
    }

    /// Number of angle points.
    pub fn len(&self) -> usize {
        self.angle_deg.len()
    }

    /// Whether there are no points (never, for a constructed `Phase`).
    pub fn is_empty(&self) -> bool {
        self.angle_deg.is_empty()
    }

    /// Sample period, s.
    pub fn tau0_s(&self) -> f64 {
        self.tau0_s
    }

    /// The largest averaging factor with at least [`MIN_TERMS`] terms.
    pub fn max_factor(&self, deviation: Deviation) -> usize {
        let n = self.len();
        let mut m = match deviation {
            Deviation::Adev | Deviation::Oadev => n / 2,
            _ => n / 3 + 1,
        };
        while m > 0 && deviation.n_terms(n, m) < MIN_TERMS {
            m -= 1;
        }
        m
    }

    /// The deviation (deg/s) at averaging factor `m` and its number of terms, or `None` when
    /// there are no terms.
    pub fn deviation(&self, deviation: Deviation, m: usize) -> Option<(f64, usize)> {
        let n_terms = deviation.n_terms(self.len(), m);
        if n_terms == 0 {
            return None;
        }
        let x = &self.angle_deg;
        let mf = m as f64;
        let t0 = self.tau0_s;
        let value = match deviation {
            Deviation::Oadev => {
                let s = sum_sq_second_diff(
                    &x[2 * m..2 * m + n_terms],
                    &x[m..m + n_terms],
                    &x[..n_terms],
                );
                s / (2.0 * n_terms as f64 * mf * mf * t0 * t0)
            }
            Deviation::Adev => {
                let mut s = 0.0;
                for k in 0..n_terms {
                    let i = k * m;
                    let d = x[i + 2 * m] - 2.0 * x[i + m] + x[i];
                    s += d * d;
                }
                s / (2.0 * n_terms as f64 * mf * mf * t0 * t0)
            }
            Deviation::Ohdev => {
                let s = sum_sq_third_diff(
                    &x[3 * m..3 * m + n_terms],
                    &x[2 * m..2 * m + n_terms],
                    &x[m..m + n_terms],
                    &x[..n_terms],
                );
                s / (6.0 * n_terms as f64 * mf * mf * t0 * t0)
            }
            Deviation::Hdev => {
                let mut s = 0.0;
                for k in 0..n_terms {
                    let i = k * m;
                    let d = x[i + 3 * m] - 3.0 * x[i + 2 * m] + 3.0 * x[i + m] - x[i];
                    s += d * d;
                }
                s / (6.0 * n_terms as f64 * mf * mf * t0 * t0)
            }
            Deviation::Mdev => {
                // S_j = sum_{i=j}^{j+m-1} d_i with d_i the second difference at lag m, kept as a
                // running sum: O(N) per tau, no buffer.
                let d = |i: usize| x[i + 2 * m] - 2.0 * x[i + m] + x[i];
                let mut window: f64 = (0..m).map(d).sum();
                let mut s = window * window;
                for j in 1..n_terms {
                    window += d(j + m - 1) - d(j - 1);
                    s += window * window;
                }
                s / (2.0 * n_terms as f64 * mf * mf * mf * mf * t0 * t0)
            }
        };
        Some((value.sqrt(), n_terms))
    }
}

impl Phase {
    /// The deviation (deg/s) and its number of terms at each of `factors` that has terms:
    /// `(m, deviation, terms)` by ascending `m` (factors without terms, and repeats, are left
    /// out). The overlapping Allan deviation takes all factors in one cache-blocked sweep
    /// ([`oadev_sums`]); the others take one pass per factor, factors in parallel.
    pub fn deviations(&self, deviation: Deviation, factors: &[usize]) -> Vec<(usize, f64, usize)> {
        let mut factors = factors.to_vec();
        factors.sort_unstable();
        factors.dedup();
        factors.retain(|&m| deviation.n_terms(self.len(), m) > 0);
        let factors = &factors[..];
        if deviation == Deviation::Oadev {
            let t0 = self.tau0_s;
            let n = self.len();
            return factors
                .iter()
                .zip(oadev_sums(&self.angle_deg, factors))
                .map(|(&m, s)| {
                    let n_terms = deviation.n_terms(n, m);
                    let mf = m as f64;
                    let var = s / (2.0 * n_terms as f64 * mf * mf * t0 * t0);
                    (m, var.sqrt(), n_terms)
                })
                .collect();
        }
        factors
            .par_iter()
            .map(|&m| {
                let (dev, n) = self
                    .deviation(deviation, m)
                    .expect("factors passed to `deviations` have terms");
                (m, dev, n)
            })
            .collect()
    }
}

fn check_period(tau0_s: f64) -> Result<(), AllanError> {
    if tau0_s.is_finite() && tau0_s > 0.0 {
        Ok(())
    } else {
        Err(AllanError::BadPeriod(tau0_s))
    }
}

fn check_finite(values: &[f64]) -> Result<(), AllanError> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(AllanError::NonFinite {
            index,
            value: values[index],
        }),
        None => Ok(()),
    }
}

/// One value of a deviation curve.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CurvePoint {
    /// Averaging factor: tau = m * tau0.
    pub m: usize,
    /// Averaging time, s.
    pub tau_s: f64,
    /// The deviation, deg/s.
    pub dev_dps: f64,
    /// Number of terms behind it.
    pub n_terms: usize,
    /// Dominant power-law noise exponent alpha used for the EDF (from the local slope).
    pub alpha: i32,
    /// Equivalent degrees of freedom.
    pub edf: f64,
    /// Lower bound of the confidence interval, deg/s.
    pub lo_dps: f64,
    /// Upper bound, deg/s.
    pub hi_dps: f64,
}

/// A deviation curve over a set of taus.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct AllanCurve {
    /// Which deviation.
    pub deviation: Deviation,
    /// Sample period, s.
    pub tau0_s: f64,
    /// Angle points the curve was computed from.
    pub n_phase: usize,
    /// Confidence level of the intervals (0.683 for one sigma).
    pub confidence: f64,
    /// The values, by ascending tau.
    pub points: Vec<CurvePoint>,
    /// Requested factors skipped for having fewer than [`MIN_TERMS`] terms: (m, terms).
    pub skipped: Vec<(usize, usize)>,
}

impl AllanCurve {
    /// Compute `deviation` of `phase` at the factors of `taus`, with confidence intervals at
    /// `confidence` (e.g. [`super::ONE_SIGMA`]).
    pub fn compute(
        phase: &Phase,
        deviation: Deviation,
        taus: &TauSet,
        confidence: f64,
    ) -> Result<Self, AllanError> {
        let max_m = phase.max_factor(deviation);
        let requested = match taus {
            TauSet::Factors(_) => taus.factors(usize::MAX),
            _ => taus.factors(max_m),
        };
        let (usable, skipped): (Vec<usize>, Vec<usize>) =
            requested.into_iter().partition(|&m| m <= max_m && m >= 1);
        let skipped: Vec<(usize, usize)> = skipped
            .into_iter()
            .map(|m| (m, deviation.n_terms(phase.len(), m)))
            .collect();
        if usable.is_empty() {
            let needed = match deviation {
                Deviation::Adev | Deviation::Oadev => 2 + MIN_TERMS,
                _ => 3 + MIN_TERMS,
            };
            return Err(AllanError::TooShort {
                samples: phase.len().saturating_sub(1),
                deviation,
                needed,
                min_terms: MIN_TERMS,
            });
        }
        let values = phase.deviations(deviation, &usable);
        let points = with_intervals(&values, phase.len(), phase.tau0_s(), deviation, confidence);
        Ok(Self {
            deviation,
            tau0_s: phase.tau0_s(),
            n_phase: phase.len(),
            confidence,
            points,
            skipped,
        })
    }

    /// The point with the smallest deviation among those with at least
    /// [`MIN_FLOOR_INTERVALS`] independent intervals (the last, sparse taus are too uncertain to
    /// define a floor); the overall minimum when no point has that many.
    pub fn minimum(&self) -> Option<&CurvePoint> {
        let intervals = |p: &CurvePoint| self.n_phase.saturating_sub(1) as f64 / p.m as f64;
        let by_dev = |a: &&CurvePoint, b: &&CurvePoint| a.dev_dps.total_cmp(&b.dev_dps);
        self.points
            .iter()
            .filter(|p| intervals(p) >= MIN_FLOOR_INTERVALS)
            .min_by(by_dev)
            .or_else(|| self.points.iter().min_by(by_dev))
    }

    /// The deviation at `tau_s` by log-log interpolation between neighbouring points, or
    /// `None` outside the curve.
    pub fn at_tau(&self, tau_s: f64) -> Option<f64> {
        let p = &self.points;
        let i = p.partition_point(|q| q.tau_s < tau_s);
        if i < p.len() && (p[i].tau_s - tau_s).abs() <= 1e-12 * tau_s {
            return Some(p[i].dev_dps);
        }
        if i == 0 || i == p.len() {
            return None;
        }
        let (a, b) = (&p[i - 1], &p[i]);
        let w = (tau_s.ln() - a.tau_s.ln()) / (b.tau_s.ln() - a.tau_s.ln());
        Some((a.dev_dps.ln() * (1.0 - w) + b.dev_dps.ln() * w).exp())
    }
}

/// Curves of many rate series at once (one per gyro), in parallel; results are in input order.
pub fn allan_curves(
    series_dps: &[Vec<f64>],
    tau0_s: f64,
    deviation: Deviation,
    taus: &TauSet,
    confidence: f64,
) -> Result<Vec<AllanCurve>, AllanError> {
    series_dps
        .par_iter()
        .map(|rates| {
            let phase = Phase::from_rates(rates, tau0_s)?;
            AllanCurve::compute(&phase, deviation, taus, confidence)
        })
        .collect()
}
/// Turn raw `(m, dev, n_terms)` values (ascending m) into curve points with EDF and intervals.
pub(crate) fn with_intervals(
    values: &[(usize, f64, usize)],
    n_phase: usize,
    tau0_s: f64,
    deviation: Deviation,
    confidence: f64,
) -> Vec<CurvePoint> {
    let log = |i: usize| {
        let (m, dev, _) = values[i];
        ((m as f64).ln(), dev.ln())
    };
    // Points in parallel (each interval inverts two chi-squared distributions: the bulk of
    // the work for the `all` tau set); the order of the output is the input's.
    (0..values.len())
        .into_par_iter()
        .map(|i| {
            let (m, dev, n_terms) = values[i];
            let slope = if values.len() < 2 || dev <= 0.0 {
                -0.5
            } else {
                let (a, b) = if i == 0 {
                    (0, 1)
                } else if i + 1 == values.len() {
                    (i - 1, i)
                } else {
                    (i - 1, i + 1)
                };
                let ((ta, sa), (tb, sb)) = (log(a), log(b));
                (sb - sa) / (tb - ta)
            };
            let alpha = alpha_from_slope(slope);
            let edf = match deviation {
                Deviation::Adev | Deviation::Hdev => n_terms as f64,
                _ => edf_table5(n_phase as f64, m as f64, alpha),
            };
            // Outside the formula's range (tiny records), fall back to the number of terms.
            let edf = if edf.is_finite() && edf >= 1.0 {
                edf
            } else {
                n_terms as f64
            };
            let (lo_dps, hi_dps) = if dev > 0.0 {
                interval(dev, edf, confidence)
            } else {
                (0.0, 0.0)
            };
            CurvePoint {
                m,
                tau_s: m as f64 * tau0_s,
                dev_dps: dev,
                n_terms,
                alpha,
                edf,
                lo_dps,
                hi_dps,
            }
        })
        .collect()
}
