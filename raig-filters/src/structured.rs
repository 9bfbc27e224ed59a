//! The exact time-varying Kalman virtual gyro in O(n) per step, for the models whose
//! covariances share one shape: the structure of identical gyros (Bayard and Ploen's case).
//!
//! # When it applies
//!
//! The dense filter (`kalman/`) has `x = [omega, b]`, `F = I`, `H = [1 | I]`, noise `R`,
//! drift `Q_b` and prior `P_0 = diag(p_rate, P_b)` with `omega` and `b` uncorrelated in `Q` and
//! `P_0`. The structured form needs, with `w = R^-1 1` and `m = 1^T R^-1 1`:
//!
//! - `Q_b = kappa R` for one `kappa >= 0` (the drift and the noise share the correlation C and
//!   one noise level: `R = sigma^2 C`, `Q_b = q_bias C`, `kappa = q_bias / sigma^2`);
//! - `P_b = pi_perp (R - 1 1^T / m) + pi_e 1 1^T / m` for two scalars (any `P_b = p R`, the
//!   default prior `R / frames`, and, for a uniform C, any `P_b = p I`).
//!
//! [`Structured::from_model`] checks both on the matrices (to 1e-12 relative) and says which
//! fails otherwise; the dense path then runs.
//!
//! # The algebra
//!
//! Whiten the readings with any square root `R = L L^T`: `y~ = L^-1 z = u omega + beta + e`,
//! `u = L^-1 1` (`|u|^2 = m`), `beta = L^-1 b`, `e ~ N(0, I)`. Then the drift of `beta` is
//! `kappa I dt` and its prior `pi_perp (I - e_u e_u^T) + pi_e e_u e_u^T` with `e_u = u / |u|`:
//! both isotropic on the complement of `u`. Split `beta = e_u beta_e + beta_perp`:
//!
//! - `beta_perp` is observed directly (`y~_perp = beta_perp + e_perp`), never sees `omega`, and
//!   its `n - 1` components share one scalar Kalman recursion, variance `s`:
//!   `s <- s + kappa dt`, `g = s / (s + 1)`, `s <- (1 - g)^2 s + g^2`;
//! - `omega` and `beta_e` see `y_e = e_u^T y~ = w^T z / |u|`. In the observable coordinates
//!   `c = |u| omega + beta_e` (so `y_e = c + e_e`) the 2 x 2 covariance is kept factored, as
//!   `P_cc`, the regression `h = P_wc / P_cc` and the conditional variance
//!   `v = P_ww - P_wc^2 / P_cc`. The update informs `c` alone, so `h` and `v` stay and
//!   `P_cc <- P_cc / (P_cc + 1)`, with gains `K_c = P_cc / (P_cc + 1)` (prior `P_cc`) and
//!   `K_w = h K_c`. The prediction adds `Q = dt [[q, |u| q], [|u| q, m q + kappa]]`
//!   (`q = q_rate`): `P_cc' = P_cc + Q_cc`, `h' = (h P_cc + Q_wc) / P_cc'` and
//!   `v' = v + (P_cc dt (q (h |u| - 1)^2 + h^2 kappa) + dt^2 q kappa) / P_cc'`. The prior is
//!   `P_cc = m p_rate + pi_e`, `h = |u| p_rate / P_cc`, `v = p_rate pi_e / P_cc`; the rate
//!   variance is `P_ww = v + h^2 P_cc`.
//!
//! The state stays in the dense filter's coordinates. With the per-gyro innovations
//! `y = z - omega 1 - b`, `c`'s innovation is `eps = w^T y / |u|`, and `omega <- omega + K_w eps`,
//! `b <- b + g y + alpha |u| eps 1` (the gain below, applied without forming it; the oblique
//! projector `I - 1 w^T / m` is what maps `b` to its `beta_perp` part). Every step is one pass
//! for `y`, one dot product and one pass over `b`; the rate variance is `P_ww`. The dense covariance,
//! when asked for, is `P_ww` for the rate, `(P_wc - |u| P_ww) / |u| 1` for the rate-bias
//! covariance and `var(beta_e) 1 1^T / m + s (R - 1 1^T / m)` for the biases,
//! `var(beta_e) = P_cc - 2 |u| P_wc + m P_ww`; the gain `K^T` has row `j`
//! `[K_w w_j / |u|, g e_j + alpha w_j 1^T]` with `alpha = (K_c - |u| K_w - g) / m`.
//!
//! Exact for any `dt` sequence. Every number of the recursion is a sum or ratio of
//! non-negative terms, so the covariances stay symmetric and positive semi-definite by
//! construction, and no step subtracts large numbers: with an uninformative rate prior
//! (`p_rate = 1e4 (deg/s)^2` against a posterior near `1e-3`) the dense Joseph form loses about
//! seven digits of the rate variance in its first update, the factored form none.

