//! The simulator's configuration and file formats: bad configs name the key, presets round-trip
//! through TOML, and `.npy` recordings round-trip bit for bit with their sidecar.

use raig_core::config::{from_toml_str, to_toml_string};
use raig_core::{Seconds, Validate};
use raig_io::{ColumnSelection, read_recording, write_recording};
use raig_sim::{SimConfig, simulate};

fn preset_toml() -> String {
    to_toml_string(&SimConfig::preset("paper-servo").unwrap()).unwrap()
}

fn error_of(edit: impl Fn(String) -> String) -> String {
    from_toml_str::<SimConfig>(&edit(preset_toml()), "sim.toml")
        .unwrap_err()
        .to_string()
}

#[test]
fn presets_round_trip_through_toml() {
    for name in ["paper-static", "paper-servo"] {
        let config = SimConfig::preset(name).unwrap();
        config.validate().unwrap();
        let text = to_toml_string(&config).unwrap();
        let back: SimConfig = from_toml_str(&text, "<test>").unwrap();
        assert_eq!(back, config);
    }
    let err = SimConfig::preset("paper-moon").unwrap_err().to_string();
    assert!(
        err.contains("`preset`") && err.contains("paper-static"),
        "{err}"
    );
}

#[test]
fn negative_noise_names_the_key() {
    let err = error_of(|t| t.replace("arw_deg_per_sqrt_h = 0.23", "arw_deg_per_sqrt_h = -0.23"));
    assert!(err.contains("`sensor.arw_deg_per_sqrt_h`"), "{err}");
    let err = error_of(|t| t.replace("jump_sd_dps = 0.03", "jump_sd_dps = -1.0"));
    assert!(err.contains("`outliers.jump_sd_dps`"), "{err}");
}

#[test]
fn zero_rates_name_the_key() {
    let err = error_of(|t| t.replace("log_rate_hz = 100.0", "log_rate_hz = 0.0"));
    assert!(err.contains("`log_rate_hz`"), "{err}");
    let err = error_of(|t| t.replace("log_rate_hz = 100.0", "log_rate_hz = 300.0"));
    assert!(
        err.contains("`log_rate_hz`") && err.contains("whole number"),
        "{err}"
    );
    let err = error_of(|t| t.replace("max_speed_dps = 90.0", "max_speed_dps = 0.0"));
    assert!(err.contains("`motion.max_speed_dps`"), "{err}");
}

#[test]
fn a_duration_that_is_not_a_duration() {
    let err = error_of(|t| t.replace("duration = \"2h\"", "duration = \"soon\""));
    assert!(
        err.starts_with("sim.toml")
            && err.contains("duration")
            && err.contains("expected a duration"),
        "{err}"
    );
    let err = error_of(|t| t.replace("duration = \"2h\"", "duration = 7200"));
    assert!(err.contains("duration"), "{err}");
}

#[test]
fn unknown_keys_are_named() {
    let err = error_of(|t| t.replace("[sensor]\n", "[sensor]\nnoise_colour = \"pink\"\n"));
    assert!(err.contains("noise_colour"), "{err}");
    let err = error_of(|t| t.replace("type = \"servo\"", "type = \"carousel\""));
    assert!(err.contains("carousel"), "{err}");
}

#[test]
fn npy_round_trips_bit_for_bit_with_its_sidecar() {
    let mut config = SimConfig::preset("paper-servo").unwrap();
    config.duration = Seconds(5.0);
    config.n_gyros = 3;
    let rec = simulate(config).unwrap();
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
    let path = dir.join("round-trip.npy");
    write_recording(&path, &rec).unwrap();
    let sidecar = std::fs::read_to_string(dir.join("round-trip.npy.json")).unwrap();
    assert!(
        sidecar.contains("\"t_s\"")
            && sidecar.contains("\"truth_heading_deg\"")
            && sidecar.contains("deg/s"),
        "{sidecar}"
    );
    let columns = ColumnSelection {
        truth_rate: Some("truth_rate_dps".into()),
        truth_heading: Some("truth_heading_deg".into()),
        ..ColumnSelection::default()
    };
    let (back, _) = read_recording(&path, &columns).unwrap();
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(back.gyro_names(), rec.gyro_names());
    assert_eq!(bits(back.rates_dps()), bits(rec.rates_dps()));
    assert_eq!(bits(back.time_s()), bits(rec.time_s()));
    assert_eq!(
        bits(back.truth_heading_deg().unwrap()),
        bits(rec.truth_heading_deg().unwrap())
    );
    // The file is a plain 2-D float64 array: magic, version 1.0, then the header dict.
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(&bytes[..6], b"\x93NUMPY");
    let header = String::from_utf8_lossy(&bytes[10..128]);
    assert!(
        header.contains("'descr': '<f8'") && header.contains("'shape': (500, 6"),
        "{header}"
    );
}

