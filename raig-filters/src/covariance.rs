//! Covariances between gyros estimated from a calibration segment's residuals (the Kalman
//! filter's empirical correlation, the optimal linear combination's weights), and the uniform
//! correlation matrix `(1 - rho) I + rho 1 1^T`, with the checks that keep them usable.

use faer::{Mat, Side};
use raig_core::{ConfigError, InitialConditions, ResetError};
use serde::{Deserialize, Serialize};

/// Independent samples needed per gyro for an empirical covariance: at least `2 n` samples
/// (differences, for an Allan covariance) for `n` gyros, so that the estimate is positive
/// definite with room to spare.
pub const SAMPLES_PER_GYRO: usize = 2;

/// A correlation structure between the gyros' noise or drift.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "kebab-case", deny_unknown_fields)]
pub enum CorrelationSpec {
    /// `(1 - rho) I + rho 1 1^T`: every pair correlated by `rho` (0: independent gyros). For
    /// `n` gyros it is positive definite for `-1/(n-1) < rho < 1`.
    Uniform {
        /// The pairwise correlation.
        #[serde(default)]
        rho: f64,
    },
    /// The correlation matrix of the calibration segment's residuals (the paper's third case).
    Empirical,
}

impl Default for CorrelationSpec {
    fn default() -> Self {
        Self::Uniform { rho: 0.0 }
    }
}

impl CorrelationSpec {
    /// Check the spec for `n` gyros; `strict` also refuses a singular (rho = 1) matrix.
    pub fn validate_for(&self, n: usize, key: &str, strict: bool) -> Result<(), ConfigError> {
        if let Self::Uniform { rho } = *self {
            let lower = if n > 1 {
                -1.0 / (n as f64 - 1.0)
            } else {
                f64::NEG_INFINITY
            };
            let upper_ok = if strict { rho < 1.0 } else { rho <= 1.0 };
            if !(rho.is_finite() && rho > lower && upper_ok) {
                return Err(ConfigError::invalid(
                    format!("{key}.rho"),
                    format!(
                        "a correlation with -1/(n-1) = {lower:.6} < rho {} 1 for n = {n} gyros (the range where the matrix is positive definite)",
                        if strict { "<" } else { "<=" }
                    ),
                    rho,
                ));
            }
        }
        Ok(())
    }

    /// The `n x n` correlation matrix, from the residuals in `init` for `Empirical`.
    pub fn matrix(&self, init: &InitialConditions, what: &str) -> Result<Mat<f64>, ResetError> {
        let n = init.n_gyros();
        match *self {
            Self::Uniform { rho } => Ok(Mat::from_fn(n, n, |i, j| if i == j { 1.0 } else { rho })),
            Self::Empirical => {
                let cov = residual_covariance(init, 1, what)?;
                let sd: Vec<f64> = (0..n).map(|i| cov[(i, i)].sqrt()).collect();
                if let Some(i) = sd.iter().position(|s| *s <= 0.0 || !s.is_finite()) {
                    return Err(ResetError::NotPositiveDefinite {
                        what: what.to_string(),
                        detail: format!(
                            "gyro {i} has zero spread over the calibration segment, so its correlation is undefined"
                        ),
                    });
                }
                Ok(Mat::from_fn(n, n, |i, j| cov[(i, j)] / (sd[i] * sd[j])))
            }
        }
    }
}

/// Covariance of the residuals averaged over `m` samples, Allan-covariance style: half the
/// mean outer product of the differences of adjacent (overlapping) `m`-sample means; for
/// `m = 1` the plain sample covariance about the mean. Needs at least
/// `SAMPLES_PER_GYRO * n` independent values (`frames / m - 1` differences).
pub fn residual_covariance(
    init: &InitialConditions,
    m: usize,
    what: &str,
) -> Result<Mat<f64>, ResetError> {
    let n = init.n_gyros();
    let frames = init.residual_frames();
    let m = m.max(1);
    let independent = if m == 1 {
        frames.saturating_sub(1)
    } else {
        (frames / m).saturating_sub(1)
    };
    let needed_independent = (SAMPLES_PER_GYRO * n).max(10);
    if independent < needed_independent {
        let needed = if m == 1 {
            needed_independent + 1
        } else {
            (needed_independent + 1) * m
        };
        return Err(ResetError::TooFewFrames {
            what: format!("{what} (an empirical covariance of {n} gyros at {m} samples)"),
            needed,
            found: frames,
        });
    }
    let r = &init.residuals_dps[..frames * n];
    let mut cov = Mat::<f64>::zeros(n, n);
    if m == 1 {
        let mean: Vec<f64> = (0..n)
            .map(|i| r.chunks_exact(n).map(|f| f[i]).sum::<f64>() / frames as f64)
            .collect();
        for f in r.chunks_exact(n) {
            for j in 0..n {
                let dj = f[j] - mean[j];
                for i in j..n {
                    cov[(i, j)] += (f[i] - mean[i]) * dj;
                }
            }
        }
        let scale = 1.0 / (frames as f64 - 1.0);
        symmetrise_scaled(&mut cov, scale);
    } else {
        // Prefix sums per gyro, then differences of adjacent m-means at every start.
        let mut prefix = vec![0.0; (frames + 1) * n];
        for k in 0..frames {
            for i in 0..n {
                prefix[(k + 1) * n + i] = prefix[k * n + i] + r[k * n + i];
            }
        }
        let starts = frames + 1 - 2 * m;
        let mut d = vec![0.0; n];
        for k in 0..starts {
            for (i, di) in d.iter_mut().enumerate() {
                let a = prefix[(k + m) * n + i] - prefix[k * n + i];
                let b = prefix[(k + 2 * m) * n + i] - prefix[(k + m) * n + i];
                *di = (b - a) / m as f64;
            }
            for j in 0..n {
                for i in j..n {
                    cov[(i, j)] += d[i] * d[j];
                }
            }
        }
        symmetrise_scaled(&mut cov, 0.5 / starts as f64);
    }
    Ok(cov)
}

