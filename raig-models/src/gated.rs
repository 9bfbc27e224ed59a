//! A motion model switched by one of the recording's inputs: a robot knows when it cannot be
//! turning (its motors are off, its commanded velocity is zero), and the prior stillness
//! follows that signal. Each step's transition is one of two motion models, chosen by the
//! step's input (`StepContext::inputs`) against a threshold; the offline passes replay the same
//! choice, so smoothing sees the transitions the forward pass used.

use raig_core::config::{BuildContext, MotionModelConfig, require_input_name};
use raig_core::{ConfigError, MotionModel, RateGrid, StepContext, WindowSpan};
use serde::{Deserialize, Serialize};

/// Two motion models and the input that picks one per step: `on` where the input exceeds
/// `threshold`, `off` elsewhere. Rows of either sum to 1 over the grid, so every step's do.
pub struct InputGated {
    input: usize,
    threshold: f64,
    on: Box<dyn MotionModel>,
    off: Box<dyn MotionModel>,
}

impl InputGated {
    /// The gate on input `input` (its index in every step's inputs).
    pub fn new(
        input: usize,
        threshold: f64,
        on: Box<dyn MotionModel>,
        off: Box<dyn MotionModel>,
    ) -> Self {
        Self {
            input,
            threshold,
            on,
            off,
        }
    }

    /// The model of the step `ctx`. The filters hand every step the recording's inputs, so the
    /// input is there; a caller that steps a filter with no inputs at all (a context built
    /// with `StepContext::new`) gets `on`, the model that claims no knowledge of the motors.
    fn chosen(&self, ctx: &StepContext<'_>) -> &dyn MotionModel {
        match ctx.inputs.get(self.input) {
            Some(&v) if v <= self.threshold => self.off.as_ref(),
            _ => self.on.as_ref(),
        }
    }
}

impl MotionModel for InputGated {
    fn scratch_len(&self, max_window_len: usize) -> usize {
        self.on
            .scratch_len(max_window_len)
            .max(self.off.scratch_len(max_window_len))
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
        self.chosen(ctx)
            .propagate(grid, ctx, from, prior, to, out, scratch);
    }

    fn smoothing_scratch_len(&self, max_window_len: usize) -> usize {
        self.on
            .smoothing_scratch_len(max_window_len)
            .max(self.off.smoothing_scratch_len(max_window_len))
    }

    fn propagate_back(
        &self,
        grid: &RateGrid,
        ctx: &StepContext<'_>,
        from: WindowSpan,
        to: WindowSpan,
        weights: &[f64],
        out: &mut [f64],
        scratch: &mut [f64],
    ) {
        self.chosen(ctx)
            .propagate_back(grid, ctx, from, to, weights, out, scratch);
    }

    fn propagate_max(
        &self,
        grid: &RateGrid,
        ctx: &StepContext<'_>,
        from: WindowSpan,
        prior: &[f64],
        to: WindowSpan,
        out: &mut [f64],
        argmax: &mut [u32],
        scratch: &mut [f64],
    ) {
        self.chosen(ctx)
            .propagate_max(grid, ctx, from, prior, to, out, argmax, scratch);
    }
}

/// `[motion] type = "input-gated"`: the motion model `on` where the recording's input `input`
/// is above `threshold` (default 0.5, for a 0/1 flag such as `motors_on`), the model `off`
/// elsewhere. For a ground robot: `off` a long rest (`still-or-moving` with `mean_rest_s` of an
/// hour), `on` the platform's usual prior. The input must be declared by the recording
/// (`--inputs`, `[inputs]` in the array file); a name it lacks is refused when the filter is
/// built, naming `input` and the inputs there are.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InputGatedConfig {
    /// The input's column name.
    pub input: String,
    /// The input is on above this value.
    #[serde(default = "half")]
    pub threshold: f64,
    /// The motion model while the input is on.
    pub on: Box<dyn MotionModelConfig>,
    /// The motion model while the input is off.
    pub off: Box<dyn MotionModelConfig>,
}

fn half() -> f64 {
    0.5
}

