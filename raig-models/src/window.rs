//! State windows: `PrefilterWindow` (a fixed number of states centred on the prefilter's rate,
//! the paper's 128) and `FullGrid` (every state, for exactness checks and small grids).

use raig_core::config::{BuildContext, WindowConfig};
use raig_core::{ConfigError, RateGrid, StateWindow, WindowSpan};
use serde::{Deserialize, Serialize};

/// `len` states centred on the prefilter's rate (pinned inside the grid at its edges).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PrefilterWindow {
    /// States in the window.
    pub len: usize,
}

impl StateWindow for PrefilterWindow {
    fn max_len(&self, grid: &RateGrid) -> usize {
        self.len.min(grid.len())
    }
    fn place(&mut self, grid: &RateGrid, prefilter_rate_dps: f64) -> WindowSpan {
        grid.centred_span(grid.nearest_index_pinned(prefilter_rate_dps), self.len)
    }
}

/// The whole grid, every step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FullGrid;

impl StateWindow for FullGrid {
    fn max_len(&self, grid: &RateGrid) -> usize {
        grid.len()
    }
    fn place(&mut self, grid: &RateGrid, _prefilter_rate_dps: f64) -> WindowSpan {
        grid.full_span()
    }
}

/// The longest prefilter window: a million states (24 MB of filter buffers).
pub const MAX_WINDOW_STATES: usize = 1_000_000;

/// Config of [`PrefilterWindow`] (TOML: `type = "prefilter"`, `len = 128`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PrefilterWindowConfig {
    /// States in the window (the paper's 128).
    #[serde(default = "default_len")]
    pub len: usize,
}

fn default_len() -> usize {
    128
}

impl Default for PrefilterWindowConfig {
    fn default() -> Self {
        Self { len: default_len() }
    }
}

#[typetag::serde(name = "prefilter")]
impl WindowConfig for PrefilterWindowConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        if self.len < 2 {
            return Err(ConfigError::invalid("len", "at least 2 states", self.len));
        }
        // The filter keeps three buffers of the window's length.
        if self.len > MAX_WINDOW_STATES {
            return Err(ConfigError::invalid(
                "len",
                format!("at most {MAX_WINDOW_STATES} states (the paper uses 128)"),
                self.len,
            ));
        }
        Ok(())
    }
    fn build(&self, context: &BuildContext) -> Result<Box<dyn StateWindow>, ConfigError> {
        self.validate()?;
        if self.len > context.grid.len() {
            return Err(ConfigError::invalid(
                "len",
                format!("at most the grid's {} states", context.grid.len()),
                self.len,
            ));
        }
        Ok(Box::new(PrefilterWindow { len: self.len }))
    }
}

/// Config of [`FullGrid`] (TOML: `type = "full-grid"`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FullGridConfig {}

/// Grids larger than this make a full-grid window impractically slow (O(N) per step).
pub const FULL_GRID_LIMIT: usize = 1 << 16;

#[typetag::serde(name = "full-grid")]
impl WindowConfig for FullGridConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        Ok(())
    }
    fn build(&self, context: &BuildContext) -> Result<Box<dyn StateWindow>, ConfigError> {
        if context.grid.len() > FULL_GRID_LIMIT {
            return Err(ConfigError::Incompatible {
                key: "window".into(),
                message: format!(
                    "a full-grid window over {} states is too slow; use it with grids of at most {FULL_GRID_LIMIT} states",
                    context.grid.len()
                ),
            });
        }
        Ok(Box::new(FullGrid))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn window_lengths_are_bounded_and_named() {
        for (len, ok) in [
            (1, false),
            (128, true),
            (MAX_WINDOW_STATES, true),
            (MAX_WINDOW_STATES + 1, false),
        ] {
            let result = PrefilterWindowConfig { len }.validate();
            assert_eq!(result.is_ok(), ok, "{len}");
            if let Err(e) = result {
                assert!(e.to_string().contains("len"), "{e}");
            }
        }
    }
}
