//! The discretised angular-rate axis of the HMM (`RateGrid`) and contiguous runs of its states
//! (`WindowSpan`), the unit every model trait works on.

use serde::{Deserialize, Serialize};

use crate::error::ConfigError;

/// The paper's state resolution: 1/512 deg/s per state (3 bits finer than a 16-bit
/// MPU-6000 reading at 65.5 LSB per deg/s).
pub const DEFAULT_STEP_DPS: f64 = 1.0 / 512.0;

/// The MPU-6000's full scale at its default sensitivity, in deg/s.
pub const DEFAULT_FULL_SCALE_DPS: f64 = 500.0;

/// A uniform grid of angular rates: state `i` is the rate `min_dps + i * step_dps` (deg/s).
///
/// Invariants (checked by [`RateGrid::new`]): `step_dps > 0`, `len >= 1`, all finite.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "RateGridConfig", into = "RateGridConfig")]
pub struct RateGrid {
    min_dps: f64,
    step_dps: f64,
    len: usize,
}

/// The serialized form of a [`RateGrid`], validated when turned into one.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RateGridConfig {
    /// Rate of state 0, deg/s.
    pub min_dps: f64,
    /// Spacing between states, deg/s.
    pub step_dps: f64,
    /// Number of states.
    pub len: usize,
}

impl TryFrom<RateGridConfig> for RateGrid {
    type Error = ConfigError;
    fn try_from(config: RateGridConfig) -> Result<Self, ConfigError> {
        Self::new(config.min_dps, config.step_dps, config.len)
    }
}

impl From<RateGrid> for RateGridConfig {
    fn from(grid: RateGrid) -> Self {
        Self {
            min_dps: grid.min_dps,
            step_dps: grid.step_dps,
            len: grid.len,
        }
    }
}

impl Default for RateGrid {
    /// +-500 deg/s at 1/512 deg/s: 512,001 states with zero exactly on state 256,000.
    fn default() -> Self {
        Self::symmetric(DEFAULT_FULL_SCALE_DPS, DEFAULT_STEP_DPS)
            .expect("the default grid parameters are valid")
    }
}

impl RateGrid {
    /// A grid of `len` states from `min_dps` in steps of `step_dps` (deg/s).
    pub fn new(min_dps: f64, step_dps: f64, len: usize) -> Result<Self, ConfigError> {
        if !min_dps.is_finite() {
            return Err(ConfigError::invalid(
                "min_dps",
                "a finite rate in deg/s",
                min_dps,
            ));
        }
        if !(step_dps.is_finite() && step_dps > 0.0) {
            return Err(ConfigError::invalid(
                "step_dps",
                "a positive finite step in deg/s",
                step_dps,
            ));
        }
        if len == 0 {
            return Err(ConfigError::invalid("len", "at least one state", len));
        }
        Ok(Self {
            min_dps,
            step_dps,
            len,
        })
    }

    /// A grid over `[-full_scale_dps, +full_scale_dps]` with zero exactly on a state.
    /// `full_scale_dps` is rounded up to a whole number of steps.
    pub fn symmetric(full_scale_dps: f64, step_dps: f64) -> Result<Self, ConfigError> {
        if !(full_scale_dps.is_finite() && full_scale_dps > 0.0) {
            return Err(ConfigError::invalid(
                "full_scale_dps",
                "a positive finite full scale in deg/s",
                full_scale_dps,
            ));
        }
        if !(step_dps.is_finite() && step_dps > 0.0) {
            return Err(ConfigError::invalid(
                "step_dps",
                "a positive finite step in deg/s",
                step_dps,
            ));
        }
        let half = (full_scale_dps / step_dps).ceil() as usize;
        Self::new(-(half as f64) * step_dps, step_dps, 2 * half + 1)
    }

    /// Number of states.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Always false: a grid has at least one state.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Spacing between states, deg/s.
    pub fn step_dps(&self) -> f64 {
        self.step_dps
    }

    /// Rate of state 0, deg/s.
    pub fn min_dps(&self) -> f64 {
        self.min_dps
    }

    /// Rate of the last state, deg/s.
    pub fn max_dps(&self) -> f64 {
        self.rate_dps(self.len - 1)
    }

    /// Rate of state `index`, deg/s. Indices past the end extrapolate linearly.
    #[inline]
    pub fn rate_dps(&self, index: usize) -> f64 {
        self.min_dps + index as f64 * self.step_dps
    }

    /// The state nearest to `rate_dps`, or `None` when the rate lies more than half a step
    /// outside the grid (or is not finite).
    pub fn nearest_index(&self, rate_dps: f64) -> Option<usize> {
        let position = ((rate_dps - self.min_dps) / self.step_dps).round();
        if position.is_finite() && position >= 0.0 && position < self.len as f64 {
            Some(position as usize)
        } else {
            None
        }
    }

    /// The state nearest to `rate_dps`, pinned to the first or last state when the rate lies
    /// outside the grid. Callers use it where pinning is the documented behaviour (placing a
    /// window); a NaN rate maps to the centre of the grid.
    pub fn nearest_index_pinned(&self, rate_dps: f64) -> usize {
        let position = ((rate_dps - self.min_dps) / self.step_dps).round();
        if position.is_nan() {
            self.len / 2
        } else if position <= 0.0 {
            0
        } else if position >= (self.len - 1) as f64 {
            self.len - 1
        } else {
            position as usize
        }
    }