use faer::linalg::solvers::Solve;
use faer::{Mat, Side};
use raig_core::lanes::dot8;

/// Relative tolerance of the structure checks.
const STRUCTURE_TOLERANCE: f64 = 1e-12;

/// The structured recursion's numbers (see the module docs for the symbols).
#[derive(Clone, Debug, PartialEq)]
pub struct Structured {
    w: Vec<f64>,
    m: f64,
    norm_u: f64,
    kappa: f64,
    q_rate: f64,
    /// The 2 x 2 covariance of `(omega, c)` as `P_cc`, the regression `h = P_wc / P_cc` of
    /// `omega` on `c` and the conditional variance `v = P_ww - P_wc^2 / P_cc`.
    p_cc: f64,
    h: f64,
    v: f64,
    /// The variance of each `beta_perp` component.
    s: f64,
    /// The last update's gains.
    k_w: f64,
    k_c: f64,
    g: f64,
}

/// The parts of the dense model the structured form reads (row-major, as `KalmanModel`).
#[derive(Clone, Copy, Debug)]
pub struct DenseParts<'a> {
    /// Gyros.
    pub n: usize,
    /// Process noise per second, `(n+1) x (n+1)`.
    pub q_per_s: &'a [f64],
    /// Measurement noise covariance, `n x n`.
    pub r: &'a [f64],
    /// Initial covariance, `(n+1) x (n+1)`.
    pub p0: &'a [f64],
}

fn close(a: f64, b: f64, scale: f64) -> bool {
    (a - b).abs() <= STRUCTURE_TOLERANCE * scale
}

