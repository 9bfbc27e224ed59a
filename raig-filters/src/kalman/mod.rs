//! The Kalman-filter "virtual gyro" of Bayard and Ploen: one rate state and one bias per gyro,
//! time-varying (Joseph-form update) or steady-state (gain from the discrete algebraic Riccati
//! equation), with uniform or empirical correlations between the gyros' noise and drift.
//!
//! The model, exactly:
//!
//! - state `x = [omega, b_1, ..., b_n]` (deg/s), `x_{k+1} = x_k + w_k`,
//!   `w_k ~ N(0, Q)`, `Q = dt * blockdiag(q_rate, q_bias * C_w)`; `q_rate` is the rate's
//!   random walk ((deg/s)^2/s; the uninformative motion model, large by default) and `q_bias`
//!   the biases' (the rate random walk of each gyro);
//! - `z_k = H x_k + v_k`, `H = [1 | I_n]`, `R = S C_v S` with `S = diag(sigma_i)`;
//! - `C_v`, `C_w`: uniform `(1 - rho) I + rho 1 1^T` or the empirical correlation of the
//!   calibration segment's residuals; by default one choice for both;
//! - `x_0 = [0, calibrated biases]`, `P_0 = blockdiag(p_rate, P_b)` with `P_b = R / frames`
//!   (the covariance of the calibration's mean under the noise model) or `p_bias I` when set;
//! - `S = sigma I` when the gyros are modelled as identical (`sigma_dps`, or `noise_level =
//!   "pooled"`: the root mean square of the calibration's sigmas).
//!
//! The time-varying recursion runs dense (Joseph form, O(n^3) a step) or, when the model has
//! identical gyros and one correlation for noise and drift, structured (`structured.rs`: the
//! same estimates and covariances in O(n) a step); `algorithm = "auto"` picks it.
//!
//! `omega` and the common part of the biases are not separately observable (adding `d` to the
//! rate and `-d` to every bias changes no reading), so the rate's variance grows without bound
//! while the gain converges; the steady-state gain is therefore computed in the observable
//! coordinates `c_i = omega + b_i`, where the Riccati equation has a stabilising solution
//! (`riccati.rs`, in a basis whose first axis is their common mode, which keeps it well
//! conditioned when the rate's process noise is orders above the biases').

use faer::dyn_stack::MemBuffer;
use faer::linalg::cholesky::llt::factor::cholesky_in_place_scratch;
use faer::{Mat, Par};
use raig_core::{
    ArrayShape, FilterDiagnostics, Frame, InitialConditions, RateEstimate, RateFilter, ResetError,
};
use serde::{Deserialize, Serialize};

use crate::covariance::{CorrelationSpec, require_positive_definite};
use crate::faults::FaultMonitor;
use crate::structured::{DenseParts, Structured};

mod config;
mod joseph;

pub use crate::riccati::steady_state_gain_t;
pub use config::KalmanFilterConfig;

/// How much a faulty gyro's innovation variance is inflated, relative to its own, to leave it
/// out of the time-varying update (its gain becomes ~1e-12 of what it was; the Joseph form
/// keeps the covariance exact for that gain).
const EXCLUDED_INFLATION: f64 = 1e12;

/// The rate random walk used for an uninformative motion model, (deg/s)^2/s: a 10 deg/s
/// standard deviation per step at 100 Hz, far above any motion the filter must follow.
pub const DEFAULT_Q_RATE_DPS2_PER_S: f64 = 1.0e4;

/// The initial rate variance, (deg/s)^2: the calibration says nothing about the rate when the
/// run starts.
pub const DEFAULT_P_RATE_DPS2: f64 = 1.0e4;

/// How the gain is obtained.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GainMode {
    /// Predict and update the covariance every step (Joseph form).
    #[default]
    TimeVarying,
    /// The steady-state gain, solved once from the discrete algebraic Riccati equation at the
    /// nominal sample period.
    SteadyState,
    /// Time-varying until the gain changes by less than `freeze_tolerance` (relative, largest
    /// entry) from one step to the next, then frozen.
    Freeze,
}

/// Which algorithm runs the time-varying recursion.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum KalmanAlgorithm {
    /// The structured O(n) recursion when the model has its structure (identical gyros: one
    /// noise level, one correlation for noise and drift), the dense one otherwise.
    #[default]
    Auto,
    /// The dense Joseph form, O(n^3) per step, for any model.
    Dense,
    /// The structured O(n) recursion (`structured.rs`); a model without its structure is
    /// refused.
    Structured,
}

