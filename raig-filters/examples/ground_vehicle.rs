//! Extending raig with your own robot's motion model: a ground vehicle that mostly drives
//! straight (yaw rate near zero, with a Gaussian spread) and sometimes turns. The model
//! implements `MotionModel`, its config is registered with typetag, and a TOML filter file
//! selects it by name. Run: `cargo run -p raig-filters --example ground_vehicle`.

use raig_core::config::{
    BuildContext, FilterConfig, MotionModelConfig, from_toml_str, require_positive,
};
use raig_core::{
    ConfigError, Frame, InitialConditions, MotionModel, RateGrid, StepContext, WindowSpan,
};
use serde::{Deserialize, Serialize};

/// Next yaw rate: with probability `straight` a Gaussian of `straight_sigma_dps` around 0
/// (driving straight), otherwise uniform over the grid (a turn can start anywhere).
struct MostlyStraight {
    straight: f64,
    straight_sigma_dps: f64,
}

impl MotionModel for MostlyStraight {
    fn propagate(
        &self,
        grid: &RateGrid,
        _ctx: &StepContext<'_>,
        _from: WindowSpan,
        prior: &[f64],
        to: WindowSpan,
        out: &mut [f64],
        _scratch: &mut [f64],
    ) {
        // The next state does not depend on the previous one here, so every row is the same
        // distribution: mass * P(x_t). Rows sum to 1 over the grid (the Gaussian part is
        // normalised on the grid's spacing).
        let mass: f64 = prior.iter().sum();
        let s = self.straight_sigma_dps;
        let norm = grid.step_dps() / (s * (2.0 * std::f64::consts::PI).sqrt());
        let uniform = (1.0 - self.straight) / grid.len() as f64;
        for (j, o) in out.iter_mut().enumerate() {
            let x = grid.rate_dps(to.start + j);
            *o = mass * (uniform + self.straight * norm * (-0.5 * (x / s).powi(2)).exp());
        }
    }
}

/// Its config: `[motion] type = "mostly-straight"`.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct MostlyStraightConfig {
    straight: f64,
    straight_sigma_dps: f64,
}

#[typetag::serde(name = "mostly-straight")]
impl MotionModelConfig for MostlyStraightConfig {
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
    fn build(&self, _context: &BuildContext) -> Result<Box<dyn MotionModel>, ConfigError> {
        self.validate()?;
        Ok(Box::new(MostlyStraight {
            straight: self.straight,
            straight_sigma_dps: self.straight_sigma_dps,
        }))
    }
}

const FILTER_TOML: &str = r#"
type = "hmm"
[motion]
type = "mostly-straight"
straight = 0.9
straight_sigma_dps = 0.05
"#;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // typetag registers configs at link time: make sure raig-filters (and the models it uses)
    // are linked into this binary before deserialising by name.
    raig_filters::link_registered_configs();
    let config: Box<dyn FilterConfig> = from_toml_str(FILTER_TOML, "ground-vehicle.toml")?;
    let n = 4;
    let mut filter = config.build(&BuildContext::new(n, 0.01))?;
    filter
        .reset(&InitialConditions::zero_bias(n, 0.05, 0.01))
        .unwrap();
    // Drive straight for 2 s, turn at 10 deg/s for 1 s, drive straight again.
    let mut state: u64 = 3;
    let mut heading = 0.0;
    for k in 0..500 {
        let truth = if (200..300).contains(&k) { 10.0 } else { 0.0 };
        let rates: Vec<f64> = (0..n)
            .map(|_| {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                truth + 0.1 * ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5)
            })
            .collect();
        let frame = Frame {
            time_s: k as f64 * 0.01,
            rates_dps: &rates,
            truth_rate_dps: Some(truth),
            truth_heading_deg: None,
            inputs: &[],
        };
        heading += filter.step(&frame, 0.01).rate_dps * 0.01;
    }
    println!("heading after the manoeuvre: {heading:.3} deg (truth 10 deg)");
    let bad = from_toml_str::<Box<dyn FilterConfig>>(
        "type = \"hmm\"\n[motion]\ntype = \"mostly-straight\"\nstraight = 2.0\nstraight_sigma_dps = 0.05\n",
        "bad.toml",
    );
    println!(
        "a bad value is refused: {}",
        bad.err().map(|e| e.to_string()).unwrap_or_default()
    );
    Ok(())
}
