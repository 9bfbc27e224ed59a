//! Motion models `P(x_t | x_{t-1})`, each propagated through a window in O(window) (forward,
//! backward and max-product, for the offline passes): the uninformative model (every rate
//! equally likely next), the paper's zero-velocity model (10/gamma at x_t = x_{t-1} = 0,
//! 1/gamma elsewhere) and the still-or-moving model, the same shape stated in seconds (how long
//! a rest and a motion last), so that one config means the same at any grid and sample rate.

use raig_core::config::{BuildContext, MotionModelConfig, require_positive};
use raig_core::{ConfigError, MotionModel, RateGrid, StepContext, WindowSpan};
use serde::{Deserialize, Serialize};

/// Every next state equally likely over the whole grid: `P = 1/N`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Uninformative;

impl MotionModel for Uninformative {
    fn propagate(
        &self,
        grid: &RateGrid,
        _ctx: &StepContext<'_>,
        _from: WindowSpan,
        prior: &[f64],
        _to: WindowSpan,
        out: &mut [f64],
        _scratch: &mut [f64],
    ) {
        let each = prior.iter().sum::<f64>() / grid.len() as f64;
        out.fill(each);
    }

    fn smoothing_scratch_len(&self, _max_window_len: usize) -> usize {
        0
    }

    fn propagate_back(
        &self,
        grid: &RateGrid,
        _ctx: &StepContext<'_>,
        _from: WindowSpan,
        _to: WindowSpan,
        weights: &[f64],
        out: &mut [f64],
        _scratch: &mut [f64],
    ) {
        let each = weights.iter().sum::<f64>() / grid.len() as f64;
        out.fill(each);
    }

    fn propagate_max(
        &self,
        grid: &RateGrid,
        _ctx: &StepContext<'_>,
        _from: WindowSpan,
        prior: &[f64],
        _to: WindowSpan,
        out: &mut [f64],
        argmax: &mut [u32],
        _scratch: &mut [f64],
    ) {
        let (best, k) = first_max(prior.iter().copied().enumerate());
        out.fill(best / grid.len() as f64);
        argmax.fill(k as u32);
    }
}

/// The largest value and the first index that attains it (`-inf`, 0 when empty).
fn first_max(values: impl Iterator<Item = (usize, f64)>) -> (f64, usize) {
    let mut best = (f64::NEG_INFINITY, 0);
    for (k, v) in values {
        if v > best.0 {
            best = (v, k);
        }
    }
    best
}

/// The paper's simple model: still is more likely than moving. From x_{t-1} = 0 the next state
/// is 0 with probability `peak / gamma` and any other with `1 / gamma` (gamma = N - 1 + peak);
/// from any other state every next state has `1 / N`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ZeroVelocity {
    /// The weight of staying still (10 in the paper).
    pub peak: f64,
}

impl MotionModel for ZeroVelocity {
    fn propagate(
        &self,
        grid: &RateGrid,
        _ctx: &StepContext<'_>,
        from: WindowSpan,
        prior: &[f64],
        to: WindowSpan,
        out: &mut [f64],
        _scratch: &mut [f64],
    ) {
        let n = grid.len() as f64;
        let zero = grid.zero_index();
        let mut still = 0.0;
        let mut moving = 0.0;
        for (k, p) in prior.iter().enumerate() {
            if Some(from.start + k) == zero {
                still += p;
            } else {
                moving += p;
            }
        }
        let gamma = n - 1.0 + self.peak;
        let base = moving / n + still / gamma;
        out.fill(base);
        if let Some(z) = zero
            && to.contains(z)
        {
            out[z - to.start] = moving / n + still * self.peak / gamma;
        }
    }

    fn smoothing_scratch_len(&self, _max_window_len: usize) -> usize {
        0
    }

