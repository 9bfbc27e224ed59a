//! The Kalman filter's dense time-varying recursion: Joseph-form predict and update in
//! O(n^3) a step, the fixed-gain state update, and the test that a frozen gain has converged.

use faer::dyn_stack::MemStack;
use faer::linalg::cholesky::llt::factor::{LltRegularization, cholesky_in_place};
use faer::linalg::cholesky::llt::solve::solve_in_place;
use faer::linalg::matmul::matmul;
use faer::{Accum, Par};

use super::{EXCLUDED_INFLATION, GainMode, KalmanFilter};
use raig_core::lanes::dot8;

impl KalmanFilter {
    /// One time-varying predict/update; returns false (and leaves the prediction) when the
    /// innovation covariance cannot be factorised.
    pub(super) fn time_varying_step(&mut self, z: &[f64], dt_s: f64, masked: bool) -> bool {
        let n = self.n;
        let d = n + 1;
        // Predict: F = I, P += dt Q. (Column slices: contiguous, vectorised, no index checks.)
        for j in 0..d {
            let q = self.q_per_s.col_as_slice(j);
            for (p, q) in self.p.col_as_slice_mut(j).iter_mut().zip(q) {
                *p += dt_s * q;
            }
        }
        // U = P H^T (d x n), S = H U + R (n x n), exploiting H = [1 | I].
        let p0: &[f64] = self.p.col_as_slice(0);
        for j in 0..n {
            let pj = self.p.col_as_slice(j + 1);
            for ((u, a), b) in self.u.col_as_slice_mut(j).iter_mut().zip(p0).zip(pj) {
                *u = a + b;
            }
        }
        for j in 0..n {
            let u = self.u.col_as_slice(j);
            let r = self.r.col_as_slice(j);
            for ((s, u_i), r) in self.s.col_as_slice_mut(j).iter_mut().zip(&u[1..]).zip(r) {
                *s = u[0] + u_i + r;
            }
        }
        if masked {
            for (j, on) in self.faults.active().iter().enumerate() {
                if !on {
                    self.s[(j, j)] *= 1.0 + EXCLUDED_INFLATION;
                }
            }
        }
        let stack = MemStack::new(&mut self.stack);
        if cholesky_in_place(
            self.s.as_mut(),
            LltRegularization::default(),
            Par::Seq,
            stack,
            Default::default(),
        )
        .is_err()
        {
            return false;
        }
        // K^T = S^-1 U^T.
        if self.params.gain == GainMode::Freeze {
            self.kt_previous.copy_from(&self.kt);
        }
        self.kt.copy_from(self.u.transpose());
        solve_in_place(
            self.s.as_ref(),
            self.kt.as_mut(),
            Par::Seq,
            MemStack::new(&mut []),
        );
        self.update_state(z, masked);
        // Joseph form: P = (I - K H) P (I - K H)^T + K R K^T, with (I - K H) P = P - K U^T
        // (H P = U^T as P is symmetric) and (A P) H^T formed like U. The two trailing terms
        // share their right factor: (A P) (I - K H)^T + K R K^T = A P - (A P H^T - K R) K^T,
        // one product instead of two (an identity for any K, not the optimal-gain shortcut).
        // P becomes A P in place (U holds what is left of the prediction).
        matmul(
            self.p.as_mut(),
            Accum::Add,
            self.kt.transpose(),
            self.u.transpose(),
            -1.0,
            Par::Seq,
        );
        let p0: &[f64] = self.p.col_as_slice(0);
        for j in 0..n {
            let pj = self.p.col_as_slice(j + 1);
            for ((v, a), b) in self.v.col_as_slice_mut(j).iter_mut().zip(p0).zip(pj) {
                *v = a + b;
            }
        }
        if self.r_diagonal {
            // V -= K R with R diagonal: row j of K^T scaled into column j of V.
            for j in 0..n {
                let rj = self.r[(j, j)];
                let v = self.v.col_as_slice_mut(j);
                for (i, v_i) in v.iter_mut().enumerate() {
                    *v_i -= self.kt[(j, i)] * rj;
                }
            }
        } else {
            matmul(
                self.v.as_mut(),
                Accum::Add,
                self.kt.transpose(),
                self.r.as_ref(),
                -1.0,
                Par::Seq,
            );
        }
        matmul(
            self.p.as_mut(),
            Accum::Add,
            self.v.as_ref(),
            self.kt.as_ref(),
            -1.0,
            Par::Seq,
        );
        true
    }

    /// `x += K (z - H x)` with the current gain; with `masked`, a faulty gyro's innovation is
    /// zero (time-varying gain, which already leaves it out) or the active gyros' mean
    /// (a fixed gain, which does not).
    pub(super) fn update_state(&mut self, z: &[f64], masked: bool) {
        let n = self.n;
        let d = n + 1;
        for (j, y) in self.innovation.iter_mut().enumerate() {
            *y = z[j] - self.x[0] - self.x[j + 1];
        }
        if masked {
            let active = self.faults.active();
            let (mut sum, mut m) = (0.0, 0usize);
            for (y, on) in self.innovation.iter().zip(active) {
                if *on {
                    sum += y;
                    m += 1;
                }
            }
            let fill = if self.gain_fixed && m > 0 {
                sum / m as f64
            } else {
                0.0
            };
            for (y, on) in self.innovation.iter_mut().zip(active) {
                if !on {
                    *y = fill;
                }
            }
        }
        for i in 0..d {
            self.x[i] += dot8(self.kt.col_as_slice(i), &self.innovation);
        }
    }

    pub(super) fn gain_converged(&self) -> bool {
        let mut largest = 0.0f64;
        let mut change = 0.0f64;
        for j in 0..self.n + 1 {
            for i in 0..self.n {
                largest = largest.max(self.kt[(i, j)].abs());
                change = change.max((self.kt[(i, j)] - self.kt_previous[(i, j)]).abs());
            }
        }
        self.steps > 1 && change <= self.params.freeze_tolerance * largest
    }
}
