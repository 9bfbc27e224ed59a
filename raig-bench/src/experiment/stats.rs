//! Statistics and claims: the mean absolute heading error with its standard error, median and
//! RMS per (filter, n), the reduction against the baseline, and the claims judged on the runs
//! with 95% intervals (holds, fails or inconclusive, with the runs that would decide).
//!
//! A claim's quantity is a ratio of mean errors `R = mean(y) / mean(x)`. Between two filters
//! the runs are paired (same segment, gyros and calibration); between two gyro counts of one
//! filter they are paired on the segment (run `i` filters the same stretch at every n, with
//! gyros drawn for each n). The delta method gives
//! `se(R) = sd(y_i - R x_i) / (sqrt(k) mean(x))` (narrower than the unpaired
//! `R sqrt(sd(y)^2 / (k_y mean(y)^2) + sd(x)^2 / (k_x mean(x)^2))`, which the tests compare it
//! with).
//! The interval is `R -+ t(0.975, k - 1) se(R)` (k the smaller run count). A claim holds when
//! its interval lies inside what the paper says, fails when it lies outside, and is
//! inconclusive otherwise; the interval narrows like `1 / sqrt(k)`, so about
//! `k (half-width / distance to the nearest bound)^2` runs would decide it.

use std::collections::BTreeMap;

use serde::Serialize;
use statrs::distribution::{ContinuousCDF, StudentsT};

use super::results::ResultRow;
use super::schema::Claim;

/// Mean of `values` and its standard error (sample standard deviation / sqrt(k); 0 for one
/// value): the one mean-with-interval of raig's experiments and tests.
pub fn mean_and_standard_error(values: &[f64]) -> (f64, f64) {
    let k = values.len() as f64;
    let mean = values.iter().sum::<f64>() / k;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (k - 1.0).max(1.0);
    (mean, (var / k).sqrt())
}

/// Median of `values` (the mean of the middle two for an even count).
pub fn median(values: &[f64]) -> f64 {
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let m = sorted.len() / 2;
    if sorted.is_empty() {
        f64::NAN
    } else if sorted.len() % 2 == 1 {
        sorted[m]
    } else {
        0.5 * (sorted[m - 1] + sorted[m])
    }
}

/// Per (filter, n) statistics.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SummaryRow {
    /// Filter label.
    pub filter: String,
    /// Gyros.
    pub n: usize,
    /// Runs.
    pub runs: usize,
    /// Mean absolute heading error, deg.
    pub mean_abs_error_deg: f64,
    /// Its standard error, deg.
    pub standard_error_deg: f64,
    /// Median absolute heading error, deg.
    pub median_abs_error_deg: f64,
    /// RMS heading error, deg.
    pub rms_error_deg: f64,
    /// `1 - mean / baseline mean` (fraction), against `baseline`.
    pub reduction_vs_baseline: f64,
    /// The baseline's label.
    pub baseline: String,
}

impl SummaryRow {
    /// The columns of `summary.csv`, in the order of [`SummaryRow::cells`].
    pub const COLUMNS: [&'static str; 9] = [
        "filter",
        "n",
        "runs",
        "mean_abs_error_deg",
        "standard_error_deg",
        "median_abs_error_deg",
        "rms_error_deg",
        "reduction_vs_baseline",
        "baseline",
    ];

    /// The row's cells under [`SummaryRow::COLUMNS`]: at full precision for `summary.csv`
    /// (`rounded = false`), or as the report shows them (`rounded`: 3 decimals, the reduction in
    /// whole percent with its sign).
    pub fn cells(&self, rounded: bool) -> [String; 9] {
        let deg = |x: f64| {
            if rounded {
                format!("{x:.3}")
            } else {
                x.to_string()
            }
        };
        let reduction = if rounded {
            format!("{:+.0}%", 100.0 * self.reduction_vs_baseline)
        } else {
            self.reduction_vs_baseline.to_string()
        };
        [
            self.filter.clone(),
            self.n.to_string(),
            self.runs.to_string(),
            deg(self.mean_abs_error_deg),
            deg(self.standard_error_deg),
            deg(self.median_abs_error_deg),
            deg(self.rms_error_deg),
            reduction,
            self.baseline.clone(),
        ]
    }
}

/// An estimate with its 95% interval, from `runs` runs (the smaller count of a pair).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Interval {
    /// The point estimate.
    pub estimate: f64,
    /// Lower end of the 95% interval.
    pub low: f64,
    /// Upper end of the 95% interval.
    pub high: f64,
    /// Runs behind it.
    pub runs: usize,
}