    /// From a moving state every next state has `1/N`; from zero, `1/gamma` and `peak/gamma`
    /// back to zero.
    fn propagate_back(
        &self,
        grid: &RateGrid,
        _ctx: &StepContext<'_>,
        from: WindowSpan,
        to: WindowSpan,
        weights: &[f64],
        out: &mut [f64],
        _scratch: &mut [f64],
    ) {
        let n = grid.len() as f64;
        let gamma = n - 1.0 + self.peak;
        let total: f64 = weights.iter().sum();
        out.fill(total / n);
        if let Some(z) = grid.zero_index()
            && from.contains(z)
        {
            let w_zero = if to.contains(z) {
                weights[z - to.start]
            } else {
                0.0
            };
            out[z - from.start] = (total - w_zero) / gamma + w_zero * self.peak / gamma;
        }
    }

    fn propagate_max(
        &self,
        grid: &RateGrid,
        _ctx: &StepContext<'_>,
        from: WindowSpan,
        prior: &[f64],
        to: WindowSpan,
        out: &mut [f64],
        argmax: &mut [u32],
        _scratch: &mut [f64],
    ) {
        let n = grid.len() as f64;
        let gamma = n - 1.0 + self.peak;
        let zero = grid.zero_index().filter(|z| from.contains(*z));
        let zk = zero.map(|z| z - from.start);
        // The best moving predecessor (every moving state leads anywhere with 1/N).
        let (moving, mk) = first_max(
            prior
                .iter()
                .copied()
                .enumerate()
                .filter(|(k, _)| Some(*k) != zk),
        );
        let moving = moving / n;
        // Ties go to the smaller index, as in a scan over the predecessors.
        let pick = |still: f64, k: usize| {
            if still > moving || (still == moving && k < mk) {
                (still, k as u32)
            } else {
                (moving, mk as u32)
            }
        };
        let (v, a) = match zk {
            Some(k) => pick(prior[k] / gamma, k),
            None => (moving, mk as u32),
        };
        out.fill(v);
        argmax.fill(a);
        if let (Some(k), Some(z)) = (zk, grid.zero_index())
            && to.contains(z)
        {
            let (v, a) = pick(prior[k] * self.peak / gamma, k);
            out[z - to.start] = v;
            argmax[z - to.start] = a;
        }
    }
}

/// A platform that is either still (exactly 0 deg/s) or moving (any other rate of the grid,
/// each equally likely): a two-state Markov chain. From 0 the next state is 0 with probability
/// `stay_still`, else one of the `N - 1` others evenly; from any other state it is 0 with
/// `come_to_rest`, else one of the `N - 1` others evenly. The paper's [`ZeroVelocity`] is the
/// case `stay_still = peak / gamma`, `come_to_rest = 1 / N`: probabilities that shrink with the
/// grid's number of states, where these two are the platform's own (see
/// [`StillOrMovingConfig`], which states them in seconds).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StillOrMoving {
    /// Probability that a still platform is still one step later.
    pub stay_still: f64,
    /// Probability that a moving platform is still one step later.
    pub come_to_rest: f64,
}

impl StillOrMoving {
    /// The prior masses at 0 and elsewhere of the window `from` (`prior` its values).
    fn split(grid: &RateGrid, from: WindowSpan, prior: &[f64]) -> (f64, f64) {
        let zero = grid.zero_index().filter(|z| from.contains(*z));
        let still = zero.map_or(0.0, |z| prior[z - from.start]);
        (still, prior.iter().sum::<f64>() - still)
    }

    /// `(to 0 from 0, to 0 from moving, to one other from 0, to one other from moving)`.
    fn transitions(&self, grid: &RateGrid) -> [f64; 4] {
        let others = (grid.len() - 1) as f64;
        [
            self.stay_still,
            self.come_to_rest,
            (1.0 - self.stay_still) / others,
            (1.0 - self.come_to_rest) / others,
        ]
    }
}

impl MotionModel for StillOrMoving {
    fn propagate(
        &self,
        grid: &RateGrid,
        _ctx: &StepContext<'_>,
        from: WindowSpan,
        prior: &[f64],
        to: WindowSpan,
        out: &mut [f64],
        _scratch: &mut [f64],
    ) {
        let [zero_zero, moving_zero, zero_other, moving_other] = self.transitions(grid);
        let (still, moving) = Self::split(grid, from, prior);
        out.fill(still * zero_other + moving * moving_other);
        if let Some(z) = grid.zero_index()
            && to.contains(z)
        {
            out[z - to.start] = still * zero_zero + moving * moving_zero;
        }
    }