impl KalmanAlgorithm {
    /// The name used in configs and diagnostics.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Auto => "auto",
            Self::Dense => "dense",
            Self::Structured => "structured",
        }
    }
}

/// Where each gyro's noise level comes from when `sigma_dps` is not set.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum NoiseLevel {
    /// Each gyro's own calibration standard deviation.
    #[default]
    PerGyro,
    /// One level for every gyro, the root mean square of the calibration's standard
    /// deviations: Bayard and Ploen's identical gyros.
    Pooled,
}

/// The resolved numbers of a Kalman filter (what a config becomes once the models have given
/// their linear-Gaussian forms).
#[derive(Clone, Debug, PartialEq)]
pub struct KalmanParams {
    /// Shared per-sample noise sigma, deg/s; `None`: each gyro's calibration standard deviation.
    pub sigma_dps: Option<f64>,
    /// Rate random walk, (deg/s)^2/s.
    pub q_rate_dps2_per_s: f64,
    /// Bias random walk, (deg/s)^2/s.
    pub q_bias_dps2_per_s: f64,
    /// Initial rate variance, (deg/s)^2.
    pub p_rate_dps2: f64,
    /// Initial bias variance, (deg/s)^2, the same for every gyro and uncorrelated; `None`:
    /// `R / frames` of the calibration (the covariance of a mean over the segment under the
    /// noise model), or `R` without one.
    pub p_bias_dps2: Option<f64>,
    /// Where the noise levels come from when `sigma_dps` is `None`.
    pub noise_level: NoiseLevel,
    /// Correlation of the measurement noise, `C_v`.
    pub noise_correlation: CorrelationSpec,
    /// Correlation of the bias drift, `C_w`.
    pub drift_correlation: CorrelationSpec,
    /// How the gain is obtained.
    pub gain: GainMode,
    /// Relative gain change below which `GainMode::Freeze` freezes.
    pub freeze_tolerance: f64,
    /// The algorithm of the time-varying recursion.
    pub algorithm: KalmanAlgorithm,
}

/// The matrices of one filter run, row-major, as filterpy's `KalmanFilter` takes them (with
/// `F = I` and `Q` per second, to be multiplied by `dt`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct KalmanModel {
    /// Gyros.
    pub n_gyros: usize,
    /// Process noise per second, `(n+1) x (n+1)`, (deg/s)^2/s.
    pub q_per_s: Vec<f64>,
    /// Measurement noise covariance, `n x n`, (deg/s)^2.
    pub r: Vec<f64>,
    /// Initial state.
    pub x0: Vec<f64>,
    /// Initial covariance, `(n+1) x (n+1)`.
    pub p0: Vec<f64>,
    /// Nominal sample period, s.
    pub dt_s: f64,
}

/// The Bayard-Ploen Kalman filter (see the module docs for the model).
pub struct KalmanFilter {
    params: KalmanParams,
    n: usize,
    nominal_dt_s: f64,
    x: Vec<f64>,
    p: Mat<f64>,
    q_per_s: Mat<f64>,
    r: Mat<f64>,
    r_diagonal: bool,
    /// `K^T`, `n x (n+1)`; fixed when steady or frozen.
    kt: Mat<f64>,
    kt_previous: Mat<f64>,
    gain_fixed: bool,
    u: Mat<f64>,
    s: Mat<f64>,
    v: Mat<f64>,
    innovation: Vec<f64>,
    /// The frame's readings as the update uses them (gain-matched while a gyro is out).
    readings: Vec<f64>,
    stack: MemBuffer,
    steps: u64,
    failed_updates: u64,
    frozen_at_step: Option<u64>,
    model: Option<KalmanModel>,
    faults: FaultMonitor,
    /// The structured recursion, when the model allows it and the algorithm asks for it.
    structured: Option<Structured>,
    /// Why the dense recursion runs (`None` while structured, or when asked for).
    dense_reason: Option<String>,
    /// The step at which a structured run went dense (a gyro left out by the fault monitor).
    dense_from_step: Option<u64>,
}

impl std::fmt::Debug for KalmanFilter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("KalmanFilter")
            .field("params", &self.params)
            .field("n", &self.n)
            .finish_non_exhaustive()
    }
}

