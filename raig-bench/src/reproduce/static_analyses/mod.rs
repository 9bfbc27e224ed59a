//! The static-testbed analyses of the paper (Figs. 2, 4, 5, 6) from `static.toml`: the file's
//! schema, one typed read-off per figure (`fig5` is shared with the tests), the figures, and
//! the `[[claims]]` judged on each figure's named quantities with their 95% intervals.
//!
//! The intervals: Figs. 2, 4 and 5 resample the gyros with replacement (`bootstrap_draws`
//! draws, seeded; percentile intervals), since their quantities are statistics over gyros.
//! Fig. 6 averages gyros, which a resample with repeats would distort, so its ratios to the
//! 1/sqrt(n) line take the spread over its subsets (the line's n = 1 values, one per gyro,
//! and the random subsets at each n) and, for a single subset, the chi-squared spread of the deviation
//! (`1 / sqrt(2 edf)`), combined in logs, with Student's t over the line's draws.

use std::path::Path;

use raig_core::Seconds;
use raig_models::allan::deviation::{DEFAULT_JITTER_TOLERANCE, uniform_sample_period};
use raig_models::allan::{AllanCurve, AllanError, PaperFigures, paper_curve, paper_figures};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

mod figures;

use super::FigureSection;
use crate::claims::{Intervals, Quantities, QuantityClaim};
use crate::experiment::{ClaimResult, DataSource, ExperimentError};
use figures::{fig2_section, fig4_section, fig5_section, fig6_section};

/// The static-testbed analyses (`static.toml`).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StaticFile {
    /// The static recording (a simulator preset, or a recording).
    pub data: DataSource,
    /// Block length of the bias curves of Fig. 2.
    #[serde(default = "default_block")]
    pub bias_block: Seconds,
    /// Gyros of the board whose correlation Fig. 4 shows (the first this many).
    #[serde(default = "default_board")]
    pub board_gyros: usize,
    /// Indices (0-based) of the board's gyros mounted at 90 degrees (Fig. 4's middle block).
    #[serde(default = "default_rotated")]
    pub rotated: Vec<usize>,
    /// Averaging time of the correlation (low-pass), s.
    #[serde(default = "default_correlation_s")]
    pub correlation_averaging_s: f64,
    /// Gyro counts of Fig. 6.
    #[serde(default = "default_scaling_n")]
    pub scaling_n: Vec<usize>,
    /// Random draws per n in Fig. 6.
    #[serde(default = "default_draws")]
    pub scaling_draws: usize,
    /// `--quick`: the recording's length.
    #[serde(default)]
    pub quick_duration: Option<Seconds>,
    /// Resamples of the gyros behind the intervals of Figs. 2, 4 and 5 (at least 20).
    #[serde(default = "default_bootstrap_draws")]
    pub bootstrap_draws: usize,
    /// Seed of those resamples.
    #[serde(default = "default_bootstrap_seed")]
    pub bootstrap_seed: u64,
    /// The claims checked on the figures' quantities ([`STATIC_QUANTITIES`]).
    #[serde(default)]
    pub claims: Vec<QuantityClaim>,
}

/// The quantities each static figure offers its `[[claims]]`.
pub const STATIC_QUANTITIES: &[(&str, &[&str])] = &[
    ("Fig. 2", &["bias_spread_slope", "hours", "gyros"]),
    (
        "Fig. 4",
        &["within_board_correlation", "across_board_correlation"],
    ),
    (
        "Fig. 5",
        &[
            "arw_deg_per_sqrt_h",
            "bias_stability_deg_per_h",
            "tau_at_minimum_s",
        ],
    ),
    (
        "Fig. 6",
        &[
            "arw_worst_deviation",
            "arw_worst_deviation_pct",
            "bias_stability_ratio",
            "max_n",
        ],
    ),
];

/// The claims of `spec` about `figure`, judged on its quantities and their intervals.
fn judge(
    spec: &StaticFile,
    figure: &str,
    quantities: &Quantities,
    intervals: &Intervals,
) -> Vec<ClaimResult> {
    spec.claims
        .iter()
        .filter(|c| c.figure == figure)
        .map(|c| c.judge(quantities, intervals))
        .collect()
}

