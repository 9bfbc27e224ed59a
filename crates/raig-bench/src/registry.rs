//! Filters by name (`--filter mean`): each name maps to a default, serializable filter config.

use raig_core::config::FilterConfig;
use raig_filters::{
    CorrelationSpec, GainMode, HmmFilterConfig, KalmanFilterConfig, MeanFilterConfig,
    OlcFilterConfig, ZuptMeanConfig,
};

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
    (
        "kalman",
        "Bayard-Ploen Kalman virtual gyro, time-varying, uncorrelated gyros (rho = 0)",
    ),
    (
        "kalman-empirical",
        "the Kalman filter with the calibration segment's empirical correlation",
    ),
    (
        "kalman-steady",
        "the Kalman filter with its steady-state (Riccati) gain",
    ),
    (
        "olc",
        "optimal linear combination, weights from the calibration covariance",
    ),
    (
        "zupt-mean",
        "the mean filter with biases re-estimated while a zero-rate detector says still",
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
        "kalman" => Ok(Box::new(KalmanFilterConfig::default())),
        "kalman-empirical" => Ok(Box::new(KalmanFilterConfig {
            correlation: CorrelationSpec::Empirical,
            ..KalmanFilterConfig::default()
        })),
        "kalman-steady" => Ok(Box::new(KalmanFilterConfig {
            gain: GainMode::SteadyState,
            ..KalmanFilterConfig::default()
        })),
        "olc" => Ok(Box::new(OlcFilterConfig::default())),
        "zupt-mean" => Ok(Box::new(ZuptMeanConfig::default())),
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

/// The hmm filter with the motion model named on the command line: `zero-velocity`,
/// `uninformative` or `learned:PATH`.
pub fn hmm_with_motion(filter: &str, motion: &str) -> Result<Box<dyn FilterConfig>, String> {
    if !filter.starts_with("hmm") {
        return Err(format!(
            "--motion applies to the hmm filter, not to `{filter}`"
        ));
    }
    let motion: Box<dyn raig_core::MotionModelConfig> = match motion {
        "zero-velocity" => Box::new(raig_models::ZeroVelocityConfig::default()),
        "uninformative" => Box::new(raig_models::UninformativeConfig {}),
        other => match other.strip_prefix("learned:") {
            Some(path) if !path.is_empty() => {
                Box::new(raig_models::LearnedMotionConfig { path: path.into() })
            }
            _ => {
                return Err(format!(
                    "--motion `{other}`: expected zero-velocity, uninformative or learned:PATH"
                ));
            }
        },
    };
    Ok(Box::new(HmmFilterConfig {
        motion,
        ..HmmFilterConfig::default()
    }))
}
