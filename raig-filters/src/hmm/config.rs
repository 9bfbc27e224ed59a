//! The RAIG filter's TOML config (`type = "hmm"`): the grid, the four models, other
//! observations of the rate, faults, smoothing and evidence, validated on load (errors name the key), and `build`.

use raig_core::config::{
    BiasModelConfig, BuildContext, FilterConfig, MotionModelConfig, NoiseModelConfig,
    RateObservationConfig, WindowConfig,
};
use raig_core::grid::{DEFAULT_FULL_SCALE_DPS, DEFAULT_STEP_DPS};
use raig_core::{
    ArrayShape, BiasModel, ConfigError, MotionModel, NoiseModel, RateFilter, RateGrid, Smoothing,
    StateWindow,
};
use raig_models::{
    GaussianNoiseConfig, PrefilterWindowConfig, RandomWalkBiasConfig, ZeroVelocityConfig,
};
use serde::{Deserialize, Serialize};

use super::WindowedForward;
use crate::faults::{FaultConfig, FaultMonitor};

/// Config of the RAIG filter (TOML: `type = "hmm"`), every model a table with its own `type`.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HmmFilterConfig {
    /// The rate grid (default: 1/512 deg/s over +-500 deg/s, or over the sensor's full scale
    /// or the data's largest reading when that is wider).
    #[serde(default)]
    pub grid: HmmGridConfig,
    /// The window of active states (default `prefilter`, 128 states).
    #[serde(default = "default_window")]
    pub window: Box<dyn WindowConfig>,
    /// The angle-random-walk model (default `gaussian`, sigma from the calibration).
    #[serde(default = "default_noise")]
    pub noise: Box<dyn NoiseModelConfig>,
    /// The bias model (default `random-walk`).
    #[serde(default = "default_bias")]
    pub bias: Box<dyn BiasModelConfig>,
    /// The motion model (default `zero-velocity`, peak 10).
    #[serde(default = "default_motion")]
    pub motion: Box<dyn MotionModelConfig>,
    /// Fault detection and exclusion (saturated, stuck and outlying gyros).
    #[serde(default)]
    pub faults: FaultConfig,
    /// Observations of the rate besides the gyros, from the recording's inputs
    /// (`[[observations]]` tables, such as `type = "input-rate"` for a wheel-odometry yaw
    /// rate); none by default.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub observations: Vec<Box<dyn RateObservationConfig>>,
    /// An offline pass over the whole log: `"fixed-interval"`, `"lag:2s"` or `"viterbi"`
    /// (absent: the forward filter's estimates). See [`crate::smooth`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub smooth: Option<Smoothing>,
    /// With `smooth` over the whole log (fixed-interval, Viterbi): rounds of re-estimating the
    /// biases from a smoothing, non-causally over the bias model's time constant, each followed
    /// by smoothing again under them (default 1, at most [`MAX_BIAS_ROUNDS`]); 0 keeps the
    /// forward pass's biases.
    #[serde(default = "one_round", skip_serializing_if = "is_one_round")]
    pub smooth_bias_rounds: usize,
    /// A frame whose MAP is exactly 0 teaches the biases only once the MAP has stayed at 0
    /// this long, s (default 0: at once, as in the paper; see
    /// [`WindowedForward::with_rest_learning`]).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub learn_at_rest_after_s: f64,
    /// Score every frame by its predictive log-likelihood (diagnostic `evidence`; see
    /// [`WindowedForward::score_evidence`]); needs `noise.type = "gaussian"`.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub evidence: bool,
}

/// The HMM's rate grid (TOML: the `grid` table): a step and, optionally, a half-range; or an
/// explicit grid (`min_dps` and `len` with the step).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HmmGridConfig {
    /// Spacing of the states, deg/s (the paper's 1/512).
    pub step_dps: f64,
    /// The grid covers +-range_dps; absent: +-500 deg/s, or the sensor's full scale (or the
    /// data's largest reading) plus 5% when that is wider.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub range_dps: Option<f64>,
    /// Rate of state 0, deg/s, for an explicit grid (with `len`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub min_dps: Option<f64>,
    /// Number of states of an explicit grid (with `min_dps`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub len: Option<usize>,
}