impl Interval {
    /// `estimate -+ t(0.975, runs - 1) standard_error`.
    pub fn symmetric(estimate: f64, standard_error: f64, runs: usize) -> Self {
        let half = t_975(runs) * standard_error;
        Self {
            estimate,
            low: estimate - half,
            high: estimate + half,
            runs,
        }
    }

    /// The interval of `offset + scale x` for this interval of `x` (the ends swap when
    /// `scale` is negative): `(1, -1)` turns a ratio into a reduction, `(-1, 1)` into a
    /// relative difference.
    pub fn affine(self, offset: f64, scale: f64) -> Self {
        let (a, b) = (offset + scale * self.low, offset + scale * self.high);
        Self {
            estimate: offset + scale * self.estimate,
            low: a.min(b),
            high: a.max(b),
            runs: self.runs,
        }
    }

    /// Judge the interval against the accepted range `[min, max]` (either end may be
    /// infinite): the verdict and, when inconclusive, about how many runs would decide.
    pub fn judge(&self, min: f64, max: f64) -> (Verdict, Option<usize>) {
        let finite = self.low.is_finite() && self.high.is_finite();
        if finite && self.low >= min && self.high <= max {
            return (Verdict::Holds, None);
        }
        if finite && (self.high < min || self.low > max) {
            return (Verdict::Fails, None);
        }
        // The interval narrows like 1/sqrt(k): it decides once its half-width is below the
        // estimate's distance to the nearest bound.
        let distance = [min, max]
            .iter()
            .filter(|b| b.is_finite())
            .map(|b| (self.estimate - b).abs())
            .fold(f64::INFINITY, f64::min);
        let half = 0.5 * (self.high - self.low);
        let needed = (self.runs as f64 * (half / distance).powi(2)).ceil();
        let runs = (needed.is_finite() && distance > 0.0).then_some(needed as usize);
        (Verdict::Inconclusive, runs)
    }
}

/// The 97.5% point of Student's t with `k - 1` degrees of freedom (infinite below 2 runs): the
/// one t quantile of raig's intervals.
pub fn t_975(k: usize) -> f64 {
    if k < 2 {
        return f64::INFINITY;
    }
    StudentsT::new(0.0, 1.0, (k - 1) as f64).map_or(f64::INFINITY, |t| t.inverse_cdf(0.975))
}

/// `mean(y) / mean(x)` for paired runs (`y[i]` and `x[i]` from the same run), with its 95%
/// interval by the delta method (see the module docs).
pub fn paired_ratio(y: &[f64], x: &[f64]) -> Interval {
    let k = y.len().min(x.len());
    let (y, x) = (&y[..k], &x[..k]);
    let (my, mx) = (mean_and_standard_error(y).0, mean_and_standard_error(x).0);
    let ratio = my / mx;
    let residuals: Vec<f64> = y.iter().zip(x).map(|(a, b)| a - ratio * b).collect();
    let se = mean_and_standard_error(&residuals).1 / mx.abs();
    Interval::symmetric(ratio, se, k)
}

/// What a claim's interval says of it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Verdict {
    /// The interval lies inside what the paper says.
    Holds,
    /// The interval lies outside it.
    Fails,
    /// The interval straddles a bound: more runs would decide.
    Inconclusive,
}

impl Verdict {
    /// The verdict of a claim made of several parts (one per n): fails if one fails, holds if
    /// all hold, inconclusive otherwise.
    pub fn all(parts: impl IntoIterator<Item = Verdict>) -> Verdict {
        let mut verdict = Verdict::Holds;
        for part in parts {
            match part {
                Verdict::Fails => return Verdict::Fails,
                Verdict::Inconclusive => verdict = Verdict::Inconclusive,
                Verdict::Holds => {}
            }
        }
        verdict
    }

    /// The word shown in reports.
    pub fn as_str(self) -> &'static str {
        match self {
            Verdict::Holds => "holds",
            Verdict::Fails => "fails",
            Verdict::Inconclusive => "inconclusive",
        }
    }
}

/// A checked claim.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ClaimResult {
    /// The claim in words.
    pub claim: String,
    /// The paper's value.
    pub paper: String,
    /// raig's value (with its 95% interval where runs give one).
    pub raig: String,
    /// What the value says of the claim.
    pub verdict: Verdict,
    /// For an inconclusive claim: about how many runs per n would decide it (none when the
    /// estimate sits on a bound).
    pub runs_to_decide: Option<usize>,
}

impl ClaimResult {
    /// Whether the claim holds.
    pub fn holds(&self) -> bool {
        self.verdict == Verdict::Holds
    }

