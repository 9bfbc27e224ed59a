//! Filters by name: the single source of the names `--filter` (rate filters) and `--attitude`
//! (attitude filters), `raig config`, the fuzz harness and the Python package accept, their
//! help lines and their default configs (an experiment file writes the same configs as TOML,
//! `type = "..."`).

use raig_core::config::{AttitudeConfig, FilterConfig};
use raig_filters::{
    CorrelationSpec, GainMode, HmmFilterConfig, KalmanFilterConfig, MeanFilterConfig,
    OlcFilterConfig, SixDConfig, ZuptMeanConfig,
};

/// One named filter: its name, one line on it and its default config.
pub struct NamedFilter {
    /// The name (`--filter NAME`).
    pub name: &'static str,
    /// One line on it, for help texts.
    pub about: &'static str,
    /// Its default config.
    pub config: fn() -> Box<dyn FilterConfig>,
}

/// Every named filter, in help order.
pub const FILTERS: &[NamedFilter] = &[
    NamedFilter {
        name: "mean",
        about: "average of the bias-corrected gyros (biases from the stationary calibration)",
        config: || Box::new(MeanFilterConfig::default()),
    },
    NamedFilter {
        name: "hmm",
        about: "the RAIG filter: windowed forward algorithm, zero-velocity motion, random-walk bias",
        config: || Box::new(HmmFilterConfig::default()),
    },
    NamedFilter {
        name: "hmm-paper",
        about: "the paper's RAIG filter, named: zero-velocity motion with peak 10 (what `hmm` is today)",
        config: || {
            Box::new(HmmFilterConfig {
                motion: Box::new(raig_models::ZeroVelocityConfig { peak: 10.0 }),
                ..HmmFilterConfig::default()
            })
        },
    },
    NamedFilter {
        name: "hmm-still",
        about: "the RAIG filter with the still-or-moving prior (rests and motions of 10 s), a +-1 deg/s window, biases learnt at rests of 0.5 s",
        config: || {
            Box::new(HmmFilterConfig {
                motion: Box::new(raig_models::StillOrMovingConfig::default()),
                // +-1 deg/s at the default 1/512-deg/s step: the window covers the likelihood
                // (5 sigma of a frame's noise up to 0.2 deg/s), so the result no longer
                // depends on its length (1025, 2049 and 4097 states give the same figures).
                window: Box::new(raig_models::PrefilterWindowConfig { len: 1025 }),
                learn_at_rest_after_s: 0.5,
                ..HmmFilterConfig::default()
            })
        },
    },
    NamedFilter {
        name: "hmm-uninformative",
        about: "the RAIG filter with the uninformative motion model",
        config: || {
            Box::new(HmmFilterConfig {
                motion: Box::new(raig_models::UninformativeConfig {}),
                ..HmmFilterConfig::default()
            })
        },
    },
    NamedFilter {
        name: "kalman",
        about: "Bayard-Ploen Kalman virtual gyro, time-varying, uncorrelated gyros (rho = 0)",
        config: || Box::new(KalmanFilterConfig::default()),
    },
    NamedFilter {
        name: "kalman-empirical",
        about: "the Kalman filter with the calibration segment's empirical correlation",
        config: || {
            Box::new(KalmanFilterConfig {
                correlation: CorrelationSpec::Empirical,
                ..KalmanFilterConfig::default()
            })
        },
    },
    NamedFilter {
        name: "kalman-steady",
        about: "the Kalman filter with its steady-state (Riccati) gain",
        config: || {
            Box::new(KalmanFilterConfig {
                gain: GainMode::SteadyState,
                ..KalmanFilterConfig::default()
            })
        },
    },
    NamedFilter {
        name: "olc",
        about: "optimal linear combination, weights from the calibration covariance",
        config: || Box::new(OlcFilterConfig::default()),
    },
    NamedFilter {
        name: "zupt-mean",
        about: "the mean filter with biases re-estimated while a zero-rate detector says still",
        config: || Box::new(ZuptMeanConfig::default()),
    },
];

