//! Statistics and claims: the mean absolute heading error with its standard error, median and
//! RMS per (filter, n), the reduction against the baseline, and the claims judged on them.

use std::collections::BTreeMap;

use serde::Serialize;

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

/// A checked claim.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ClaimResult {
    /// The claim in words.
    pub claim: String,
    /// The paper's value.
    pub paper: String,
    /// raig's value.
    pub raig: String,
    /// Whether it holds.
    pub holds: bool,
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

/// Judge `claims` on `summary` over the gyro counts `ns`.
pub fn check_claims(claims: &[Claim], ns: &[usize], summary: &[SummaryRow]) -> Vec<ClaimResult> {
    let error = |filter: &str, n: usize| {
        summary
            .iter()
            .find(|r| r.filter == filter && r.n == n)
            .map_or(f64::NAN, |r| r.mean_abs_error_deg)
    };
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
                let values: Vec<(usize, f64)> = ns
                    .iter()
                    .filter(|n| **n >= *n_min)
                    .map(|&n| (n, 1.0 - error(filter, n) / error(against, n)))
                    .collect();
                ClaimResult {
                    claim: format!(
                        "`{filter}` at least {:.0}% below `{against}` for n >= {n_min}",
                        100.0 * at_least
                    ),
                    paper: paper.clone(),
                    raig: values
                        .iter()
                        .map(|(n, v)| format!("n={n}: {:.0}%", 100.0 * v))
                        .collect::<Vec<_>>()
                        .join(", "),
                    holds: !values.is_empty() && values.iter().all(|(_, v)| *v >= *at_least),
                }
            }
            Claim::Within {
                paper,
                filter,
                against,
                n_min,
                tolerance,
            } => {
                let values: Vec<(usize, f64)> = ns
                    .iter()
                    .filter(|n| **n >= *n_min)
                    .map(|&n| (n, error(filter, n) / error(against, n) - 1.0))
                    .collect();
                ClaimResult {
                    claim: format!(
                        "`{filter}` within {:.0}% of `{against}` for n >= {n_min}",
                        100.0 * tolerance
                    ),
                    paper: paper.clone(),
                    raig: values
                        .iter()
                        .map(|(n, v)| format!("n={n}: {:+.1}%", 100.0 * v))
                        .collect::<Vec<_>>()
                        .join(", "),
                    holds: !values.is_empty() && values.iter().all(|(_, v)| v.abs() <= *tolerance),
                }
            }
            Claim::Flattening {
                paper,
                filter,
                from_n,
                to_n,
                max_improvement,
            } => {
                let (a, b) = (error(filter, *from_n), error(filter, *to_n));
                let improvement = 1.0 - b / a;
                let ideal = 1.0 - (*from_n as f64 / *to_n as f64).sqrt();
                ClaimResult {
                    claim: format!(
                        "`{filter}` improves by at most {:.0}% from n = {from_n} to n = {to_n} (sqrt(n) would give {:.0}%)",
                        100.0 * max_improvement,
                        100.0 * ideal
                    ),
                    paper: paper.clone(),
                    raig: format!("{a:.3} -> {b:.3} deg ({:.0}%)", 100.0 * improvement),
                    holds: improvement <= *max_improvement,
                }
            }
        })
        .collect()
}