fn symmetrise_scaled(cov: &mut Mat<f64>, scale: f64) {
    let n = cov.nrows();
    for j in 0..n {
        for i in j..n {
            let v = cov[(i, j)] * scale;
            cov[(i, j)] = v;
            cov[(j, i)] = v;
        }
    }
}

/// Fail unless `matrix` is symmetric positive definite (a Cholesky factorisation exists).
pub fn require_positive_definite(matrix: &Mat<f64>, what: &str) -> Result<(), ResetError> {
    match matrix.as_ref().llt(Side::Lower) {
        Ok(_) => Ok(()),
        Err(e) => Err(ResetError::NotPositiveDefinite {
            what: what.to_string(),
            detail: format!("its Cholesky factorisation fails ({e:?})"),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn init_with(residuals: Vec<f64>, n: usize) -> InitialConditions {
        InitialConditions {
            residuals_dps: residuals,
            ..InitialConditions::zero_bias(n, 0.1, 0.01)
        }
    }

    #[test]
    fn sample_covariance_matches_a_hand_computation() {
        // Two gyros, four frames.
        let r = vec![1.0, 2.0, 3.0, 1.0, 5.0, 0.0, 7.0, 5.0];
        let mut init = init_with(r, 2);
        // Too few frames for the rule, so compute through the inner routine with a relaxed
        // count: replicate the frames to pass the check and compare with the formula.
        init.residuals_dps = init.residuals_dps.repeat(5);
        let cov = residual_covariance(&init, 1, "test").unwrap();
        let xs: Vec<(f64, f64)> = init
            .residuals_dps
            .chunks_exact(2)
            .map(|f| (f[0], f[1]))
            .collect();
        let k = xs.len() as f64;
        let (ma, mb) = (
            xs.iter().map(|x| x.0).sum::<f64>() / k,
            xs.iter().map(|x| x.1).sum::<f64>() / k,
        );
        let cab = xs.iter().map(|x| (x.0 - ma) * (x.1 - mb)).sum::<f64>() / (k - 1.0);
        let caa = xs.iter().map(|x| (x.0 - ma).powi(2)).sum::<f64>() / (k - 1.0);
        approx::assert_relative_eq!(cov[(0, 1)], cab, max_relative = 1e-12);
        approx::assert_relative_eq!(cov[(1, 0)], cab, max_relative = 1e-12);
        approx::assert_relative_eq!(cov[(0, 0)], caa, max_relative = 1e-12);
    }

    #[test]
    fn too_few_frames_is_an_error_naming_the_count() {
        let init = init_with(vec![0.5; 3 * 8], 3);
        let err = residual_covariance(&init, 1, "noise correlation").unwrap_err();
        assert!(
            matches!(err, ResetError::TooFewFrames { found: 8, .. }),
            "{err}"
        );
        assert!(err.to_string().contains("noise correlation"), "{err}");
    }

    #[test]
    fn uniform_rho_range_depends_on_n() {
        let spec = CorrelationSpec::Uniform { rho: -0.2 };
        assert!(spec.validate_for(5, "correlation", true).is_ok());
        let err = spec.validate_for(6, "correlation", true).unwrap_err();
        assert!(err.to_string().contains("correlation.rho"), "{err}");
        assert!(
            CorrelationSpec::Uniform { rho: 1.0 }
                .validate_for(3, "c", true)
                .is_err()
        );
        assert!(
            CorrelationSpec::Uniform { rho: 1.0 }
                .validate_for(3, "c", false)
                .is_ok()
        );
        assert!(
            CorrelationSpec::Uniform { rho: -0.99 }
                .validate_for(2, "c", true)
                .is_ok()
        );
    }
}