/// The 2.5% and 97.5% percentiles of `stat` over `draws` resamples (with replacement) of the
/// indices `0..n`; each draw has its own seeded stream, so the interval does not depend on the
/// thread count. `(NaN, NaN)` when a draw gives no finite value.
pub fn gyro_bootstrap(
    n: usize,
    draws: usize,
    seed: u64,
    stat: impl Fn(&[usize]) -> f64 + Sync,
) -> (f64, f64) {
    use rand::{RngExt, SeedableRng};
    let mut values: Vec<f64> = (0..draws)
        .into_par_iter()
        .map(|d| {
            let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(
                seed ^ (d as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15),
            );
            let picks: Vec<usize> = (0..n).map(|_| rng.random_range(0..n)).collect();
            stat(&picks)
        })
        .collect();
    if n == 0 || draws == 0 || values.iter().any(|v| !v.is_finite()) {
        return (f64::NAN, f64::NAN);
    }
    values.sort_by(f64::total_cmp);
    let at = |q: f64| values[((q * (draws - 1) as f64).round() as usize).min(draws - 1)];
    (at(0.025), at(0.975))
}

/// A ratio `a / b` with the relative standard errors of `a` and `b` (independent), as a 95%
/// interval in logs with Student's t over the `draws` behind the larger error.
fn ratio_interval(ratio: f64, rel_se_a: f64, rel_se_b: f64, draws: usize) -> (f64, f64) {
    let half =
        crate::experiment::stats::t_975(draws) * (rel_se_a.powi(2) + rel_se_b.powi(2)).sqrt();
    (ratio * (-half).exp(), ratio * half.exp())
}

fn default_block() -> Seconds {
    Seconds(60.0)
}
fn default_board() -> usize {
    24
}
fn default_rotated() -> Vec<usize> {
    (8..16).collect()
}
fn default_correlation_s() -> f64 {
    10.0
}
fn default_scaling_n() -> Vec<usize> {
    vec![1, 2, 4, 8, 16, 32, 72]
}
fn default_draws() -> usize {
    8
}
fn default_bootstrap_draws() -> usize {
    200
}
fn default_bootstrap_seed() -> u64 {
    1
}

/// Fig. 5 of a static recording: every gyro's [`paper_curve`], the mean of their
/// [`paper_figures`] (ARW and bias stability, each gyro read off its own curve), the average
/// curve and the tau of its minimum (searched up to a twentieth of `duration_s`, where the
/// curve still has enough clusters).
#[derive(Clone, Debug)]
pub struct Fig5 {
    /// Every gyro's curve.
    pub curves: Vec<AllanCurve>,
    /// Mean ARW over the gyros, deg/sqrt(h).
    pub arw_deg_per_sqrt_h: f64,
    /// Mean bias stability over the gyros, deg/h.
    pub bias_stability_deg_per_h: f64,
    /// Tau of the average curve's minimum, s.
    pub tau_at_minimum_s: f64,
    /// The average curve: (tau s, deviation deg/s).
    pub average: Vec<(f64, f64)>,
    /// Each gyro's ARW, deg/sqrt(h) (NaN where its curve has none).
    pub arw_per_gyro: Vec<f64>,
    /// Each gyro's bias stability, deg/h (NaN where its curve has no minimum).
    pub stability_per_gyro: Vec<f64>,
    /// The tau searched for the minimum, s (a twentieth of the duration).
    pub max_tau_s: f64,
}

impl Fig5 {
    /// The tau of the minimum of the average of the curves of `gyros` (repeats allowed).
    pub fn tau_at_minimum_of(&self, gyros: &[usize]) -> f64 {
        let points = self.average.len();
        let count = gyros.len() as f64;
        (0..points)
            .map(|i| {
                (
                    self.average[i].0,
                    gyros
                        .iter()
                        .map(|&g| self.curves[g].points[i].dev_dps)
                        .sum::<f64>()
                        / count,
                )
            })
            .filter(|(tau, _)| *tau <= self.max_tau_s)
            .fold(
                (f64::NAN, f64::INFINITY),
                |b, p| if p.1 < b.1 { p } else { b },
            )
            .0
    }
}

