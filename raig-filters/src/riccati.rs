//! The Kalman virtual gyro's steady-state gain: the discrete algebraic Riccati equation of the
//! observable coordinates (`c = omega + b`, F = H = I), solved by the structure-preserving
//! doubling algorithm in a basis whose first axis is the gyros' common mode, and the rate and
//! bias gains recovered from it.
//!
//! Why that basis: the process noise of `c` is `q_rate 1 1^T + Q_b`, where the rate's `q_rate`
//! is many orders of magnitude above the biases' `Q_b`, so the Riccati solution `X` has one
//! eigenvalue about `n q_rate` (along `1`) and the others about `sqrt(Q_b R)`. Written in the
//! gyros' own coordinates every entry of `X` carries `q_rate`, the small eigenvalues are lost
//! to rounding (relative errors of 1e-7 to 1e-5 at n = 72 against the converged time-varying
//! gain), and one ulp of `R` moved the gain as much. After the reflection that takes `1 / sqrt(n)`
//! to the first axis, `q_rate` sits in one diagonal entry and the rest of the problem keeps its
//! own scale.

use faer::linalg::solvers::Solve;
use faer::{Mat, Side};
use raig_core::ResetError;

/// The steady-state gain (transposed, `n x (n+1)`) for process noise `q_per_s * dt_s` and
/// measurement noise `r`, from the discrete algebraic Riccati equation of the observable
/// coordinates `c = omega + b`, solved by the structure-preserving doubling algorithm in the
/// common-mode basis (module docs).
pub fn steady_state_gain_t(
    q_per_s: &Mat<f64>,
    r: &Mat<f64>,
    dt_s: f64,
) -> Result<Mat<f64>, ResetError> {
    let n = r.nrows();
    let d = n + 1;
    let q_rate = q_per_s[(0, 0)] * dt_s;
    let u = common_mode_reflection(n);
    // In the reflected basis (v' = U v; U is symmetric and orthogonal): the process noise of
    // c, U Q_b U + n q_rate e_0 e_0^T, and the measurement noise U R U, symmetrised.
    let symmetric = |m: Mat<f64>| Mat::from_fn(n, n, |i, j| 0.5 * (m[(i, j)] + m[(j, i)]));
    let q_bias = Mat::from_fn(n, n, |i, j| q_per_s[(i + 1, j + 1)] * dt_s);
    let mut qc = symmetric(&u * &q_bias * &u);
    qc[(0, 0)] += n as f64 * q_rate;
    let rc = symmetric(&u * r * &u);
    let x = solve_dare_identity(&qc, &rc)?;
    // Gain of c: X (X + R)^-1 = ((X + R)^-1 X)^T, back in the gyros' basis.
    let s = &x + &rc;
    let llt_s = s
        .as_ref()
        .llt(Side::Lower)
        .map_err(|e| ResetError::NotPositiveDefinite {
            what: "the steady-state innovation covariance".into(),
            detail: format!("{e:?}"),
        })?;
    let kc_t = &u * llt_s.solve(&x) * &u; // (X+R)^-1 X = Kc^T
    // Gain of omega: q_rate 1^T X^-1, with U 1 = sqrt(n) e_0.
    let llt_x = x
        .as_ref()
        .llt(Side::Lower)
        .map_err(|e| ResetError::NotPositiveDefinite {
            what: "the steady-state predicted covariance".into(),
            detail: format!("{e:?} (is q_rate or q_bias zero?)"),
        })?;
    let mut ones = Mat::<f64>::zeros(n, 1);
    ones[(0, 0)] = (n as f64).sqrt();
    let x_inv_ones = &u * llt_x.solve(&ones);
    let mut kt = Mat::zeros(n, d);
    for j in 0..n {
        let k_omega = q_rate * x_inv_ones[(j, 0)];
        kt[(j, 0)] = k_omega;
        for i in 0..n {
            kt[(j, i + 1)] = kc_t[(j, i)] - k_omega;
        }
    }
    Ok(kt)
}

/// The Householder reflection `U = I - 2 v v^T / (v^T v)`, `v = e_0 - 1 / sqrt(n)`: symmetric,
/// orthogonal, and `U e_0 = 1 / sqrt(n)` (the identity for one gyro).
fn common_mode_reflection(n: usize) -> Mat<f64> {
    let unit = 1.0 / (n as f64).sqrt();
    let v: Vec<f64> = (0..n).map(|i| f64::from(u8::from(i == 0)) - unit).collect();
    let vv: f64 = v.iter().map(|x| x * x).sum();
    Mat::from_fn(n, n, |i, j| {
        let identity = f64::from(u8::from(i == j));
        if vv > 0.0 {
            identity - 2.0 * v[i] * v[j] / vv
        } else {
            identity
        }
    })
}

/// The stabilising solution `X` (the predicted covariance) of `X = X - X (X + R)^-1 X + Q`
/// (F = H = I) by the structure-preserving doubling algorithm.
fn solve_dare_identity(q: &Mat<f64>, r: &Mat<f64>) -> Result<Mat<f64>, ResetError> {
    let n = q.nrows();
    let r_llt = r
        .as_ref()
        .llt(Side::Lower)
        .map_err(|e| ResetError::NotPositiveDefinite {
            what: "the measurement noise covariance R".into(),
            detail: format!("{e:?}"),
        })?;
    let identity = Mat::<f64>::identity(n, n);
    let mut a = identity.clone();
    let mut g = r_llt.solve(&identity);
    let mut h = q.clone();
    for _ in 0..200 {
        let w = &identity + &g * &h;
        let lu = w.as_ref().partial_piv_lu();
        let w_a = lu.solve(&a);
        let w_g = lu.solve(&g);
        let a_next = &a * &w_a;
        let g_next = &g + &a * &w_g * a.transpose();
        let h_next = &h + a.transpose() * &h * &w_a;
        let change = (&h_next - &h).norm_l2();
        let size = h_next.norm_l2();
        a = a_next;
        g = g_next;
        h = h_next;
        if !size.is_finite() {
            break;
        }
        if change <= 1e-15 * size {
            // Symmetrise away rounding.
            let hs = Mat::from_fn(n, n, |i, j| 0.5 * (h[(i, j)] + h[(j, i)]));
            return Ok(hs);
        }
    }
    Err(ResetError::NotPositiveDefinite {
        what: "the steady-state Riccati equation".into(),
        detail: "the doubling algorithm did not converge (is q_bias or q_rate zero?)".into(),
    })
}
