//! The Kalman virtual gyro's steady-state gain: the discrete algebraic Riccati equation of the
//! observable coordinates (`c = omega + b`, F = H = I), solved by the structure-preserving
//! doubling algorithm, and the rate and bias gains recovered from it.

use faer::linalg::solvers::Solve;
use faer::{Mat, Side};
use raig_core::ResetError;

/// The steady-state gain (transposed, `n x (n+1)`) for process noise `q_per_s * dt_s` and
/// measurement noise `r`, from the discrete algebraic Riccati equation of the observable
/// coordinates `c = omega + b`, solved by the structure-preserving doubling algorithm.
pub fn steady_state_gain_t(
    q_per_s: &Mat<f64>,
    r: &Mat<f64>,
    dt_s: f64,
) -> Result<Mat<f64>, ResetError> {
    let n = r.nrows();
    let d = n + 1;
    let q_rate = q_per_s[(0, 0)] * dt_s;
    // Process noise of c: q_rate 1 1^T + Q_b.
    let qc = Mat::from_fn(n, n, |i, j| q_rate + q_per_s[(i + 1, j + 1)] * dt_s);
    let x = solve_dare_identity(&qc, r)?;
    // Gain of c: X (X + R)^-1 = ((X + R)^-1 X)^T.
    let s = &x + r;
    let llt_s = s
        .as_ref()
        .llt(Side::Lower)
        .map_err(|e| ResetError::NotPositiveDefinite {
            what: "the steady-state innovation covariance".into(),
            detail: format!("{e:?}"),
        })?;
    let kc_t = llt_s.solve(&x); // (X+R)^-1 X = Kc^T
    // Gain of omega: q_rate 1^T X^-1.
    let llt_x = x
        .as_ref()
        .llt(Side::Lower)
        .map_err(|e| ResetError::NotPositiveDefinite {
            what: "the steady-state predicted covariance".into(),
            detail: format!("{e:?} (is q_rate or q_bias zero?)"),
        })?;
    let x_inv_ones = llt_x.solve(Mat::<f64>::ones(n, 1));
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