/// [`Fig5`] of `series` (deg/s, one per gyro) sampled every `tau0_s`, `duration_s` long.
pub fn fig5(series: &[Vec<f64>], tau0_s: f64, duration_s: f64) -> Result<Fig5, AllanError> {
    let curves: Vec<AllanCurve> = series
        .par_iter()
        .map(|s| paper_curve(s, tau0_s))
        .collect::<Result<_, _>>()?;
    let figures: Vec<Option<PaperFigures>> = curves.iter().map(paper_figures).collect();
    let arw_per_gyro: Vec<f64> = figures
        .iter()
        .map(|f| {
            f.as_ref()
                .and_then(|f| f.arw_deg_per_sqrt_h)
                .unwrap_or(f64::NAN)
        })
        .collect();
    let stability_per_gyro: Vec<f64> = figures
        .iter()
        .map(|f| f.as_ref().map_or(f64::NAN, |f| f.bias_stability_deg_per_h))
        .collect();
    let figures: Vec<PaperFigures> = figures.into_iter().flatten().collect();
    let count = curves.len() as f64;
    let arw = figures
        .iter()
        .filter_map(|f| f.arw_deg_per_sqrt_h)
        .sum::<f64>()
        / count;
    let stability = figures
        .iter()
        .map(|f| f.bias_stability_deg_per_h)
        .sum::<f64>()
        / count;
    let points = curves.first().map_or(0, |c| c.points.len());
    let average: Vec<(f64, f64)> = (0..points)
        .map(|i| {
            (
                curves[0].points[i].tau_s,
                curves.iter().map(|c| c.points[i].dev_dps).sum::<f64>() / count,
            )
        })
        .collect();
    let mut fig5 = Fig5 {
        curves,
        arw_deg_per_sqrt_h: arw,
        bias_stability_deg_per_h: stability,
        tau_at_minimum_s: f64::NAN,
        average,
        arw_per_gyro,
        stability_per_gyro,
        max_tau_s: duration_s / 20.0,
    };
    let all: Vec<usize> = (0..fig5.curves.len()).collect();
    fig5.tau_at_minimum_s = fig5.tau_at_minimum_of(&all);
    Ok(fig5)
}

/// Read and validate `static.toml` (its claims against [`STATIC_QUANTITIES`]), `quick`
/// applying its `quick_duration`.
pub fn load_static(file: &Path, quick: bool) -> Result<StaticFile, ExperimentError> {
    let text = std::fs::read_to_string(file).map_err(|source| ExperimentError::Read {
        path: file.display().to_string(),
        source,
    })?;
    let mut spec: StaticFile = toml::from_str(&text).map_err(|e| ExperimentError::Invalid {
        path: file.display().to_string(),
        message: raig_core::config::toml_error_message(&text, &e),
    })?;
    if spec.bootstrap_draws < 20 {
        return Err(ExperimentError::Invalid {
            path: file.display().to_string(),
            message: format!(
                "bootstrap_draws: expected at least 20 resamples (a 95% interval), found {}",
                spec.bootstrap_draws
            ),
        });
    }
    for (i, claim) in spec.claims.iter().enumerate() {
        claim
            .validate(&format!("claims[{i}]"), STATIC_QUANTITIES)
            .map_err(|message| ExperimentError::Invalid {
                path: file.display().to_string(),
                message,
            })?;
    }
    if quick
        && let (Some(d), DataSource::Simulator { duration, .. }) =
            (spec.quick_duration, &mut spec.data)
    {
        *duration = Some(d);
    }
    Ok(spec)
}

