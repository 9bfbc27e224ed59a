//! Motion models `P(x_t | x_{t-1})`, each propagated through a window in O(window): the
//! uninformative model (every rate equally likely next) and the paper's zero-velocity model
//! (10/gamma at x_t = x_{t-1} = 0, 1/gamma elsewhere).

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