impl Default for HmmGridConfig {
    fn default() -> Self {
        Self {
            step_dps: DEFAULT_STEP_DPS,
            range_dps: None,
            min_dps: None,
            len: None,
        }
    }
}

/// Grids beyond this many states are refused (a window moves over them, but a learned model or
/// a full-grid window would allocate per state): 100 million states.
pub const MAX_GRID_STATES: f64 = 1e8;

impl HmmGridConfig {
    /// The grid for `context`; errors name the key (relative to `grid`).
    pub fn grid(&self, context: &BuildContext) -> Result<RateGrid, ConfigError> {
        raig_core::config::require_positive("step_dps", self.step_dps, "deg/s")?;
        let grid = match (self.min_dps, self.len) {
            (Some(min), Some(len)) => RateGrid::new(min, self.step_dps, len)?,
            (None, None) => {
                let range = match (self.range_dps, context.rate_range_dps) {
                    (Some(r), _) => {
                        raig_core::config::require_positive("range_dps", r, "deg/s")?;
                        r
                    }
                    (None, Some(r)) if r * 1.05 > DEFAULT_FULL_SCALE_DPS => r * 1.05,
                    _ => DEFAULT_FULL_SCALE_DPS,
                };
                let states = 2.0 * (range / self.step_dps).ceil() + 1.0;
                if states > MAX_GRID_STATES {
                    return Err(ConfigError::invalid(
                        "step_dps",
                        format!(
                            "a step that keeps +-{range} deg/s within {MAX_GRID_STATES:e} states (at least {} deg/s)",
                            2.0 * range / MAX_GRID_STATES
                        ),
                        self.step_dps,
                    ));
                }
                RateGrid::symmetric(range, self.step_dps)?
            }
            _ => {
                return Err(ConfigError::invalid(
                    if self.min_dps.is_some() {
                        "len"
                    } else {
                        "min_dps"
                    },
                    "min_dps and len together (an explicit grid), or neither",
                    "only one of them",
                ));
            }
        };
        // A grid much coarser than the noise cannot resolve the rate: at least 16 states across
        // the range the window covers.
        if grid.len() < 16 {
            return Err(ConfigError::invalid(
                "step_dps",
                format!(
                    "a step that gives the grid at least 16 states (this one gives {})",
                    grid.len()
                ),
                self.step_dps,
            ));
        }
        Ok(grid)
    }
}

impl From<RateGrid> for HmmGridConfig {
    fn from(grid: RateGrid) -> Self {
        Self {
            step_dps: grid.step_dps(),
            range_dps: None,
            min_dps: Some(grid.rate_dps(0)),
            len: Some(grid.len()),
        }
    }
}
fn default_window() -> Box<dyn WindowConfig> {
    Box::new(PrefilterWindowConfig::default())
}
fn default_noise() -> Box<dyn NoiseModelConfig> {
    Box::new(GaussianNoiseConfig::default())
}
fn default_bias() -> Box<dyn BiasModelConfig> {
    Box::new(RandomWalkBiasConfig::default())
}
fn default_motion() -> Box<dyn MotionModelConfig> {
    Box::new(ZeroVelocityConfig::default())
}

impl Default for HmmFilterConfig {
    fn default() -> Self {
        Self {
            grid: HmmGridConfig::default(),
            window: default_window(),
            noise: default_noise(),
            bias: default_bias(),
            motion: default_motion(),
            faults: FaultConfig::default(),
            observations: Vec::new(),
            smooth: None,
            smooth_bias_rounds: 1,
            learn_at_rest_after_s: 0.0,
            evidence: false,
        }
    }
}

/// The most rounds of bias re-estimation `smooth_bias_rounds` takes.
pub const MAX_BIAS_ROUNDS: usize = 10;

