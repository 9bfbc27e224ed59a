//! Confidence intervals of deviation values: equivalent degrees of freedom (EDF) by the simple
//! noise-dependent formulas of NIST SP 1065 Table 5 (Stein 1985) and chi-squared bounds.
//!
//! The dominant noise type at each tau is identified from the curve's local log-log slope
//! mu = 2 * d ln(sigma) / d ln(tau) (alpha = -mu - 1). Table 5 is derived for the overlapping
//! Allan deviation; raig applies it to OADEV, and, as a stated approximation, to MDEV and
//! OHDEV. The non-overlapping ADEV and HDEV use their number of terms as EDF.

use statrs::distribution::{ChiSquared, ContinuousCDF};

/// One-sigma confidence, erf(1/sqrt(2)).
pub const ONE_SIGMA: f64 = 0.682_689_492_137_086;

/// How raig computes EDF, for reports.
pub const EDF_METHOD: &str = "NIST SP 1065 Table 5 simple EDF (Stein 1985) with the noise type from the local slope; \
ADEV and HDEV: number of terms; MDEV and OHDEV: the Table 5 formula as an approximation";

/// Noise exponent alpha (S_y ~ f^alpha) from the log-log slope of sigma.
pub(crate) fn alpha_from_slope(slope: f64) -> i32 {
    let mu = 2.0 * slope;
    if !mu.is_finite() {
        0
    } else if mu <= -1.5 {
        2
    } else if mu <= -0.5 {
        0
    } else if mu <= 0.5 {
        -1
    } else {
        -2
    }
}

/// NIST SP 1065 Table 5: EDF of the overlapping Allan variance for `n` phase points at factor
/// `m` under power-law noise `alpha`.
pub fn edf_table5(n: f64, m: f64, alpha: i32) -> f64 {
    match alpha {
        2 => (n + 1.0) * (n - 2.0 * m) / (2.0 * (n - m)),
        1 => {
            let a = ((n - 1.0) / (2.0 * m)).ln();
            let b = ((2.0 * m + 1.0) * (n - 1.0) / 4.0).ln();
            (a * b).sqrt().exp()
        }
        0 => {
            (3.0 * (n - 1.0) / (2.0 * m) - 2.0 * (n - 2.0) / n)
                * (4.0 * m * m / (4.0 * m * m + 5.0))
        }
        -1 => {
            if m == 1.0 {
                2.0 * (n - 2.0) / (2.3 * n - 4.9)
            } else {
                5.0 * n * n / (4.0 * m * (n + 3.0 * m))
            }
        }
        _ => {
            (n - 2.0) / (m * (n - 3.0) * (n - 3.0))
                * ((n - 1.0) * (n - 1.0) - 3.0 * m * (n - 1.0) + 4.0 * m * m)
        }
    }
}

/// Chi-squared interval of a deviation with `edf` degrees of freedom at `confidence`.
pub fn interval(dev: f64, edf: f64, confidence: f64) -> (f64, f64) {
    let tail = (1.0 - confidence) / 2.0;
    match ChiSquared::new(edf) {
        Ok(chi2) => {
            let lo = dev * (edf / chi2.inverse_cdf(1.0 - tail)).sqrt();
            let hi = dev * (edf / chi2.inverse_cdf(tail)).sqrt();
            (lo, hi)
        }
        // edf validated positive by the caller; keep the point without an interval otherwise.
        Err(_) => (dev, dev),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interval_brackets_the_value_and_narrows_with_edf() {
        let (lo, hi) = interval(1.0, 10.0, ONE_SIGMA);
        assert!(lo < 1.0 && hi > 1.0);
        let (lo2, hi2) = interval(1.0, 1000.0, ONE_SIGMA);
        assert!(lo2 > lo && hi2 < hi);
        // For large edf the one-sigma half-width of a deviation is about 1/sqrt(2 edf).
        approx::assert_relative_eq!(
            hi2 - 1.0,
            1.0 / (2.0f64 * 1000.0).sqrt(),
            max_relative = 0.05
        );
    }

    #[test]
    fn white_fm_edf_matches_table5_by_hand() {
        // N = 1001 phase points, m = 10: (3*1000/20 - 2*999/1001) * 400/405.
        let expected = (150.0 - 2.0 * 999.0 / 1001.0) * 400.0 / 405.0;
        approx::assert_relative_eq!(edf_table5(1001.0, 10.0, 0), expected, max_relative = 1e-12);
    }
}
