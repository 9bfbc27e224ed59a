//! The learned model's TOML config (`type = "learned"`, `path = "motion.json"`): the file
//! loaded at build, refused when it was trained for another grid or sample period.

use std::path::PathBuf;

use raig_core::config::{BuildContext, MotionModelConfig};
use raig_core::{ConfigError, MotionModel, RateGrid};
use serde::{Deserialize, Serialize};

use super::LearnedMotion;

/// Config of the learned model (TOML: `type = "learned"`, `path = "motion.json"`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LearnedMotionConfig {
    /// The trained model file (from `raig train-motion`).
    pub path: PathBuf,
}

#[typetag::serde(name = "learned")]
impl MotionModelConfig for LearnedMotionConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        if self.path.as_os_str().is_empty() {
            return Err(ConfigError::invalid(
                "path",
                "the path of a trained motion file",
                "an empty path",
            ));
        }
        Ok(())
    }

    fn build(&self, context: &BuildContext) -> Result<Box<dyn MotionModel>, ConfigError> {
        let model = LearnedMotion::load(&self.path).map_err(|e| ConfigError::Incompatible {
            key: "path".into(),
            message: e.to_string(),
        })?;
        let trained = RateGrid::try_from(model.grid).map_err(|e| e.within("path"))?;
        if trained != context.grid {
            return Err(ConfigError::Incompatible {
                key: "path".into(),
                message: format!(
                    "{} was trained for another grid ({} states from {} deg/s in steps of {} deg/s); the filter's grid has {} states from {} deg/s in steps of {} deg/s",
                    self.path.display(),
                    trained.len(),
                    trained.min_dps(),
                    trained.step_dps(),
                    context.grid.len(),
                    context.grid.min_dps(),
                    context.grid.step_dps()
                ),
            });
        }
        model
            .check_period(context.sample_period_s)
            .map_err(|message| ConfigError::Incompatible {
                key: "path".into(),
                message: format!("{}: {message}", self.path.display()),
            })?;
        Ok(Box::new(model))
    }
}