fn one_round() -> usize {
    1
}

fn is_one_round(rounds: &usize) -> bool {
    *rounds == 1
}

fn is_zero(seconds: &f64) -> bool {
    *seconds == 0.0
}

/// The filter `HmmFilterConfig` builds: every model boxed.
pub type DynWindowedForward = WindowedForward<
    Box<dyn NoiseModel>,
    Box<dyn BiasModel>,
    Box<dyn MotionModel>,
    Box<dyn StateWindow>,
>;

#[typetag::serde(name = "hmm")]
impl FilterConfig for HmmFilterConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        self.grid
            .grid(&BuildContext::new(1, 0.01))
            .map_err(|e| e.within("grid"))?;
        self.faults.validate().map_err(|e| e.within("faults"))?;
        self.window.validate().map_err(|e| e.within("window"))?;
        self.noise.validate().map_err(|e| e.within("noise"))?;
        self.bias.validate().map_err(|e| e.within("bias"))?;
        self.motion.validate().map_err(|e| e.within("motion"))?;
        for (i, o) in self.observations.iter().enumerate() {
            o.validate()
                .map_err(|e| e.within(&format!("observations[{i}]")))?;
        }
        if !(self.learn_at_rest_after_s.is_finite() && self.learn_at_rest_after_s >= 0.0) {
            return Err(ConfigError::invalid(
                "learn_at_rest_after_s",
                "a finite number of seconds, at least 0",
                self.learn_at_rest_after_s,
            ));
        }
        if self.smooth_bias_rounds > MAX_BIAS_ROUNDS {
            return Err(ConfigError::invalid(
                "smooth_bias_rounds",
                format!("at most {MAX_BIAS_ROUNDS} rounds"),
                self.smooth_bias_rounds,
            ));
        }
        if self.evidence {
            let noise = self
                .noise
                .build(&BuildContext::new(1, 0.01))
                .map_err(|e| e.within("noise"))?;
            if noise
                .quadratic_log_likelihood(
                    &raig_core::StepContext::new(0.0, 0.01),
                    &[0.0],
                    &[0.0],
                    &[true],
                )
                .is_none()
            {
                return Err(ConfigError::Incompatible {
                    key: "evidence".into(),
                    message: "the predictive log-likelihood needs a Gaussian noise model (noise.type = \"gaussian\")".into(),
                });
            }
        }
        Ok(())
    }

    fn build(&self, context: &BuildContext) -> Result<Box<dyn RateFilter>, ConfigError> {
        self.validate()?;
        let grid = self.grid.grid(context).map_err(|e| e.within("grid"))?;
        let context = BuildContext {
            grid,
            ..context.clone()
        };
        let window = self
            .window
            .build(&context)
            .map_err(|e| e.within("window"))?;
        let noise = self.noise.build(&context).map_err(|e| e.within("noise"))?;
        let bias = self.bias.build(&context).map_err(|e| e.within("bias"))?;
        let motion = self
            .motion
            .build(&context)
            .map_err(|e| e.within("motion"))?;
        let observations = self
            .observations
            .iter()
            .enumerate()
            .map(|(i, o)| {
                o.build(&context)
                    .map_err(|e| e.within(&format!("observations[{i}]")))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let mut filter: DynWindowedForward =
            WindowedForward::new(grid, noise, bias, motion, window)
                .with_observations(observations)
                .with_faults(FaultMonitor::new(
                    self.faults.clone(),
                    context.full_scale_dps,
                ))
                .with_shape(ArrayShape::new(context.n_gyros, context.sample_period_s))
                .with_bias_rounds(self.smooth_bias_rounds)
                .with_rest_learning(self.learn_at_rest_after_s);
        if self.smooth.is_some() {
            filter.record_tape();
        }
        if self.evidence {
            filter.score_evidence();
        }
        Ok(Box::new(filter))
    }

    fn smoothing(&self) -> Option<Smoothing> {
        self.smooth
    }
}