    /// The verdict as reports show it: `holds`, `fails`, or `inconclusive (~N runs would
    /// decide)`.
    pub fn verdict_text(&self) -> String {
        match (self.verdict, self.runs_to_decide) {
            (Verdict::Inconclusive, Some(k)) => format!("inconclusive (~{k} runs would decide)"),
            (v, _) => v.as_str().to_string(),
        }
    }
}

/// The summary rows of `rows` in filter order (`labels`), then n order (`ns`).
pub fn summarise(
    rows: &[ResultRow],
    labels: &[String],
    ns: &[usize],
    baseline: &str,
) -> Vec<SummaryRow> {
    let index = |label: &str| labels.iter().position(|l| l == label).unwrap_or(usize::MAX);
    let n_index = |n: usize| ns.iter().position(|x| *x == n).unwrap_or(usize::MAX);
    let mut by: BTreeMap<(usize, usize), Vec<f64>> = BTreeMap::new();
    for r in rows {
        by.entry((index(&r.filter), n_index(r.n)))
            .or_default()
            .push(r.heading_error_deg);
    }
    let base_index = index(baseline);
    let mean_of = |v: &[f64]| mean_and_standard_error(v).0;
    by.iter()
        .map(|((f, ni), errors)| {
            let (mean, standard_error) = mean_and_standard_error(errors);
            let k = errors.len() as f64;
            let base_mean = by.get(&(base_index, *ni)).map_or(f64::NAN, |v| mean_of(v));
            SummaryRow {
                filter: labels[*f].clone(),
                n: ns[*ni],
                runs: errors.len(),
                mean_abs_error_deg: mean,
                standard_error_deg: standard_error,
                median_abs_error_deg: median(errors),
                rms_error_deg: (errors.iter().map(|e| e * e).sum::<f64>() / k).sqrt(),
                reduction_vs_baseline: 1.0 - mean / base_mean,
                baseline: baseline.to_string(),
            }
        })
        .collect()
}

/// The heading errors of result rows by filter, n and run, so that two filters pair on the
/// same runs: the one pairing of claims and sweeps.
pub struct RunErrors<'a> {
    by: BTreeMap<(&'a str, usize), BTreeMap<usize, f64>>,
}

impl<'a> RunErrors<'a> {
    /// Index `rows`.
    pub fn new(rows: &'a [ResultRow]) -> Self {
        let mut by: BTreeMap<(&str, usize), BTreeMap<usize, f64>> = BTreeMap::new();
        for r in rows {
            by.entry((r.filter.as_str(), r.n))
                .or_default()
                .insert(r.run, r.heading_error_deg);
        }
        Self { by }
    }

    /// The errors of `filter` at `n`, in run order.
    pub fn errors(&self, filter: &str, n: usize) -> Vec<f64> {
        self.by
            .get(&(filter, n))
            .map(|m| m.values().copied().collect())
            .unwrap_or_default()
    }

    /// `mean(filter) / mean(against)` at `n` over the runs both have, with its interval.
    pub fn paired_ratio(&self, filter: &str, against: &str, n: usize) -> Interval {
        self.paired_ratio_of((filter, n), (against, n))
    }

    /// `mean(y) / mean(x)` of two (filter, n) cells over the runs both have, with its
    /// interval: two filters at one n, or one filter at two n (run `i` filters the same
    /// segment at every n, see [`crate::protocol::draw_run`]).
    pub fn paired_ratio_of(&self, y: (&str, usize), x: (&str, usize)) -> Interval {
        let (y, x) = (self.by.get(&y), self.by.get(&x));
        let (mut ys, mut xs) = (Vec::new(), Vec::new());
        if let (Some(y), Some(x)) = (y, x) {
            for (run, e) in y {
                if let Some(b) = x.get(run) {
                    ys.push(*e);
                    xs.push(*b);
                }
            }
        }
        paired_ratio(&ys, &xs)
    }
}

/// An interval as a percentage, "72% [67, 76]", or with a sign and a decimal for a difference
/// (`sign`): "-0.2% [-0.7, +0.3]".
fn percent_interval(i: &Interval, sign: bool) -> String {
    let cell = |v: f64| {
        if sign {
            format!("{:+.1}", 100.0 * v)
        } else {
            format!("{:.0}", 100.0 * v)
        }
    };
    format!("{}% [{}, {}]", cell(i.estimate), cell(i.low), cell(i.high))
}