/// Figs. 2, 4, 5 and 6 from the static recording described by `file`.
pub fn static_figures(
    file: &Path,
    quick: bool,
    out_dir: &Path,
) -> Result<Vec<FigureSection>, ExperimentError> {
    let spec = load_static(file, quick)?;
    let base = file.parent().unwrap_or(Path::new("."));
    let invalid = |m: String| ExperimentError::Invalid {
        path: file.display().to_string(),
        message: m,
    };
    // Validate before the (long) simulation.
    spec.data.sim_config(base).map_err(invalid)?;
    eprintln!("static: preparing the data ...");
    let rec = spec.data.load(base).map_err(invalid)?;
    // The sample period every Allan analysis uses (`raig noise`, `raig scaling` too).
    let tau0 = uniform_sample_period(rec.time_s(), DEFAULT_JITTER_TOLERANCE)
        .map_err(|e| invalid(format!("data: {e}")))?;
    let n = rec.n_gyros();
    if spec.board_gyros > n || spec.rotated.iter().any(|i| *i >= spec.board_gyros) {
        return Err(invalid(format!(
            "board_gyros/rotated: the recording has {n} gyros, the board needs {} and rotated indices below it",
            spec.board_gyros
        )));
    }
    let truth = rec.truth_rate_dps().map(<[f64]>::to_vec);
    let series: Vec<Vec<f64>> = (0..n)
        .into_par_iter()
        .map(|g| {
            rec.gyro_rates_dps(g)
                .enumerate()
                .map(|(k, r)| r - truth.as_ref().map_or(0.0, |t| t[k]))
                .collect()
        })
        .collect();
    drop(rec);
    crate::experiment::report::create_output_dir(out_dir)?;
    let hours = series[0].len() as f64 * tau0 / 3600.0;

    let run = StaticRun {
        file,
        spec: &spec,
        series: &series,
        tau0,
        n,
        hours,
        out_dir,
    };
    Ok(vec![
        fig2_section(&run)?,
        fig4_section(&run)?,
        fig5_section(&run)?,
        fig6_section(&run)?,
    ])
}

impl StaticRun<'_> {
    /// An error about the static file, naming it.
    fn invalid(&self, message: String) -> ExperimentError {
        ExperimentError::Invalid {
            path: self.file.display().to_string(),
            message,
        }
    }

    /// The gyro bootstrap's draws and seed.
    fn bootstrap(&self) -> (usize, u64) {
        (self.spec.bootstrap_draws, self.spec.bootstrap_seed)
    }
}

/// What every static figure reads: the loaded spec, each gyro's error series (reading less
/// truth), the sample period, s, and the record's length, h.
#[derive(Clone, Copy)]
pub(super) struct StaticRun<'a> {
    file: &'a Path,
    spec: &'a StaticFile,
    series: &'a [Vec<f64>],
    tau0: f64,
    n: usize,
    hours: f64,
    out_dir: &'a Path,
}

fn least_squares_slope(points: &[(f64, f64)]) -> f64 {
    let k = points.len() as f64;
    if k < 2.0 {
        return f64::NAN;
    }
    let mx = points.iter().map(|p| p.0).sum::<f64>() / k;
    let my = points.iter().map(|p| p.1).sum::<f64>() / k;
    let sxy: f64 = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = points.iter().map(|p| (p.0 - mx).powi(2)).sum();
    sxy / sxx
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The bootstrap of a mean over 72 normal values: an interval of about 2 x 1.96 sd /
    /// sqrt(72) (within 20% at 400 draws) around the sample mean, the same for the same seed
    /// whatever the thread count, and NaN when a statistic is not finite.
    #[test]
    fn the_gyro_bootstrap_of_a_mean_has_the_standard_width() {
        use rand::SeedableRng;
        use rand_distr::Distribution;
        let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(4);
        let values: Vec<f64> = (0..72)
            .map(|_| rand_distr::StandardNormal.sample(&mut rng))
            .collect();
        let mean = |p: &[usize]| p.iter().map(|&g| values[g]).sum::<f64>() / p.len() as f64;
        let all: Vec<usize> = (0..72).collect();
        let (lo, hi) = gyro_bootstrap(72, 400, 9, mean);
        let sd = {
            let m = mean(&all);
            (values.iter().map(|v| (v - m).powi(2)).sum::<f64>() / 71.0).sqrt()
        };
        let expected = 2.0 * 1.96 * sd / 72f64.sqrt();
        assert!(lo < mean(&all) && mean(&all) < hi, "{lo} {hi}");
        assert!(
            ((hi - lo) / expected - 1.0).abs() < 0.2,
            "{} vs {expected}",
            hi - lo
        );
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap()
            .install(|| gyro_bootstrap(72, 400, 9, mean));
        assert_eq!(one, (lo, hi));
        let (a, b) = gyro_bootstrap(72, 50, 9, |_| f64::NAN);
        assert!(a.is_nan() && b.is_nan());
    }
}