    fn smoothing_scratch_len(&self, _max_window_len: usize) -> usize {
        0
    }

    fn propagate_back(
        &self,
        grid: &RateGrid,
        _ctx: &StepContext<'_>,
        from: WindowSpan,
        to: WindowSpan,
        weights: &[f64],
        out: &mut [f64],
        _scratch: &mut [f64],
    ) {
        let [zero_zero, moving_zero, zero_other, moving_other] = self.transitions(grid);
        let (w_zero, w_other) = Self::split(grid, to, weights);
        out.fill(w_zero * moving_zero + w_other * moving_other);
        if let Some(z) = grid.zero_index()
            && from.contains(z)
        {
            out[z - from.start] = w_zero * zero_zero + w_other * zero_other;
        }
    }

    fn propagate_max(
        &self,
        grid: &RateGrid,
        _ctx: &StepContext<'_>,
        from: WindowSpan,
        prior: &[f64],
        to: WindowSpan,
        out: &mut [f64],
        argmax: &mut [u32],
        _scratch: &mut [f64],
    ) {
        let [zero_zero, moving_zero, zero_other, moving_other] = self.transitions(grid);
        let zk = grid
            .zero_index()
            .filter(|z| from.contains(*z))
            .map(|z| z - from.start);
        let (moving, mk) = first_max(
            prior
                .iter()
                .copied()
                .enumerate()
                .filter(|(k, _)| Some(*k) != zk),
        );
        // The better of the still predecessor (value `still`) and the best moving one (value
        // `moving`); ties go to the smaller index, as in a scan over the predecessors.
        let pick = |still: f64, moving: f64| match zk {
            Some(k) if still > moving || (still == moving && k < mk) => (still, k as u32),
            _ => (moving, mk as u32),
        };
        // `-inf` (no predecessor of that kind) stays `-inf` under a zero probability.
        let times = |v: f64, p: f64| if v == f64::NEG_INFINITY { v } else { v * p };
        let still = zk.map_or(f64::NEG_INFINITY, |k| prior[k]);
        let (v, a) = pick(times(still, zero_other), times(moving, moving_other));
        out.fill(v);
        argmax.fill(a);
        if let Some(z) = grid.zero_index()
            && to.contains(z)
        {
            let (v, a) = pick(times(still, zero_zero), times(moving, moving_zero));
            out[z - to.start] = v;
            argmax[z - to.start] = a;
        }
    }
}

/// Config of [`Uninformative`] (TOML: `type = "uninformative"`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UninformativeConfig {}

#[typetag::serde(name = "uninformative")]
impl MotionModelConfig for UninformativeConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        Ok(())
    }
    fn build(&self, _context: &BuildContext) -> Result<Box<dyn MotionModel>, ConfigError> {
        Ok(Box::new(Uninformative))
    }

    /// Any rate may follow any other: a random walk of (the filter's default) large intensity.
    fn random_walk_form(&self) -> Result<raig_core::RateRandomWalkForm, ConfigError> {
        Ok(raig_core::RateRandomWalkForm {
            q_rate_dps2_per_s: None,
        })
    }
}

/// Config of [`ZeroVelocity`] (TOML: `type = "zero-velocity"`, `peak = 10`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ZeroVelocityConfig {
    /// Weight of staying at zero (the paper's 10).
    #[serde(default = "default_peak")]
    pub peak: f64,
}

fn default_peak() -> f64 {
    10.0
}

impl Default for ZeroVelocityConfig {
    fn default() -> Self {
        Self {
            peak: default_peak(),
        }
    }
}

#[typetag::serde(name = "zero-velocity")]
impl MotionModelConfig for ZeroVelocityConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        require_positive("peak", self.peak, "(a relative weight)")
    }
    fn build(&self, context: &BuildContext) -> Result<Box<dyn MotionModel>, ConfigError> {
        self.validate()?;
        if context.grid.zero_index().is_none() {
            return Err(ConfigError::Incompatible {
                key: "grid".into(),
                message: "the zero-velocity model needs a grid with a state at exactly 0 deg/s"
                    .into(),
            });
        }
        Ok(Box::new(ZeroVelocity { peak: self.peak }))
    }
}

