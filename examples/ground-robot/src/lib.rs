//! A ground robot's own motion model for raig, the worked example of the README's "Write your
//! own motion model": the robot's controller logs the yaw rate it commands (`cmd_yaw_dps`),
//! and while it commands none the robot drives straight or stands, so its yaw rate is near 0;
//! while it commands a turn, the rate can be anything. The model reads the command from each
//! step's inputs ([`StepContext::inputs`]), its config is registered with typetag as
//! `type = "commanded-turns"`, and `src/main.rs` hands every `raig` command to
//! [`raig_cli::run`] with the model linked in.

use raig_core::config::{BuildContext, MotionModelConfig, require_positive};
use raig_core::{ConfigError, MotionModel, RateGrid, StepContext, WindowSpan};
use serde::{Deserialize, Serialize};

/// The yaw rate's transition: with no turn commanded, the next rate is `N(0,
/// straight_sigma_dps^2)` with probability `straight` and anywhere on the grid otherwise (a
/// turn the log missed, a push); with a turn commanded, anywhere on the grid. The next rate
/// does not depend on the last, so every row is the same distribution.
pub struct CommandedTurns {
    /// The command's index in every step's inputs.
    command: usize,
    straight: f64,
    straight_sigma_dps: f64,
}

impl MotionModel for CommandedTurns {
    fn propagate(
        &self,
        grid: &RateGrid,
        ctx: &StepContext<'_>,
        _from: WindowSpan,
        prior: &[f64],
        to: WindowSpan,
        out: &mut [f64],
        _scratch: &mut [f64],
    ) {
        let mass: f64 = prior.iter().sum();
        let turning = ctx.inputs.get(self.command).is_some_and(|c| *c != 0.0);
        let straight = if turning { 0.0 } else { self.straight };
        let s = self.straight_sigma_dps;
        // The Gaussian normalised on the grid's spacing: rows sum to 1 over the grid.
        let norm = grid.step_dps() / (s * (2.0 * std::f64::consts::PI).sqrt());
        let uniform = (1.0 - straight) / grid.len() as f64;
        for (j, o) in out.iter_mut().enumerate() {
            let x = grid.rate_dps(to.start + j);
            *o = mass * (uniform + straight * norm * (-0.5 * (x / s).powi(2)).exp());
        }
    }
}

/// `[motion] type = "commanded-turns"`: the input `command` (default `cmd_yaw_dps`, declared
/// with `--inputs`) is the commanded yaw rate; `straight` the probability that the robot keeps
/// to `N(0, straight_sigma_dps^2)` while it commands no turn.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CommandedTurnsConfig {
    /// The input holding the commanded yaw rate.
    #[serde(default = "default_command")]
    pub command: String,
    /// Probability of keeping near zero while no turn is commanded, in [0, 1).
    pub straight: f64,
    /// The spread of the yaw rate then, deg/s.
    pub straight_sigma_dps: f64,
}

fn default_command() -> String {
    "cmd_yaw_dps".into()
}

#[typetag::serde(name = "commanded-turns")]
impl MotionModelConfig for CommandedTurnsConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        if !(0.0..1.0).contains(&self.straight) {
            return Err(ConfigError::invalid(
                "straight",
                "a probability in [0, 1)",
                self.straight,
            ));
        }
        require_positive("straight_sigma_dps", self.straight_sigma_dps, "deg/s")
    }

    fn build(&self, context: &BuildContext) -> Result<Box<dyn MotionModel>, ConfigError> {
        self.validate()?;
        Ok(Box::new(CommandedTurns {
            command: context.input_index("command", &self.command)?,
            straight: self.straight,
            straight_sigma_dps: self.straight_sigma_dps,
        }))
    }
}

/// Called by `main` so that this crate, and with it the typetag registration above, is
/// linked into the binary (a crate nothing refers to is left out).
pub fn link() {}