/// A claim's parts, one per n (its text, verdict and runs to decide), as one: the texts
/// joined, every verdict together, and while inconclusive the most runs any part needs.
fn combine_parts(parts: Vec<(String, Verdict, Option<usize>)>) -> (String, Verdict, Option<usize>) {
    let verdict = if parts.is_empty() {
        Verdict::Inconclusive
    } else {
        Verdict::all(parts.iter().map(|p| p.1))
    };
    let runs = parts
        .iter()
        .filter(|p| p.1 == Verdict::Inconclusive)
        .filter_map(|p| p.2)
        .max();
    let text = parts
        .iter()
        .map(|p| p.0.clone())
        .collect::<Vec<_>>()
        .join(", ");
    (
        text,
        verdict,
        if verdict == Verdict::Inconclusive {
            runs
        } else {
            None
        },
    )
}

/// Judge `claims` on the result `rows` over the gyro counts `ns`: each compares paired runs
/// (two filters at one n, or one filter at two n on the same segments) with a 95% interval.
pub fn check_claims(claims: &[Claim], ns: &[usize], rows: &[ResultRow]) -> Vec<ClaimResult> {
    let by = RunErrors::new(rows);
    let errors = |filter: &str, n: usize| by.errors(filter, n);
    let paired = |filter: &str, against: &str, n: usize| by.paired_ratio(filter, against, n);
    let percent = percent_interval;
    let combine = combine_parts;
    claims
        .iter()
        .map(|claim| match claim {
            Claim::Reduction {
                paper,
                filter,
                against,
                n_min,
                at_least,
            } => {
                let parts = ns
                    .iter()
                    .filter(|n| **n >= *n_min)
                    .map(|&n| {
                        let reduction = paired(filter, against, n).affine(1.0, -1.0);
                        let (v, k) = reduction.judge(*at_least, f64::INFINITY);
                        (format!("n={n}: {}", percent(&reduction, false)), v, k)
                    })
                    .collect();
                let (raig, verdict, runs_to_decide) = combine(parts);
                ClaimResult {
                    claim: format!(
                        "`{filter}` at least {:.0}% below `{against}` for n >= {n_min}",
                        100.0 * at_least
                    ),
                    paper: paper.clone(),
                    raig,
                    verdict,
                    runs_to_decide,
                }
            }
            Claim::Within {
                paper,
                filter,
                against,
                n_min,
                tolerance,
            } => {
                let parts = ns
                    .iter()
                    .filter(|n| **n >= *n_min)
                    .map(|&n| {
                        let difference = paired(filter, against, n).affine(-1.0, 1.0);
                        let (v, k) = difference.judge(-tolerance, *tolerance);
                        (format!("n={n}: {}", percent(&difference, true)), v, k)
                    })
                    .collect();
                let (raig, verdict, runs_to_decide) = combine(parts);
                ClaimResult {
                    claim: format!(
                        "`{filter}` within {:.0}% of `{against}` for n >= {n_min}",
                        100.0 * tolerance
                    ),
                    paper: paper.clone(),
                    raig,
                    verdict,
                    runs_to_decide,
                }
            }
            Claim::Flattening {
                paper,
                filter,
                from_n,
                to_n,
                max_improvement,
            } => {
                let (a, b) = (errors(filter, *from_n), errors(filter, *to_n));
                let improvement = by
                    .paired_ratio_of((filter, *to_n), (filter, *from_n))
                    .affine(1.0, -1.0);
                let (verdict, runs_to_decide) =
                    improvement.judge(f64::NEG_INFINITY, *max_improvement);
                let ideal = 1.0 - (*from_n as f64 / *to_n as f64).sqrt();
                let (ma, mb) = (
                    mean_and_standard_error(&a).0,
                    mean_and_standard_error(&b).0,
                );
                ClaimResult {
                    claim: format!(
                        "`{filter}` improves by at most {:.0}% from n = {from_n} to n = {to_n} (sqrt(n) would give {:.0}%)",
                        100.0 * max_improvement,
                        100.0 * ideal
                    ),
                    paper: paper.clone(),
                    raig: format!(
                        "{ma:.3} -> {mb:.3} deg ({})",
                        percent(&improvement, false)
                    ),
                    verdict,
                    runs_to_decide,
                }
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;
    use rand_distr::{Distribution, Exp};

    use super::*;

    /// `mean(y) / mean(x)` for independent samples, with its 95% interval by the delta method
    /// (the t quantile of the smaller sample).
    fn independent_ratio(y: &[f64], x: &[f64]) -> Interval {
        let (my, sy) = mean_and_standard_error(y);
        let (mx, sx) = mean_and_standard_error(x);
        let ratio = my / mx;
        let se = ratio.abs() * ((sy / my).powi(2) + (sx / mx).powi(2)).sqrt();
        let k = y.len().min(x.len());
        Interval::symmetric(ratio, se, k)
    }

    /// `k` paired runs: a shared difficulty `a` (exponential, mean 1) plus each filter's own
    /// error; `mean(y) / mean(x)` is 0.7 / 1.2 exactly.
    fn paired_runs(rng: &mut rand::rngs::Xoshiro256PlusPlus, k: usize) -> (Vec<f64>, Vec<f64>) {
        let (common, own) = (Exp::new(1.0).unwrap(), Exp::new(5.0).unwrap());
        (0..k)
            .map(|_| {
                let a = common.sample(rng);
                (0.5 * a + own.sample(rng), a + own.sample(rng))
            })
            .unzip()
    }

    #[test]
    fn an_exact_multiple_has_a_zero_width_interval() {
        let x = [1.0, 2.0, 3.0, 4.0];
        let y: Vec<f64> = x.iter().map(|v| 0.25 * v).collect();
        let r = paired_ratio(&y, &x);
        assert_eq!((r.estimate, r.low, r.high, r.runs), (0.25, 0.25, 0.25, 4));
    }

    /// The 95% intervals cover the true ratio in 95% of 2000 simulated experiments of 100 runs
    /// (binomial sd 0.5%; tolerance 2 points for the delta method's approximation).
    #[test]
    fn paired_and_independent_intervals_cover_95_percent() {
        let truth = 0.7 / 1.2;
        let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(5);
        let (mut paired, mut independent, mut paired_width, mut independent_width) =
            (0, 0, 0.0, 0.0);
        let trials = 2000;
        for _ in 0..trials {
            let (y, x) = paired_runs(&mut rng, 100);
            let p = paired_ratio(&y, &x);
            paired += usize::from(p.low <= truth && truth <= p.high);
            paired_width += p.high - p.low;
            let (y2, _) = paired_runs(&mut rng, 100);
            let i = independent_ratio(&y2, &x);
            independent += usize::from(i.low <= truth && truth <= i.high);
            independent_width += i.high - i.low;
        }
        let (paired, independent) = (
            paired as f64 / trials as f64,
            independent as f64 / trials as f64,
        );
        eprintln!(
            "coverage: paired {paired:.3} (mean width {:.4}), independent {independent:.3} (mean width {:.4})",
            paired_width / trials as f64,
            independent_width / trials as f64
        );
        assert!((paired - 0.95).abs() <= 0.02, "paired coverage {paired}");
        assert!(
            (independent - 0.95).abs() <= 0.02,
            "independent coverage {independent}"
        );
        // Pairing removes the shared difficulty: the paired interval is the narrower one.
        assert!(paired_width < 0.8 * independent_width);
    }

    #[test]
    fn judging_an_interval_against_a_range() {
        let at = |low: f64, high: f64| Interval {
            estimate: 0.5 * (low + high),
            low,
            high,
            runs: 20,
        };
        assert_eq!(
            at(0.4, 0.6).judge(0.3, f64::INFINITY),
            (Verdict::Holds, None)
        );
        assert_eq!(
            at(0.1, 0.2).judge(0.3, f64::INFINITY),
            (Verdict::Fails, None)
        );
        assert_eq!(at(-0.1, 0.1).judge(-0.15, 0.15), (Verdict::Holds, None));
        assert_eq!(at(0.2, 0.4).judge(-0.15, 0.15), (Verdict::Fails, None));
        // Estimate 0.35, half-width 0.1, 0.05 from the bound: (0.1 / 0.05)^2 = 4 times the runs.
        let (verdict, runs) = at(0.25, 0.45).judge(0.3, f64::INFINITY);
        assert_eq!(verdict, Verdict::Inconclusive);
        assert!(matches!(runs, Some(80..=81)), "{runs:?}");
        // On the bound: no run count decides it.
        let on_bound = Interval {
            estimate: 0.3,
            ..at(0.2, 0.4)
        };
        assert_eq!(
            on_bound.judge(0.3, f64::INFINITY),
            (Verdict::Inconclusive, None)
        );
        // No runs at all (NaN or infinite interval) decide nothing.
        let empty = paired_ratio(&[], &[]);
        assert_eq!(empty.judge(0.3, f64::INFINITY).0, Verdict::Inconclusive);
    }

    #[test]
    fn a_claim_over_several_n_fails_if_one_part_fails() {
        use Verdict::*;
        assert_eq!(Verdict::all([Holds, Holds]), Holds);
        assert_eq!(Verdict::all([Holds, Inconclusive]), Inconclusive);
        assert_eq!(Verdict::all([Inconclusive, Fails, Holds]), Fails);
    }
}
