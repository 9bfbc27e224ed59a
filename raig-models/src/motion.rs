//! Motion models `P(x_t | x_{t-1})`, each propagated through a window in O(window) (forward,
//! backward and max-product, for the offline passes): the uninformative model (every rate
//! equally likely next) and the paper's zero-velocity model (10/gamma at x_t = x_{t-1} = 0,
//! 1/gamma elsewhere).

use raig_core::config::{BuildContext, MotionModelConfig, require_positive};
use raig_core::{ConfigError, MotionModel, RateGrid, WindowSpan};
use serde::{Deserialize, Serialize};

/// Every next state equally likely over the whole grid: `P = 1/N`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Uninformative;

impl MotionModel for Uninformative {
    fn propagate(
        &self,
        grid: &RateGrid,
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A model with only `propagate`: the trait's default backward and max-product forms.
    struct Plain<'a>(&'a (dyn MotionModel + Sync));
    impl MotionModel for Plain<'_> {
        fn propagate(
            &self,
            grid: &RateGrid,
            from: WindowSpan,
            prior: &[f64],
            to: WindowSpan,
            out: &mut [f64],
            scratch: &mut [f64],
        ) {
            self.0.propagate(grid, from, prior, to, out, scratch);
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
        let models: [Box<dyn MotionModel + Sync>; 3] = [
            Box::new(ZeroVelocity { peak: 10.0 }),
            Box::new(ZeroVelocity { peak: 0.5 }),
            Box::new(Uninformative),
        ];
        for model in &models {
            let plain = Plain(model.as_ref());
            let mut scratch = vec![0.0; plain.smoothing_scratch_len(17)];
            for &(fs, fl) in &spans {
                for &(ts, tl) in &spans {
                    let (from, to) = (
                        WindowSpan { start: fs, len: fl },
                        WindowSpan { start: ts, len: tl },
                    );
                    let prior: Vec<f64> = (0..fl).map(|_| next()).collect();
                    let weights: Vec<f64> = (0..tl).map(|_| next()).collect();
                    let (mut fast, mut slow) = (vec![0.0; fl], vec![0.0; fl]);
                    model.propagate_back(&grid, from, to, &weights, &mut fast, &mut []);
                    plain.propagate_back(&grid, from, to, &weights, &mut slow, &mut scratch);
                    for (a, b) in fast.iter().zip(&slow) {
                        approx::assert_relative_eq!(*a, *b, max_relative = 1e-14);
                    }
                    let mut forward = vec![0.0; tl];
                    model.propagate(&grid, from, &prior, to, &mut forward, &mut []);
                    let lhs: f64 = forward.iter().zip(&weights).map(|(a, b)| a * b).sum();
                    let rhs: f64 = prior.iter().zip(&fast).map(|(a, b)| a * b).sum();
                    approx::assert_relative_eq!(lhs, rhs, max_relative = 1e-13);
                    let (mut fv, mut fa) = (vec![0.0; tl], vec![0u32; tl]);
                    let (mut sv, mut sa) = (vec![0.0; tl], vec![0u32; tl]);
                    model.propagate_max(&grid, from, &prior, to, &mut fv, &mut fa, &mut []);
                    plain.propagate_max(&grid, from, &prior, to, &mut sv, &mut sa, &mut scratch);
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
            ZeroVelocity { peak: 10.0 }.propagate(&grid, full, &prior, full, &mut out, &mut []);
            approx::assert_relative_eq!(out.iter().sum::<f64>(), 1.0, max_relative = 1e-12);
            if from_state == 4 {
                approx::assert_relative_eq!(out[4], 10.0 / 18.0, max_relative = 1e-12);
                approx::assert_relative_eq!(out[0], 1.0 / 18.0, max_relative = 1e-12);
            }
            Uninformative.propagate(&grid, full, &prior, full, &mut out, &mut []);
            approx::assert_relative_eq!(out.iter().sum::<f64>(), 1.0, max_relative = 1e-12);
        }
    }
}
