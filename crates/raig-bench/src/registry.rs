//! Filters by name (`--filter mean`): each name maps to a default, serializable filter config.

use raig_core::config::FilterConfig;
use raig_filters::{HmmFilterConfig, MeanFilterConfig};

/// The names `--filter` accepts, with one line on each.
pub const FILTER_NAMES: &[(&str, &str)] = &[
    (
        "mean",
        "average of the bias-corrected gyros (biases from the stationary calibration)",
    ),
    (
        "hmm",
        "the RAIG filter: windowed forward algorithm, zero-velocity motion, random-walk bias",
    ),
    (
        "hmm-uninformative",
        "the RAIG filter with the uninformative motion model",
    ),
];

/// The default config of the filter called `name`.
pub fn filter_config(name: &str) -> Result<Box<dyn FilterConfig>, String> {
    match name {
        "mean" => Ok(Box::new(MeanFilterConfig::default())),
        "hmm" => Ok(Box::new(HmmFilterConfig::default())),
        "hmm-uninformative" => Ok(Box::new(HmmFilterConfig {
            motion: Box::new(raig_models::UninformativeConfig {}),
            ..HmmFilterConfig::default()
        })),
        other => Err(format!(
            "unknown filter `{other}`; expected one of: {}",
            FILTER_NAMES
                .iter()
                .map(|(n, _)| *n)
                .collect::<Vec<_>>()
                .join(", ")
        )),
    }
}