/// Config of [`StillOrMoving`] (TOML: `type = "still-or-moving"`): how long the platform's
/// rests and motions last on average, s. Per step of `dt` seconds, a still platform stays
/// still with probability `exp(-dt / mean_rest_s)` and a moving one comes to rest with
/// `1 - exp(-dt / mean_motion_s)`; the rate of a motion is spread evenly over the grid. So a
/// still platform is still one second later (and throughout) with probability
/// `exp(-1 / mean_rest_s)` at any sample rate, and the stillness prior does not depend on the
/// grid step or the window either (the moving mass is a density over the grid's rate range,
/// whatever its step). The defaults (10 s each) say a platform rests and moves for seconds to
/// tens of seconds, and is as likely still as moving.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StillOrMovingConfig {
    /// Mean length of a rest, s.
    #[serde(default = "ten_seconds")]
    pub mean_rest_s: f64,
    /// Mean length of a motion between rests, s.
    #[serde(default = "ten_seconds")]
    pub mean_motion_s: f64,
}

fn ten_seconds() -> f64 {
    10.0
}

impl Default for StillOrMovingConfig {
    fn default() -> Self {
        Self {
            mean_rest_s: ten_seconds(),
            mean_motion_s: ten_seconds(),
        }
    }
}

impl StillOrMovingConfig {
    /// The model at a sample period of `sample_period_s` seconds.
    pub fn at_period(&self, sample_period_s: f64) -> StillOrMoving {
        StillOrMoving {
            stay_still: (-sample_period_s / self.mean_rest_s).exp(),
            come_to_rest: -(-sample_period_s / self.mean_motion_s).exp_m1(),
        }
    }
}