fn servo_with(edit: impl Fn(&mut raig_sim::ServoConfig)) -> SimConfig {
    let mut config = SimConfig::preset("paper-servo").unwrap().with_overrides(
        Some(Seconds(120.0)),
        Some(4),
        Some(1),
    );
    if let raig_sim::MotionConfig::Servo(servo) = &mut config.motion {
        edit(servo);
    }
    config
}

/// The logged truth is the servo's position feedback: read at `feedback_rate_hz` and held,
/// at `heading_resolution_deg`; the gyros see the same motion whatever the feedback.
#[test]
fn the_truth_heading_is_the_servos_feedback_at_its_rate_and_resolution() {
    let exact = simulate(servo_with(|s| s.heading_resolution_deg = 0.0)).unwrap();
    let fed = simulate(servo_with(|s| {
        s.feedback_rate_hz = 10.0;
        s.heading_resolution_deg = 0.088;
    }))
    .unwrap();
    let (e, f) = (
        exact.truth_heading_deg().unwrap(),
        fed.truth_heading_deg().unwrap(),
    );
    assert_eq!(exact.rates_dps(), fed.rates_dps());
    // The exact truth replayed for diagnosis is the heading of the feedback-free run.
    assert_eq!(
        raig_sim::exact_heading_deg(&servo_with(|s| {
            s.heading_resolution_deg = 0.0;
            s.feedback_rate_hz = 10.0;
        }))
        .as_deref(),
        Some(exact.truth_heading_deg().unwrap())
    );
    assert!(raig_sim::exact_heading_deg(&servo_with(|s| s.heading_resolution_deg = 0.0)).is_none());
    // The preset logs the 12-bit Dynamixel's position, so it has an exact truth beside.
    assert!(raig_sim::exact_heading_deg(&servo_with(|_| {})).is_some());
    let mut moving = 0;
    for k in 0..e.len() {
        // Frame k is at k / 100 s; the latest reading is the one at floor(k / 10) / 10 s.
        let read = e[k / 10 * 10];
        let quantized = (read / 0.088).round() * 0.088;
        assert!(
            (f[k] - quantized).abs() < 1e-9,
            "frame {k}: {} against {quantized}",
            f[k]
        );
        moving += usize::from((e[k] - f[k]).abs() > 0.044);
    }
    assert!(
        moving > 100,
        "the held feedback lags the motion ({moving} frames)"
    );
}

#[test]
fn servo_settling_and_jitter_keys_are_validated() {
    for (key, edit) in [
        (
            "settle_damping_ratio",
            Box::new(|s: &mut raig_sim::ServoConfig| s.settle_damping_ratio = 1.0)
                as Box<dyn Fn(&mut raig_sim::ServoConfig)>,
        ),
        ("settle_freq_hz", Box::new(|s| s.settle_freq_hz = 0.0)),
        ("hold_jitter_deg", Box::new(|s| s.hold_jitter_deg = -0.1)),
        ("hold_jitter_hz", Box::new(|s| s.hold_jitter_hz = f64::NAN)),
        ("feedback_rate_hz", Box::new(|s| s.feedback_rate_hz = -1.0)),
    ] {
        let err = servo_with(edit).validate().unwrap_err().to_string();
        assert!(err.contains(key), "{key}: {err}");
    }
}