impl Structured {
    /// The structured form of a dense model, or why it has none (the reason names the matrix
    /// and the entry that breaks the structure).
    pub fn from_model(parts: DenseParts<'_>) -> Result<Self, String> {
        let n = parts.n;
        let d = n + 1;
        let (q, r, p0) = (parts.q_per_s, parts.r, parts.p0);
        if n == 0 || q.len() != d * d || r.len() != n * n || p0.len() != d * d {
            return Err(format!("sizes do not match {n} gyros"));
        }
        for j in 1..d {
            if q[j] != 0.0 || q[j * d] != 0.0 {
                return Err(format!(
                    "the process noise couples the rate and bias {}",
                    j - 1
                ));
            }
            if p0[j] != 0.0 || p0[j * d] != 0.0 {
                return Err(format!(
                    "the initial covariance couples the rate and bias {}",
                    j - 1
                ));
            }
        }
        let r_mat = Mat::from_fn(n, n, |i, j| r[i * n + j]);
        let llt = r_mat
            .as_ref()
            .llt(Side::Lower)
            .map_err(|e| format!("R is not positive definite ({e:?})"))?;
        let w_mat = llt.solve(Mat::<f64>::ones(n, 1));
        let w: Vec<f64> = (0..n).map(|i| w_mat[(i, 0)]).collect();
        let m: f64 = w.iter().sum();
        if !(m.is_finite() && m > 0.0) {
            return Err(format!("1^T R^-1 1 = {m} is not positive"));
        }
        let qb = |i: usize, j: usize| q[(i + 1) * d + j + 1];
        let pb = |i: usize, j: usize| p0[(i + 1) * d + j + 1];
        // Q_b = kappa R.
        let kappa = qb(0, 0) / r[0];
        let q_scale = (0..n * n)
            .map(|k| qb(k / n, k % n).abs())
            .fold(0.0, f64::max);
        for i in 0..n {
            for j in 0..n {
                if !close(qb(i, j), kappa * r[i * n + j], q_scale) {
                    return Err(format!(
                        "the drift covariance is not proportional to R (entry ({i}, {j}): {} against {} R = {}): noise and drift need one correlation and every gyro one noise level",
                        qb(i, j),
                        kappa,
                        kappa * r[i * n + j]
                    ));
                }
            }
        }
        if !(kappa.is_finite() && kappa >= 0.0) {
            return Err(format!("the drift-to-noise ratio {kappa} is not >= 0"));
        }
        // P_b = pi_perp (R - 1 1^T / m) + pi_e 1 1^T / m: P_b w = pi_e 1, the trace gives pi_perp.
        let pw: Vec<f64> = (0..n)
            .map(|i| (0..n).map(|j| pb(i, j) * w[j]).sum())
            .collect();
        let pi_e = pw.iter().sum::<f64>() / n as f64;
        let trace_r: f64 = (0..n).map(|i| r[i * n + i]).sum();
        let trace_p: f64 = (0..n).map(|i| pb(i, i)).sum();
        let pi_perp = if n > 1 {
            (trace_p - pi_e * n as f64 / m) / (trace_r - n as f64 / m)
        } else {
            0.0
        };
        let p_scale = (0..n * n)
            .map(|k| pb(k / n, k % n).abs())
            .fold(0.0, f64::max);
        for i in 0..n {
            for j in 0..n {
                let want = pi_perp * (r[i * n + j] - 1.0 / m) + pi_e / m;
                if !close(pb(i, j), want, p_scale) {
                    return Err(format!(
                        "the initial bias covariance has another shape than R (entry ({i}, {j}): {} against {want}): use the default bias prior, or one p_bias with a uniform correlation",
                        pb(i, j)
                    ));
                }
            }
        }
        if !(pi_e >= 0.0 && pi_perp >= 0.0) {
            return Err(format!(
                "the initial bias covariance is not positive semi-definite (pi_e = {pi_e}, pi_perp = {pi_perp})"
            ));
        }
        let norm_u = m.sqrt();
        let p_rate = p0[0];
        Ok(Self {
            w,
            m,
            norm_u,
            kappa,
            q_rate: q[0],
            p_cc: m * p_rate + pi_e,
            h: norm_u * p_rate / (m * p_rate + pi_e),
            v: p_rate * pi_e / (m * p_rate + pi_e),
            s: pi_perp,
            k_w: 0.0,
            k_c: 0.0,
            g: 0.0,
        })
    }

    /// Predict over `dt_s`: `P += dt Q` in the structured coordinates (every term a sum of
    /// non-negative numbers, see the module docs).
    pub fn predict(&mut self, dt_s: f64) {
        let (q, kappa, norm_u) = (self.q_rate, self.kappa, self.norm_u);
        let (p_cc, h) = (self.p_cc, self.h);
        let q_cc = (self.m * q + kappa) * dt_s;
        let q_wc = norm_u * q * dt_s;
        let p_cc_next = p_cc + q_cc;
        let lean = h * norm_u - 1.0;
        let form = (q * lean * lean + h * h * kappa) * dt_s;
        self.v += (p_cc * form + q * kappa * dt_s * dt_s) / p_cc_next;
        self.h = (h * p_cc + q_wc) / p_cc_next;
        self.p_cc = p_cc_next;
        self.s += kappa * dt_s;
    }

    /// Update the covariances and gains after a [`predict`](Self::predict): the reading
    /// informs `c` only, so `h` and `v` stay and `P_cc <- P_cc / (P_cc + 1)`.
    pub fn update_covariance(&mut self) {
        let k_c = self.p_cc / (self.p_cc + 1.0);
        self.k_w = self.h * k_c;
        self.k_c = k_c;
        self.p_cc = k_c;
        let g = self.s / (self.s + 1.0);
        self.s = g;
        self.g = g;
    }

    /// `x += K (z - H x)` with the current gains; `x = [omega, b]`; `innovation` is scratch
    /// of `n` values (it holds `z - H x` afterwards).
    pub fn update_state(&self, z: &[f64], x: &mut [f64], innovation: &mut [f64]) {
        let (omega, b) = x.split_first_mut().expect("a rate state");
        for ((y, z), b) in innovation.iter_mut().zip(z).zip(b.iter()) {
            *y = z - *omega - b;
        }
        let eps = dot8(&self.w, innovation) / self.norm_u;
        *omega += self.k_w * eps;
        let common = eps * self.norm_u * self.alpha();
        let g = self.g;
        for (b, y) in b.iter_mut().zip(innovation.iter()) {
            *b += g * y + common;
        }
    }