/// The names and help lines, in order.
pub fn filter_names() -> impl Iterator<Item = (&'static str, &'static str)> {
    FILTERS.iter().map(|f| (f.name, f.about))
}

/// The `--filter` help text: one line per name.
pub fn help_text() -> String {
    let mut text = String::from("The filter, by name:\n");
    for (name, about) in filter_names() {
        text.push_str(&format!("  {name:<17} {about}\n"));
    }
    text
}

/// The default config of the filter called `name`.
pub fn filter_config(name: &str) -> Result<Box<dyn FilterConfig>, String> {
    match FILTERS.iter().find(|f| f.name == name) {
        Some(f) => Ok((f.config)()),
        None => Err(format!(
            "unknown filter `{name}`; expected one of: {}",
            filter_names()
                .map(|(n, _)| n)
                .collect::<Vec<_>>()
                .join(", ")
        )),
    }
}

/// The hmm filter with the motion model named on the command line: `zero-velocity`,
/// `still-or-moving`, `uninformative` or `learned:PATH`. Only `hmm` takes `--motion`: the other names fix their
/// model already, and combining them would silently drop one.
pub fn hmm_with_motion(filter: &str, motion: &str) -> Result<Box<dyn FilterConfig>, String> {
    if filter != "hmm" {
        return Err(if filter.starts_with("hmm") {
            format!(
                "--motion conflicts with --filter {filter}, which names its motion model already; use --filter hmm --motion {motion}"
            )
        } else {
            format!("--motion applies to the hmm filter, not to `{filter}`")
        });
    }
    let motion: Box<dyn raig_core::MotionModelConfig> = match motion {
        "zero-velocity" => Box::new(raig_models::ZeroVelocityConfig::default()),
        "still-or-moving" => Box::new(raig_models::StillOrMovingConfig::default()),
        "uninformative" => Box::new(raig_models::UninformativeConfig {}),
        other => match other.strip_prefix("learned:") {
            Some(path) if !path.is_empty() => {
                Box::new(raig_models::LearnedMotionConfig { path: path.into() })
            }
            _ => {
                return Err(format!(
                    "--motion `{other}`: expected zero-velocity, still-or-moving, uninformative or learned:PATH"
                ));
            }
        },
    };
    Ok(Box::new(HmmFilterConfig {
        motion,
        ..HmmFilterConfig::default()
    }))
}

/// One named attitude filter: its name, one line on it and its default config.
pub struct NamedAttitude {
    /// The name (`--attitude NAME`).
    pub name: &'static str,
    /// One line on it, for help texts.
    pub about: &'static str,
    /// Its default config.
    pub config: fn() -> Box<dyn AttitudeConfig>,
}

/// Every named attitude filter, in help order.
pub const ATTITUDES: &[NamedAttitude] = &[NamedAttitude {
    name: "6d",
    about: "the fused rates corrected by gravity (accelerometers low-passed in an almost inertial frame, VQF's defaults), horizontal bias learnt in motion, all axes at rest",
    config: || Box::new(SixDConfig::default()),
}];

/// The `--attitude` help text: one line per name.
pub fn attitude_help_text() -> String {
    let mut text = String::from(
        "The attitude filter, by name (needs --array with accelerometers and --axes xyz):\n",
    );
    for a in ATTITUDES {
        text.push_str(&format!("  {:<17} {}\n", a.name, a.about));
    }
    text
}

/// The default config of the attitude filter called `name`.
pub fn attitude_config(name: &str) -> Result<Box<dyn AttitudeConfig>, String> {
    match ATTITUDES.iter().find(|a| a.name == name) {
        Some(a) => Ok((a.config)()),
        None => Err(format!(
            "unknown attitude filter `{name}`; expected one of: {}",
            ATTITUDES
                .iter()
                .map(|a| a.name)
                .collect::<Vec<_>>()
                .join(", ")
        )),
    }
}