    /// The state whose rate is exactly zero, if the grid has one.
    pub fn zero_index(&self) -> Option<usize> {
        let index = self.nearest_index(0.0)?;
        (self.rate_dps(index).abs() <= 1e-9 * self.step_dps).then_some(index)
    }

    /// The span of `len` states centred on `centre` and shifted to lie inside the grid.
    /// A `len` larger than the grid gives the whole grid.
    pub fn centred_span(&self, centre: usize, len: usize) -> WindowSpan {
        let len = len.clamp(1, self.len);
        let start = centre.saturating_sub(len / 2).min(self.len - len);
        WindowSpan { start, len }
    }

    /// The whole grid as one span.
    pub fn full_span(&self) -> WindowSpan {
        WindowSpan {
            start: 0,
            len: self.len,
        }
    }
}

/// A contiguous run of grid states, `start .. start + len`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub struct WindowSpan {
    /// Grid index of the first state.
    pub start: usize,
    /// Number of states.
    pub len: usize,
}

impl WindowSpan {
    /// One past the last grid index.
    pub fn end(&self) -> usize {
        self.start + self.len
    }

    /// Whether grid state `index` lies in the span.
    pub fn contains(&self, index: usize) -> bool {
        index >= self.start && index < self.end()
    }

    /// The grid indices the two spans share, as a range of grid indices.
    pub fn overlap(&self, other: &WindowSpan) -> std::ops::Range<usize> {
        let start = self.start.max(other.start);
        let end = self.end().min(other.end()).max(start);
        start..end
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn default_grid_is_the_papers() {
        let grid = RateGrid::default();
        assert_eq!(grid.step_dps(), 1.0 / 512.0);
        assert_eq!(grid.len(), 512_001);
        let zero = grid.zero_index().unwrap();
        assert_eq!(zero, 256_000);
        assert_eq!(grid.rate_dps(zero), 0.0);
        assert_eq!(grid.min_dps(), -500.0);
        assert_eq!(grid.max_dps(), 500.0);
    }

    #[test]
    fn rejects_bad_parameters_naming_the_key() {
        let err = RateGrid::new(0.0, 0.0, 10).unwrap_err();
        assert!(err.to_string().contains("`step_dps`"), "{err}");
        let err = RateGrid::new(0.0, 1.0, 0).unwrap_err();
        assert!(err.to_string().contains("`len`"), "{err}");
        let err = RateGrid::symmetric(-1.0, 1.0).unwrap_err();
        assert!(err.to_string().contains("`full_scale_dps`"), "{err}");
        let err: Result<RateGrid, _> =
            serde_json::from_str(r#"{"min_dps": 0.0, "step_dps": -1.0, "len": 3}"#);
        assert!(err.unwrap_err().to_string().contains("step_dps"));
    }

    #[test]
    fn nearest_index_refuses_outside_rates() {
        let grid = RateGrid::new(-1.0, 0.5, 5).unwrap();
        assert_eq!(grid.nearest_index(-1.2), Some(0));
        assert_eq!(grid.nearest_index(-1.3), None);
        assert_eq!(grid.nearest_index(1.2), Some(4));
        assert_eq!(grid.nearest_index(1.3), None);
        assert_eq!(grid.nearest_index(f64::NAN), None);
        assert_eq!(grid.nearest_index_pinned(7.0), 4);
        assert_eq!(grid.nearest_index_pinned(-7.0), 0);
    }

    #[test]
    fn spans_stay_inside_the_grid() {
        let grid = RateGrid::new(0.0, 1.0, 100).unwrap();
        assert_eq!(grid.centred_span(0, 10), WindowSpan { start: 0, len: 10 });
        assert_eq!(grid.centred_span(50, 10), WindowSpan { start: 45, len: 10 });
        assert_eq!(grid.centred_span(99, 10), WindowSpan { start: 90, len: 10 });
        assert_eq!(grid.centred_span(5, 1000), grid.full_span());
        let a = WindowSpan { start: 10, len: 10 };
        let b = WindowSpan { start: 15, len: 10 };
        assert_eq!(a.overlap(&b), 15..20);
        assert!(a.overlap(&WindowSpan { start: 40, len: 3 }).is_empty());
    }

    proptest! {
        #[test]
        fn index_rate_round_trip(min in -1000.0f64..1000.0, step in 1e-4f64..10.0, len in 1usize..100_000, pick in 0.0f64..1.0) {
            let grid = RateGrid::new(min, step, len).unwrap();
            let index = ((len - 1) as f64 * pick) as usize;
            prop_assert_eq!(grid.nearest_index(grid.rate_dps(index)), Some(index));
        }

        #[test]
        fn centred_span_contains_centre(len in 1usize..5000, window in 1usize..300, pick in 0.0f64..1.0) {
            let grid = RateGrid::new(0.0, 1.0, len).unwrap();
            let centre = ((len - 1) as f64 * pick) as usize;
            let span = grid.centred_span(centre, window);
            prop_assert!(span.end() <= len);
            prop_assert_eq!(span.len, window.min(len));
            prop_assert!(span.contains(centre));
        }
    }
}