impl KalmanFilter {
    /// A filter over `n_gyros` gyros with nominal sample period `sample_period_s`.
    pub fn new(params: KalmanParams, n_gyros: usize, sample_period_s: f64) -> Self {
        let n = n_gyros;
        let d = n + 1;
        let stack = MemBuffer::new(cholesky_in_place_scratch::<f64>(
            n,
            Par::Seq,
            Default::default(),
        ));
        Self {
            params,
            n,
            nominal_dt_s: sample_period_s,
            x: vec![0.0; d],
            p: Mat::zeros(d, d),
            q_per_s: Mat::zeros(d, d),
            r: Mat::zeros(n, n),
            r_diagonal: true,
            kt: Mat::zeros(n, d),
            kt_previous: Mat::zeros(n, d),
            gain_fixed: false,
            u: Mat::zeros(d, n),
            s: Mat::zeros(n, n),
            v: Mat::zeros(d, n),
            innovation: vec![0.0; n],
            readings: vec![0.0; n],
            stack,
            steps: 0,
            failed_updates: 0,
            frozen_at_step: None,
            model: None,
            faults: FaultMonitor::disabled(),
            structured: None,
            dense_reason: None,
            dense_from_step: None,
        }
    }

    /// The same filter with this fault monitor: a faulty gyro's innovation is left out (the
    /// time-varying gain inflates its innovation variance; a fixed gain imputes the other
    /// gyros' mean innovation), and a gyro without calibration variance starts excluded with
    /// the others' median noise level instead of being refused.
    pub fn with_faults(mut self, faults: FaultMonitor) -> Self {
        self.faults = faults;
        self
    }

    /// The matrices of the current run (after `reset`), for comparisons with other
    /// implementations.
    pub fn model(&self) -> Option<&KalmanModel> {
        self.model.as_ref()
    }

    /// Start from explicit matrices instead of initial conditions (the filterpy comparison).
    /// The fault monitor takes its noise levels from `R`'s diagonal and its biases from `x0`.
    pub fn reset_from_model(&mut self, model: &KalmanModel) -> Result<(), ResetError> {
        let n = self.n;
        if model.n_gyros == n && model.r.len() == n * n && model.x0.len() == n + 1 {
            self.faults.reset(&InitialConditions {
                biases_dps: model.x0[1..].to_vec(),
                noise_std_dps: (0..n).map(|j| model.r[j * n + j].sqrt()).collect(),
                sample_period_s: model.dt_s,
                residuals_dps: Vec::new(),
            });
        }
        self.start_from_model(model)
    }

    /// [`KalmanFilter::reset_from_model`] once the monitor is reset.
    fn start_from_model(&mut self, model: &KalmanModel) -> Result<(), ResetError> {
        let n = self.n;
        let d = n + 1;
        if model.n_gyros != n
            || model.q_per_s.len() != d * d
            || model.p0.len() != d * d
            || model.r.len() != n * n
            || model.x0.len() != d
        {
            return Err(ResetError::GyroCount {
                expected: n,
                found: model.n_gyros,
            });
        }
        self.q_per_s = Mat::from_fn(d, d, |i, j| model.q_per_s[i * d + j]);
        self.p = Mat::from_fn(d, d, |i, j| model.p0[i * d + j]);
        self.r = Mat::from_fn(n, n, |i, j| model.r[i * n + j]);
        self.r_diagonal = (0..n).all(|j| (0..n).all(|i| i == j || self.r[(i, j)] == 0.0));
        self.x.copy_from_slice(&model.x0);
        self.nominal_dt_s = model.dt_s;
        require_positive_definite(&self.r, "the measurement noise covariance R")?;
        self.steps = 0;
        self.failed_updates = 0;
        self.frozen_at_step = None;
        self.gain_fixed = false;
        self.structured = None;
        self.dense_reason = None;
        self.dense_from_step = None;
        if self.params.gain == GainMode::SteadyState {
            let kt = steady_state_gain_t(&self.q_per_s, &self.r, self.nominal_dt_s)?;
            self.kt.copy_from(&kt);
            self.gain_fixed = true;
        } else if self.params.algorithm != KalmanAlgorithm::Dense {
            let parts = DenseParts {
                n,
                q_per_s: &model.q_per_s,
                r: &model.r,
                p0: &model.p0,
            };
            match Structured::from_model(parts) {
                Ok(structured) => self.structured = Some(structured),
                Err(why) if self.params.algorithm == KalmanAlgorithm::Structured => {
                    return Err(ResetError::Invalid {
                        what: "algorithm = \"structured\"".into(),
                        detail: format!("the model has no structured form: {why}"),
                    });
                }
                Err(why) => self.dense_reason = Some(why),
            }
        }
        self.model = Some(model.clone());
        Ok(())
    }

    /// The algorithm that runs the recursion now (`structured` or `dense`), and why the
    /// dense one runs when `auto` could not use the structured one.
    pub fn algorithm(&self) -> (KalmanAlgorithm, Option<&str>) {
        if self.structured.is_some() {
            (KalmanAlgorithm::Structured, None)
        } else {
            (KalmanAlgorithm::Dense, self.dense_reason.as_deref())
        }
    }

