//! The robot loop: build a filter from TOML, calibrate on the stationary start, then `step`
//! one frame at a time as frames arrive, timing each step (the latency a robot sees from a
//! frame's arrival to its estimate). One axis, or three (one filter per body axis, and the
//! attitude: the `6d` filter on the fused rates and the array's mean specific force, as
//! `raig filter --axes xyz --attitude 6d`). Frames come from the built-in 3-axis simulator (a
//! ground robot with mixed mountings and accelerometers, read through its array file), fed
//! one at a time as a serial reader would hand them over.
//!
//! ```sh
//! cargo run --release -p raig-fuse --example online -- 72      # n = 72 gyros, one axis
//! cargo run --release -p raig-fuse --example online -- 72 xyz  # three axes and attitude
//! ```

use std::time::{Duration, Instant};

use raig_core::attitude::{AttitudeError, Axis, rotation_between, rpy_deg};
use raig_core::config::{AttitudeConfig, from_toml_str};
use raig_core::{FilterConfig, RateSampling, Recording, Seconds};
use raig_filters::FrameLoop;
use raig_fuse::{AttitudeRun, mean_force, prepare};
use raig_io::SpecificForce;

/// The filter, as a robot's config file would give it.
const FILTER_TOML: &str = r#"
type = "hmm"
[motion]
type = "zero-velocity"
"#;

/// The attitude filter, as a robot's config file would give it (its defaults; `raig config
/// 6d` prints every key).
const ATTITUDE_TOML: &str = r#"
type = "6d"
"#;

/// Seconds of stationary start used to calibrate.
const CALIBRATION_S: f64 = 30.0;

/// A simulated ground robot with `n` IMUs, through its array file: body axes `axes`, the
/// specific force, and the true attitude at each frame.
struct Robot {
    axes: Vec<Recording>,
    force: SpecificForce,
    truth: Vec<raig_core::attitude::Quaternion>,
}

fn robot(n: usize, axes: &[Axis]) -> anyhow::Result<Robot> {
    use raig_sim::body::{BodyProfile, BodySimConfig, MountingSet, simulate_body};
    let config = BodySimConfig::new(
        n,
        BodyProfile::GroundRobot,
        MountingSet::Mixed,
        Seconds(150.0),
        7,
    )?;
    let sim = simulate_body(&config)?;
    let text = toml::to_string(&sim.array_file())?;
    let description = raig_io::ArrayDescription::from_toml(&text, "robot.array.toml")?;
    let raw = sim.recording()?;
    Ok(Robot {
        axes: description.body_axes_of(&raw, axes, "robot.array.toml")?,
        force: description.specific_force_of(&raw, "robot.array.toml")?,
        truth: sim.truth_attitude,
    })
}

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let n: usize = args.next().map_or(Ok(72), |a| a.parse())?;
    let axes = args.next().unwrap_or_else(|| "z".into());
    let three = match axes.as_str() {
        "z" => false,
        "xyz" => true,
        other => anyhow::bail!("axes: `z` or `xyz`, not `{other}`"),
    };
    let config: Box<dyn FilterConfig> = from_toml_str(FILTER_TOML, "online.toml")?;
    // The array's body axes: each frame of a stream is one instant of the robot.
    let Robot {
        axes: streams,
        force,
        truth,
    } = robot(n, if three { &Axis::ALL } else { &[Axis::Z] })?;
    let sampling = RateSampling::IntervalMean;
    // Calibrate each axis on the frames of its stationary start (what a robot buffers at
    // power-up), then start the loop.
    let mut filters = Vec::new();
    let mut period_s = 0.0;
    for stream in &streams {
        let end = stream.index_after(CALIBRATION_S) + 1;
        let start = stream.slice(0..end)?;
        let prepared = prepare(
            config.as_ref(),
            &start,
            Seconds(CALIBRATION_S),
            None,
            Some(2000.0),
        )?;
        period_s = prepared.calibration.initial.sample_period_s;
        let frame_loop = FrameLoop::new(sampling, period_s);
        filters.push((prepared.filter, frame_loop, end));
    }
    let first = filters[0].2;
    // The attitude filter starts level on the calibration's mean specific force.
    let mut attitude = match three {
        true => {
            let config: Box<dyn AttitudeConfig> = from_toml_str(ATTITUDE_TOML, "attitude.toml")?;
            let initial = mean_force(&force.mean_mps2[..first])?;
            Some(AttitudeRun::new(
                config.as_ref(),
                period_s,
                sampling,
                initial,
                [Some(2000.0); 3],
            )?)
        }
        false => None,
    };
    let mut latencies = Vec::with_capacity(streams[0].len());
    let mut last = (0.0, [1.0, 0.0, 0.0, 0.0]);
    for k in first..streams[0].len() {
        // A frame arrives (per axis, the same instant, and the accelerometers): time its
        // estimate.
        let arrived = Instant::now();
        let mut rates = [0.0; 3];
        let mut heading = 0.0;
        for (axis, ((filter, frame_loop, _), stream)) in
            filters.iter_mut().zip(&streams).enumerate()
        {
            let (estimate, h) = frame_loop.step(filter.as_mut(), &stream.frame(k));
            rates[axis] = estimate.rate_dps;
            heading = h;
        }
        let time_s = streams[0].time_s()[k];
        let q = attitude
            .as_mut()
            .map(|a| a.push(time_s, rates, force.mean_mps2[k]).q);
        latencies.push(arrived.elapsed());
        last = (heading, q.unwrap_or(last.1));
    }
    latencies.sort_unstable();
    let at = |p: f64| latencies[((latencies.len() - 1) as f64 * p) as usize];
    let micros = |d: Duration| d.as_secs_f64() * 1e6;
    println!(
        "online loop, n = {n}, axes {axes}, filter `{}`: {} frames after a {CALIBRATION_S} s calibration",
        filters[0].0.name(),
        latencies.len()
    );
    println!(
        "latency per frame (arrival to estimate{}): median {:.2} us, p99 {:.2} us, max {:.2} us",
        if three {
            ", three filters and the 6d attitude"
        } else {
            ""
        },
        micros(at(0.5)),
        micros(at(0.99)),
        micros(at(1.0))
    );
    if three {
        let [roll, pitch, yaw] = rpy_deg(last.1);
        // Against the truth from the calibration's end (the robot is still and level there,
        // so the 6D filter's heading 0 is the truth's).
        let truth = rotation_between(truth[first], *truth.last().unwrap_or(&truth[0]));
        let error = AttitudeError::of(truth, last.1).to_array();
        println!(
            "final roll/pitch/yaw {roll:.3} / {pitch:.3} / {yaw:.3} deg; error against the truth: roll {:.3}, pitch {:.3}, yaw {:.3} deg",
            error[0], error[1], error[2]
        );
    } else {
        println!("final heading {:.3} deg", last.0);
    }
    Ok(())
}
