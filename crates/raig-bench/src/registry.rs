//! Filters by name (`--filter mean`): each name maps to a default, serializable filter config.

use raig_core::config::FilterConfig;
use raig_filters::MeanFilterConfig;

/// The names `--filter` accepts, with one line on each.
pub const FILTER_NAMES: &[(&str, &str)] = &[(
    "mean",
    "average of the bias-corrected gyros (biases from the stationary calibration)",
)];

/// The default config of the filter called `name`.
pub fn filter_config(name: &str) -> Result<Box<dyn FilterConfig>, String> {
    match name {
        "mean" => Ok(Box::new(MeanFilterConfig::default())),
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