    /// The structured recursion's numbers, while it runs.
    pub fn structured(&self) -> Option<&Structured> {
        self.structured.as_ref()
    }

    /// Leave the structured recursion for the dense one (a gyro is left out: its inflated
    /// noise breaks the structure); the covariance and gain carry over exactly, into the
    /// dense buffers (no allocation but the reason's text, once).
    fn go_dense(&mut self) {
        if let Some(s) = self.structured.take() {
            s.write_covariance(&self.r, &mut self.p);
            s.write_gain_transposed(&mut self.kt);
            self.dense_from_step = Some(self.steps);
            self.dense_reason = Some("a gyro was left out by the fault monitor".into());
        }
    }

    /// One structured step (no gyro left out).
    fn structured_step(&mut self, z: &[f64], dt_s: f64) {
        let s = self.structured.as_mut().expect("structured");
        if !self.gain_fixed {
            let previous = s.gains();
            s.predict(dt_s);
            s.update_covariance();
            if self.params.gain == GainMode::Freeze && self.steps > 1 {
                let (largest, change) = s.gain_change(previous);
                if change <= self.params.freeze_tolerance * largest {
                    self.gain_fixed = true;
                    self.frozen_at_step = Some(self.steps);
                }
            }
        }
        s.update_state(z, &mut self.x, &mut self.innovation);
    }

    /// A frame without a usable gyro: the state only predicts, and reports `rate_dps`.
    fn predict_only(&mut self, rate_dps: f64, dt_s: f64) -> RateEstimate {
        if let Some(s) = self.structured.as_mut() {
            if !self.gain_fixed {
                s.predict(dt_s);
            }
            return RateEstimate {
                rate_dps,
                rate_std_dps: (!self.gain_fixed).then(|| s.rate_variance().max(0.0).sqrt()),
            };
        }
        if !self.gain_fixed {
            for j in 0..self.n + 1 {
                let q = self.q_per_s.col_as_slice(j);
                for (p, q) in self.p.col_as_slice_mut(j).iter_mut().zip(q) {
                    *p += dt_s * q;
                }
            }
        }
        RateEstimate {
            rate_dps,
            rate_std_dps: (!self.gain_fixed).then(|| self.p[(0, 0)].max(0.0).sqrt()),
        }
    }

    /// The rate to report when no gyro is usable (all saturated or faulty): the monitor's
    /// consensus; the state only predicts meanwhile.
    fn unsupported_rate(consensus_dps: f64, state_dps: f64) -> f64 {
        if consensus_dps.is_finite() {
            consensus_dps
        } else {
            state_dps
        }
    }

    /// The current gain transposed, `n x (n+1)` (row `j` holds the gains of measurement `j`).
    pub fn gain_transposed(&self) -> Mat<f64> {
        match &self.structured {
            Some(s) => s.gain_transposed(),
            None => self.kt.clone(),
        }
    }

    /// The state estimate `[omega, b_1, ..., b_n]`.
    pub fn state(&self) -> &[f64] {
        &self.x
    }

    /// The state covariance (formed from the structured recursion's numbers when it runs).
    pub fn covariance(&self) -> Mat<f64> {
        match &self.structured {
            Some(s) => s.covariance(&self.r),
            None => self.p.clone(),
        }
    }

    /// The rate's variance, (deg/s)^2.
    pub fn rate_variance(&self) -> f64 {
        match &self.structured {
            Some(s) => s.rate_variance(),
            None => self.p[(0, 0)],
        }
    }