#[typetag::serde(name = "still-or-moving")]
impl MotionModelConfig for StillOrMovingConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        require_positive("mean_rest_s", self.mean_rest_s, "s")?;
        require_positive("mean_motion_s", self.mean_motion_s, "s")
    }
    fn build(&self, context: &BuildContext) -> Result<Box<dyn MotionModel>, ConfigError> {
        self.validate()?;
        if context.grid.zero_index().is_none() {
            return Err(ConfigError::Incompatible {
                key: "grid".into(),
                message: "the still-or-moving model needs a grid with a state at exactly 0 deg/s"
                    .into(),
            });
        }
        if !(context.sample_period_s > 0.0 && context.sample_period_s.is_finite()) {
            return Err(ConfigError::Incompatible {
                key: "mean_rest_s".into(),
                message: format!(
                    "the still-or-moving model needs a positive sample period (got {} s)",
                    context.sample_period_s
                ),
            });
        }
        Ok(Box::new(self.at_period(context.sample_period_s)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A model with only `propagate`: the trait's default backward and max-product forms.
    struct Plain<'a>(&'a (dyn MotionModel + Sync));
    impl MotionModel for Plain<'_> {
        fn scratch_len(&self, max_window_len: usize) -> usize {
            self.0.scratch_len(max_window_len)
        }
        fn propagate(
            &self,
            grid: &RateGrid,
            ctx: &StepContext<'_>,
            from: WindowSpan,
            prior: &[f64],
            to: WindowSpan,
            out: &mut [f64],
            scratch: &mut [f64],
        ) {
            self.0.propagate(grid, ctx, from, prior, to, out, scratch);
        }
    }

    /// The O(window) backward and max-product forms equal the defaults read off `propagate`
    /// (backward to 1e-14 relative, max-product exactly, argmax included), for windows that
    /// hold zero, miss it, or hold it on one side only; and `propagate_back` is the transpose:
    /// `<propagate(p), w> = <p, propagate_back(w)>`.
    #[test]
    fn fast_backward_and_max_forms_equal_the_defaults() {
        let grid = RateGrid::new(-2.0, 0.25, 17).unwrap();
        let spans = [(0, 17), (3, 6), (8, 5), (0, 8), (9, 8), (10, 3)];
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let models: [Box<dyn MotionModel + Sync>; 5] = [
            Box::new(ZeroVelocity { peak: 10.0 }),
            Box::new(ZeroVelocity { peak: 0.5 }),
            Box::new(Uninformative),
            Box::new(StillOrMovingConfig::default().at_period(0.01)),
            Box::new(StillOrMoving {
                stay_still: 0.3,
                come_to_rest: 0.6,
            }),
        ];
        for model in &models {
            let plain = Plain(model.as_ref());
            let mut scratch = vec![0.0; plain.smoothing_scratch_len(17)];
            let mut own = vec![0.0; model.smoothing_scratch_len(17).max(model.scratch_len(17))];
            for &(fs, fl) in &spans {
                for &(ts, tl) in &spans {
                    let (from, to) = (
                        WindowSpan { start: fs, len: fl },
                        WindowSpan { start: ts, len: tl },
                    );
                    let prior: Vec<f64> = (0..fl).map(|_| next()).collect();
                    let weights: Vec<f64> = (0..tl).map(|_| next()).collect();
                    let (mut fast, mut slow) = (vec![0.0; fl], vec![0.0; fl]);
                    model.propagate_back(
                        &grid,
                        &StepContext::new(0.0, 0.01),
                        from,
                        to,
                        &weights,
                        &mut fast,
                        &mut own,
                    );
                    plain.propagate_back(
                        &grid,
                        &StepContext::new(0.0, 0.01),
                        from,
                        to,
                        &weights,
                        &mut slow,
                        &mut scratch,
                    );
                    for (a, b) in fast.iter().zip(&slow) {
                        approx::assert_relative_eq!(*a, *b, max_relative = 1e-14);
                    }
                    let mut forward = vec![0.0; tl];
                    model.propagate(
                        &grid,
                        &StepContext::new(0.0, 0.01),
                        from,
                        &prior,
                        to,
                        &mut forward,
                        &mut own,
                    );
                    let lhs: f64 = forward.iter().zip(&weights).map(|(a, b)| a * b).sum();
                    let rhs: f64 = prior.iter().zip(&fast).map(|(a, b)| a * b).sum();
                    approx::assert_relative_eq!(lhs, rhs, max_relative = 1e-13);
                    let (mut fv, mut fa) = (vec![0.0; tl], vec![0u32; tl]);
                    let (mut sv, mut sa) = (vec![0.0; tl], vec![0u32; tl]);
                    model.propagate_max(
                        &grid,
                        &StepContext::new(0.0, 0.01),
                        from,
                        &prior,
                        to,
                        &mut fv,
                        &mut fa,
                        &mut own,
                    );
                    plain.propagate_max(
                        &grid,
                        &StepContext::new(0.0, 0.01),
                        from,
                        &prior,
                        to,
                        &mut sv,
                        &mut sa,
                        &mut scratch,
                    );
                    assert_eq!(fa, sa, "argmax, from {from:?} to {to:?}");
                    for (a, b) in fv.iter().zip(&sv) {
                        approx::assert_relative_eq!(*a, *b, max_relative = 1e-15);
                    }
                }
            }
        }
    }

    /// Rows sum to 1 over the grid: propagating a unit mass into the whole grid keeps it.
    #[test]
    fn transitions_are_normalised_over_the_grid() {
        let grid = RateGrid::new(-1.0, 0.25, 9).unwrap();
        let full = grid.full_span();
        for from_state in 0..9 {
            let mut prior = vec![0.0; 9];
            prior[from_state] = 1.0;
            let mut out = vec![0.0; 9];
            ZeroVelocity { peak: 10.0 }.propagate(
                &grid,
                &StepContext::new(0.0, 0.01),
                full,
                &prior,
                full,
                &mut out,
                &mut [],
            );
            approx::assert_relative_eq!(out.iter().sum::<f64>(), 1.0, max_relative = 1e-12);
            if from_state == 4 {
                approx::assert_relative_eq!(out[4], 10.0 / 18.0, max_relative = 1e-12);
                approx::assert_relative_eq!(out[0], 1.0 / 18.0, max_relative = 1e-12);
            }
            Uninformative.propagate(
                &grid,
                &StepContext::new(0.0, 0.01),
                full,
                &prior,
                full,
                &mut out,
                &mut [],
            );
            approx::assert_relative_eq!(out.iter().sum::<f64>(), 1.0, max_relative = 1e-12);
        }
    }

    /// The paper's model is the still-or-moving chain with `stay_still = peak / gamma` and
    /// `come_to_rest = 1 / N`: both propagate the same masses (to 1e-14 relative).
    #[test]
    fn the_paper_model_is_a_still_or_moving_chain() {
        let grid = RateGrid::new(-2.0, 0.25, 17).unwrap();
        let (n, peak) = (17.0, 10.0);
        let paper = ZeroVelocity { peak };
        let chain = StillOrMoving {
            stay_still: peak / (n - 1.0 + peak),
            come_to_rest: 1.0 / n,
        };
        for (fs, fl, ts, tl) in [(0, 17, 0, 17), (3, 8, 5, 9), (0, 6, 10, 7)] {
            let (from, to) = (
                WindowSpan { start: fs, len: fl },
                WindowSpan { start: ts, len: tl },
            );
            let prior: Vec<f64> = (0..fl).map(|k| 1.0 + k as f64 * 0.37).collect();
            let (mut a, mut b) = (vec![0.0; tl], vec![0.0; tl]);
            paper.propagate(
                &grid,
                &StepContext::new(0.0, 0.01),
                from,
                &prior,
                to,
                &mut a,
                &mut [],
            );
            chain.propagate(
                &grid,
                &StepContext::new(0.0, 0.01),
                from,
                &prior,
                to,
                &mut b,
                &mut [],
            );
            for (x, y) in a.iter().zip(&b) {
                approx::assert_relative_eq!(*x, *y, max_relative = 1e-14);
            }
        }
    }

    /// The config means the same at any sample rate: a still platform stays still through one
    /// second with probability `exp(-1 / mean_rest_s)`, and a moving one is still within one
    /// second with `1 - exp(-1 / mean_motion_s)`, at 62.5, 100 and 285.714 Hz alike; and every
    /// row of the chain sums to 1 over the grid, at 0 and elsewhere.
    #[test]
    fn still_or_moving_means_the_same_at_every_sample_rate() {
        let config = StillOrMovingConfig {
            mean_rest_s: 4.0,
            mean_motion_s: 2.5,
        };
        for hz in [62.5, 100.0, 285.714] {
            let model = config.at_period(1.0 / hz);
            let still_1s = model.stay_still.powf(hz);
            let moving_1s = (1.0 - model.come_to_rest).powf(hz);
            approx::assert_relative_eq!(still_1s, (-0.25f64).exp(), max_relative = 1e-12);
            approx::assert_relative_eq!(moving_1s, (-0.4f64).exp(), max_relative = 1e-12);
            let grid = RateGrid::new(-1.0, 0.25, 9).unwrap();
            let full = grid.full_span();
            for from_state in 0..9 {
                let mut prior = vec![0.0; 9];
                prior[from_state] = 1.0;
                let mut out = vec![0.0; 9];
                model.propagate(
                    &grid,
                    &StepContext::new(0.0, 0.01),
                    full,
                    &prior,
                    full,
                    &mut out,
                    &mut [],
                );
                approx::assert_relative_eq!(out.iter().sum::<f64>(), 1.0, max_relative = 1e-12);
                let to_zero = if from_state == 4 {
                    model.stay_still
                } else {
                    model.come_to_rest
                };
                approx::assert_relative_eq!(out[4], to_zero, max_relative = 1e-12);
            }
        }
    }

    /// A rest or motion length that is not positive is refused, naming its key.
    #[test]
    fn still_or_moving_refuses_lengths_that_are_not_positive() {
        for (rest, motion, key) in [(0.0, 1.0, "mean_rest_s"), (1.0, -2.0, "mean_motion_s")] {
            let config = StillOrMovingConfig {
                mean_rest_s: rest,
                mean_motion_s: motion,
            };
            let error = config.validate().unwrap_err().to_string();
            assert!(error.contains(key), "{error}");
        }
    }
}