#[typetag::serde(name = "input-gated")]
impl MotionModelConfig for InputGatedConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        require_input_name("input", &self.input)?;
        if !self.threshold.is_finite() {
            return Err(ConfigError::invalid(
                "threshold",
                "a finite value of the input",
                self.threshold,
            ));
        }
        self.on.validate().map_err(|e| e.within("on"))?;
        self.off.validate().map_err(|e| e.within("off"))
    }

    fn build(&self, context: &BuildContext) -> Result<Box<dyn MotionModel>, ConfigError> {
        self.validate()?;
        let input = context.input_index("input", &self.input)?;
        Ok(Box::new(InputGated::new(
            input,
            self.threshold,
            self.on.build(context).map_err(|e| e.within("on"))?,
            self.off.build(context).map_err(|e| e.within("off"))?,
        )))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{StillOrMovingConfig, ZeroVelocityConfig};

    fn gate(context: &BuildContext) -> Result<Box<dyn MotionModel>, ConfigError> {
        let text = r#"
            type = "input-gated"
            input = "motors_on"
            [on]
            type = "zero-velocity"
            peak = 10.0
            [off]
            type = "still-or-moving"
            mean_rest_s = 3600.0
        "#;
        let config: Box<dyn MotionModelConfig> =
            raig_core::config::from_toml_str(text, "gate.toml").unwrap();
        config.build(context)
    }

    /// Each step's transition is exactly the chosen model's, forward, backward and
    /// max-product, on a window that moves.
    #[test]
    fn every_step_is_the_model_its_input_chooses() {
        let context =
            BuildContext::new(4, 0.01).with_inputs(vec!["speed".into(), "motors_on".into()]);
        let gated = gate(&context).unwrap();
        let on = ZeroVelocityConfig { peak: 10.0 }.build(&context).unwrap();
        let off = StillOrMovingConfig {
            mean_rest_s: 3600.0,
            ..StillOrMovingConfig::default()
        }
        .build(&context)
        .unwrap();
        let grid = context.grid;
        let zero = grid.zero_index().unwrap();
        let (from, to) = (
            WindowSpan {
                start: zero - 40,
                len: 64,
            },
            WindowSpan {
                start: zero - 20,
                len: 64,
            },
        );
        let prior: Vec<f64> = (0..64)
            .map(|k| 1.0 + (k as f64 * 0.3).sin().abs())
            .collect();
        let weights: Vec<f64> = (0..64)
            .map(|k| 0.5 + (k as f64 * 0.7).cos().abs())
            .collect();
        let scratch_len = gated.smoothing_scratch_len(64).max(gated.scratch_len(64));
        for (inputs, expected) in [([1.0, 1.0], &on), ([1.0, 0.0], &off), ([0.0, 0.5], &off)] {
            let ctx = StepContext::new(3.0, 0.01).with_inputs(&inputs);
            let run = |m: &dyn MotionModel| {
                let mut scratch = vec![0.0; scratch_len];
                let (mut fwd, mut back, mut max) = (vec![0.0; 64], vec![0.0; 64], vec![0.0; 64]);
                let mut at = vec![0u32; 64];
                m.propagate(&grid, &ctx, from, &prior, to, &mut fwd, &mut scratch);
                m.propagate_back(&grid, &ctx, from, to, &weights, &mut back, &mut scratch);
                m.propagate_max(
                    &grid,
                    &ctx,
                    from,
                    &prior,
                    to,
                    &mut max,
                    &mut at,
                    &mut scratch,
                );
                (fwd, back, max, at)
            };
            assert_eq!(
                run(gated.as_ref()),
                run(expected.as_ref()),
                "inputs {inputs:?}"
            );
        }
        // The two models differ, so the choice is seen.
        let ctx_on = StepContext::new(0.0, 0.01).with_inputs(&[0.0, 1.0]);
        let ctx_off = StepContext::new(0.0, 0.01).with_inputs(&[0.0, 0.0]);
        let mut scratch = vec![0.0; scratch_len];
        let (mut a, mut b) = (vec![0.0; 64], vec![0.0; 64]);
        gated.propagate(&grid, &ctx_on, from, &prior, to, &mut a, &mut scratch);
        gated.propagate(&grid, &ctx_off, from, &prior, to, &mut b, &mut scratch);
        assert_ne!(a, b);
    }

    /// An input the recording lacks is refused when built, naming the key, the input and the
    /// inputs there are; a bad threshold or nested key is named with its path.
    #[test]
    fn a_missing_input_is_refused_naming_the_key_and_the_inputs_present() {
        let err =
            gate(&BuildContext::new(4, 0.01).with_inputs(vec!["wheel_l".into(), "wheel_r".into()]))
                .err()
                .unwrap()
                .to_string();
        assert!(
            err.contains("`input`")
                && err.contains("motors_on")
                && err.contains("wheel_l, wheel_r"),
            "{err}"
        );
        let err = gate(&BuildContext::new(4, 0.01)).err().unwrap().to_string();
        assert!(
            err.contains("declares no inputs") && err.contains("--inputs"),
            "{err}"
        );
        let bad = r#"
            type = "input-gated"
            input = "motors_on"
            threshold = nan
            on = { type = "uninformative" }
            off = { type = "still-or-moving", mean_rest_s = -1.0 }
        "#;
        let err = raig_core::config::from_toml_str::<Box<dyn MotionModelConfig>>(bad, "g.toml")
            .err()
            .unwrap()
            .to_string();
        assert!(err.contains("threshold"), "{err}");
        let nested = bad.replace("threshold = nan\n", "");
        let err = raig_core::config::from_toml_str::<Box<dyn MotionModelConfig>>(&nested, "g.toml")
            .err()
            .unwrap()
            .to_string();
        assert!(err.contains("off.mean_rest_s"), "{err}");
    }
}