    fn build_model(&self, init: &InitialConditions) -> Result<KalmanModel, ResetError> {
        let n = self.n;
        let d = n + 1;
        ArrayShape::new(n, self.nominal_dt_s).check(init)?;
        let sigma: Vec<f64> = match self.params.sigma_dps {
            Some(s) => vec![s; n],
            // A gyro without calibration variance starts excluded, with the others' median
            // noise level; when no gyro has any, there is nothing to stand in.
            None => self.faults.modelled_noise_dps(&init.noise_std_dps),
        };
        let sigma = if self.params.sigma_dps.is_none()
            && self.params.noise_level == NoiseLevel::Pooled
            && sigma.iter().all(|s| s.is_finite() && *s > 0.0)
        {
            let pooled = (sigma.iter().map(|s| s * s).sum::<f64>() / n as f64).sqrt();
            vec![pooled; n]
        } else {
            sigma
        };
        if let Some(i) = sigma.iter().position(|s| !(s.is_finite() && *s > 0.0)) {
            return Err(ResetError::Invalid {
                what: format!("noise sigma of gyro {i}"),
                detail: format!(
                    "{} deg/s from the calibration; the Kalman filter needs a positive noise level (set sigma_dps)",
                    sigma[i]
                ),
            });
        }
        let c_v = self
            .params
            .noise_correlation
            .matrix(init, "the noise correlation C_v")?;
        require_positive_definite(
            &c_v,
            "the noise correlation C_v (key `correlation` or `noise_correlation`)",
        )?;
        let c_w = self
            .params
            .drift_correlation
            .matrix(init, "the drift correlation C_w")?;
        let frames = init.residual_frames().max(1) as f64;
        let mut q_per_s = vec![0.0; d * d];
        q_per_s[0] = self.params.q_rate_dps2_per_s;
        let mut p0 = vec![0.0; d * d];
        p0[0] = self.params.p_rate_dps2;
        let mut r = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                q_per_s[(i + 1) * d + j + 1] = self.params.q_bias_dps2_per_s * c_w[(i, j)];
                r[i * n + j] = sigma[i] * sigma[j] * c_v[(i, j)];
                p0[(i + 1) * d + j + 1] = match self.params.p_bias_dps2 {
                    Some(p) if i == j => p,
                    Some(_) => 0.0,
                    None => r[i * n + j] / frames,
                };
            }
        }
        let mut x0 = vec![0.0; d];
        x0[1..].copy_from_slice(&init.biases_dps);
        Ok(KalmanModel {
            n_gyros: n,
            q_per_s,
            r,
            x0,
            p0,
            dt_s: init.sample_period_s,
        })
    }
}

impl RateFilter for KalmanFilter {
    fn name(&self) -> &str {
        match self.params.gain {
            GainMode::TimeVarying => "kalman",
            GainMode::SteadyState => "kalman-steady",
            GainMode::Freeze => "kalman-freeze",
        }
    }

    fn reset(&mut self, init: &InitialConditions) -> Result<(), ResetError> {
        let model = self.build_model(init)?;
        self.faults.reset(init);
        self.start_from_model(&model)
    }

    fn step(&mut self, frame: &Frame<'_>, dt_s: f64) -> RateEstimate {
        self.steps += 1;
        let screened = self.faults.screen(frame.rates_dps, &self.x[1..], dt_s);
        if screened.active_count() == 0 {
            // Nothing to update with: predict only, report the consensus.
            let rate = Self::unsupported_rate(screened.step.fallback_dps, self.x[0]);
            return self.predict_only(rate, dt_s);
        }
        let masked = screened.active_count() < self.n;
        // While a gyro is out, the others' readings rescaled to the array's gain (see
        // `FaultConfig::gain_matching`), in a buffer of the filter's own.
        let mut readings = std::mem::take(&mut self.readings);
        readings.clear();
        if masked {
            readings.extend_from_slice(screened.readings_dps);
            self.go_dense();
        }
        let z: &[f64] = if masked { &readings } else { frame.rates_dps };
        if self.structured.is_some() {
            self.structured_step(z, dt_s);
        } else if self.gain_fixed {
            self.update_state(z, masked);
        } else if self.time_varying_step(z, dt_s, masked) {
            if self.params.gain == GainMode::Freeze && self.gain_converged() {
                self.gain_fixed = true;
                self.frozen_at_step = Some(self.steps);
            }
        } else {
            self.failed_updates += 1;
        }
        self.readings = readings;
        if !self.x[0].is_finite() {
            // Cannot happen for finite input and a positive definite R; never emit NaN.
            self.x[0] = 0.0;
            self.failed_updates += 1;
        }
        let std = if self.gain_fixed {
            None
        } else {
            Some(self.rate_variance().max(0.0).sqrt())
        };
        RateEstimate {
            rate_dps: self.x[0],
            rate_std_dps: std,
        }
    }

    fn diagnostics(&self) -> FilterDiagnostics {
        let mut d = FilterDiagnostics::from([
            ("steps".to_string(), self.steps as f64),
            ("failed_updates".to_string(), self.failed_updates as f64),
        ]);
        if let Some(k) = self.frozen_at_step {
            d.insert("frozen_at_step".to_string(), k as f64);
        }
        if self.params.gain != GainMode::SteadyState {
            let structured = self.structured.is_some() || self.dense_from_step.is_some();
            d.insert("structured".to_string(), f64::from(u8::from(structured)));
        }
        if let Some(k) = self.dense_from_step {
            d.insert("dense_from_step".to_string(), k as f64);
        }
        self.faults.add_diagnostics_when_detecting(&mut d);
        d
    }
}