    /// The rate's variance, (deg/s)^2.
    pub fn rate_variance(&self) -> f64 {
        self.v + self.h * self.h * self.p_cc
    }

    /// `alpha` of the gain (module docs).
    fn alpha_of(k_w: f64, k_c: f64, g: f64, norm_u: f64, m: f64) -> f64 {
        (k_c - norm_u * k_w - g) / m
    }

    /// `alpha` of the current gain.
    fn alpha(&self) -> f64 {
        Self::alpha_of(self.k_w, self.k_c, self.g, self.norm_u, self.m)
    }

    /// The largest entry of `K^T` and the largest change against `previous` gains
    /// `(k_w, k_c, g)`, without forming either (the dense filter's freeze criterion).
    pub fn gain_change(&self, previous: (f64, f64, f64)) -> (f64, f64) {
        let (norm_u, m) = (self.norm_u, self.m);
        let alpha = self.alpha();
        let (pk_w, pk_c, pg) = previous;
        let p_alpha = Self::alpha_of(pk_w, pk_c, pg, norm_u, m);
        let n = self.w.len();
        let (mut largest, mut change) = (0.0f64, 0.0f64);
        for &wj in &self.w {
            let entries = [
                (self.k_w * wj / norm_u, pk_w * wj / norm_u),
                (self.g + alpha * wj, pg + p_alpha * wj),
            ];
            for (now, before) in entries {
                largest = largest.max(now.abs());
                change = change.max((now - before).abs());
            }
            if n > 1 {
                largest = largest.max((alpha * wj).abs());
                change = change.max(((alpha - p_alpha) * wj).abs());
            }
        }
        (largest, change)
    }

    /// The current gains `(k_w, k_c, g)`.
    pub fn gains(&self) -> (f64, f64, f64) {
        (self.k_w, self.k_c, self.g)
    }

    /// The gain transposed (`n x (n+1)`), as the dense filter holds it.
    pub fn gain_transposed(&self) -> Mat<f64> {
        let n = self.w.len();
        let mut kt = Mat::zeros(n, n + 1);
        self.write_gain_transposed(&mut kt);
        kt
    }

    /// [`gain_transposed`](Self::gain_transposed) into `kt` (`n x (n+1)`), without allocating.
    pub fn write_gain_transposed(&self, kt: &mut Mat<f64>) {
        let alpha = self.alpha();
        for (j, &wj) in self.w.iter().enumerate() {
            kt[(j, 0)] = self.k_w * wj / self.norm_u;
            for i in 1..kt.ncols() {
                kt[(j, i)] = alpha * wj + if i - 1 == j { self.g } else { 0.0 };
            }
        }
    }

    /// The dense covariance of `[omega, b]`, given `R` (`n x n`).
    pub fn covariance(&self, r: &Mat<f64>) -> Mat<f64> {
        let n = self.w.len();
        let mut p = Mat::zeros(n + 1, n + 1);
        self.write_covariance(r, &mut p);
        p
    }

    /// [`covariance`](Self::covariance) into `p` (`(n+1) x (n+1)`), without allocating.
    pub fn write_covariance(&self, r: &Mat<f64>, p: &mut Mat<f64>) {
        let p_ww = self.rate_variance();
        let p_wc = self.h * self.p_cc;
        let var_e = self.p_cc - 2.0 * self.norm_u * p_wc + self.m * p_ww;
        let cross = (p_wc - self.norm_u * p_ww) / self.norm_u;
        let common = var_e / self.m;
        let d = p.nrows();
        for j in 0..d {
            for i in 0..d {
                p[(i, j)] = match (i, j) {
                    (0, 0) => p_ww,
                    (0, _) | (_, 0) => cross,
                    _ => common + self.s * (r[(i - 1, j - 1)] - 1.0 / self.m),
                };
            }
        }
    }

    /// Every covariance number finite and the factors non-negative: the 2 x 2 block
    /// (`P_cc >= 0`, `v >= 0`) and the scalar are positive semi-definite.
    pub fn is_positive_semi_definite(&self) -> bool {
        [self.p_cc, self.h, self.v, self.s]
            .iter()
            .all(|x| x.is_finite())
            && self.p_cc >= 0.0
            && self.v >= 0.0
            && self.s >= 0.0
    }
}
