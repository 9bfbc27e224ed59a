//! Correlation between gyros of their low-passed zero-rate signals (the quantity behind the
//! paper's Fig. 4): block means over an averaging time, differenced (so that random-walk bias
//! and slow temperature drift, which make spurious correlations between independent walks, drop
//! out), then Pearson correlation.

use rayon::prelude::*;
use serde::Serialize;

use super::deviation::AllanError;

/// A symmetric correlation matrix with named rows.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CorrelationMatrix {
    /// Gyro names, in row order.
    pub names: Vec<String>,
    /// Row-major `n x n` correlation coefficients.
    pub values: Vec<f64>,
    /// The low-pass averaging time, s.
    pub averaging_s: f64,
    /// Block means each coefficient was computed from (one fewer differences).
    pub blocks: usize,
}

impl CorrelationMatrix {
    /// Coefficient between gyros `i` and `j`.
    pub fn get(&self, i: usize, j: usize) -> f64 {
        self.values[i * self.names.len() + j]
    }
}

/// Correlation of the series (deg/s, one per gyro, sampled every `tau0_s`): block means over
/// `averaging_s`, first differences of those, Pearson correlation. Needs at least 3 blocks.
pub fn correlation_matrix(
    names: &[String],
    series_dps: &[Vec<f64>],
    tau0_s: f64,
    averaging_s: f64,
) -> Result<CorrelationMatrix, AllanError> {
    if !(tau0_s.is_finite() && tau0_s > 0.0) {
        return Err(AllanError::BadPeriod(tau0_s));
    }
    let len = series_dps.iter().map(Vec::len).min().unwrap_or(0);
    let block = ((averaging_s / tau0_s).round() as usize).max(1);
    let blocks = len / block;
    if blocks < 3 {
        return Err(AllanError::TooShort {
            samples: len,
            deviation: super::Deviation::Oadev,
            needed: 3 * block,
            min_terms: 3,
        });
    }
    // Centred, normalised block means per gyro.
    let normalised: Vec<Vec<f64>> = series_dps
        .par_iter()
        .map(|s| {
            let block_means: Vec<f64> = s[..blocks * block]
                .chunks_exact(block)
                .map(|c| c.iter().sum::<f64>() / block as f64)
                .collect();
            let means: Vec<f64> = block_means.windows(2).map(|w| w[1] - w[0]).collect();
            let mu = means.iter().sum::<f64>() / means.len() as f64;
            let centred: Vec<f64> = means.iter().map(|m| m - mu).collect();
            let norm = centred.iter().map(|c| c * c).sum::<f64>().sqrt();
            centred
                .iter()
                .map(|c| if norm > 0.0 { c / norm } else { 0.0 })
                .collect()
        })
        .collect();
    let n = series_dps.len();
    let values: Vec<f64> = (0..n * n)
        .into_par_iter()
        .map(|k| {
            let (i, j) = (k / n, k % n);
            normalised[i]
                .iter()
                .zip(&normalised[j])
                .map(|(a, b)| a * b)
                .sum()
        })
        .collect();
    Ok(CorrelationMatrix {
        names: names.to_vec(),
        values,
        averaging_s,
        blocks,
    })
}
