//! The CLI as a library: a program that links its own typetag-registered motion model and
//! calls `raig_cli::try_run_from` gets every `raig` command with the model available by its
//! `type` name (what a robot's own `fn main() { raig_cli::run() }` does), and a name nothing
//! registered is refused naming it.

use raig_core::config::{BuildContext, MotionModelConfig, require_positive};
use raig_core::{ConfigError, MotionModel, RateGrid, StepContext, WindowSpan};
use serde::{Deserialize, Serialize};

/// A motion model the built-in registry does not have: the rate keeps its state with
/// probability `stay`, otherwise it jumps anywhere on the grid.
struct Sticky {
    stay: f64,
}

impl MotionModel for Sticky {
    fn propagate(
        &self,
        grid: &RateGrid,
        _ctx: &StepContext<'_>,
        from: WindowSpan,
        prior: &[f64],
        to: WindowSpan,
        out: &mut [f64],
        _scratch: &mut [f64],
    ) {
        let mass: f64 = prior.iter().sum();
        let jump = (1.0 - self.stay) * mass / grid.len() as f64;
        for (j, o) in out.iter_mut().enumerate() {
            let state = to.start + j;
            let kept = state
                .checked_sub(from.start)
                .and_then(|k| prior.get(k))
                .copied()
                .unwrap_or(0.0);
            *o = self.stay * kept + jump;
        }
    }
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct StickyConfig {
    stay: f64,
}

#[typetag::serde(name = "sticky-test")]
impl MotionModelConfig for StickyConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        require_positive("stay", self.stay, "probability")?;
        if self.stay >= 1.0 {
            return Err(ConfigError::invalid(
                "stay",
                "a probability below 1",
                self.stay,
            ));
        }
        Ok(())
    }

    fn build(&self, _context: &BuildContext) -> Result<Box<dyn MotionModel>, ConfigError> {
        self.validate()?;
        Ok(Box::new(Sticky { stay: self.stay }))
    }
}

#[test]
fn a_linked_model_is_available_to_every_command_by_name() {
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("own-model");
    std::fs::create_dir_all(&dir).unwrap();
    let (log, out) = (dir.join("servo.csv"), dir.join("out.csv"));
    let s = |p: &std::path::Path| p.display().to_string();
    raig_cli::try_run_from([
        "raig",
        "simulate",
        "--duration",
        "2min",
        "--gyros",
        "4",
        "--seed",
        "9",
        "-o",
        &s(&log),
    ])
    .unwrap();
    let config = dir.join("sticky.toml");
    std::fs::write(
        &config,
        "type = \"hmm\"\n[motion]\ntype = \"sticky-test\"\nstay = 0.999\n",
    )
    .unwrap();
    raig_cli::try_run_from([
        "raig",
        "filter",
        &s(&log),
        "--config",
        &s(&config),
        "-o",
        &s(&out),
    ])
    .unwrap();
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(
        text.starts_with("t_s,rate_dps,heading_deg"),
        "{}",
        &text[..80]
    );
    // One row per frame after the header: 2 min at 100 Hz.
    assert_eq!(text.lines().count(), 1 + 12_000);
    // The model's own validation runs on load, naming the key.
    std::fs::write(
        &config,
        "type = \"hmm\"\n[motion]\ntype = \"sticky-test\"\nstay = 1.5\n",
    )
    .unwrap();
    let refuse = || {
        let args = [
            "raig",
            "filter",
            &s(&log),
            "--config",
            &s(&config),
            "-o",
            &s(&out),
        ];
        format!("{:#}", raig_cli::try_run_from(args).unwrap_err())
    };
    let text = refuse();
    assert!(text.contains("motion.stay"), "{text}");
    // A name nothing registered is refused with the name.
    std::fs::write(&config, "type = \"hmm\"\n[motion]\ntype = \"not-linked\"\n").unwrap();
    let text = refuse();
    assert!(text.contains("not-linked"), "{text}");
}
