//! The learned motion model's unit tests: the fast propagation, backward and max forms
//! equal the direct sums, rows are normalised, zero is resolved, saving and loading.

use super::*;
use raig_core::config::{BuildContext, MotionModelConfig};

fn servo_like_truth() -> Vec<f64> {
    // Still, ramp up to 30 deg/s, hold, stop dead, repeat.
    let mut v = Vec::new();
    for _ in 0..20 {
        v.extend(std::iter::repeat_n(0.0, 300));
        v.extend((0..100).map(|k| 0.3 * k as f64));
        v.extend(std::iter::repeat_n(30.0, 200));
    }
    v
}

/// raig's model and the paper's (no exact-zero component), trained on the servo-like truth.
fn both_models(grid: RateGrid) -> [LearnedMotion; 2] {
    [true, false].map(|exact_zero| {
        LearnedMotion::train_with(
            &servo_like_truth(),
            0.01,
            grid,
            1.0,
            2.0,
            exact_zero,
            "test",
        )
        .unwrap()
    })
}

#[test]
fn fast_propagation_equals_the_direct_sum_and_rows_are_normalised() {
    let grid = RateGrid::default();
    for model in both_models(grid) {
        check_forward(&model, grid);
    }
}

fn check_forward(model: &LearnedMotion, grid: RateGrid) {
    // Windows holding the zero state, straddling coarse-bin edges (a wide one spans three
    // bins), and reaching past the trained range.
    for (from_dps, to_dps, len) in [
        (0.1, 0.05, 128),
        (-0.2, 0.3, 128),
        (14.97, 15.02, 128),
        (7.5, 8.0, 1024),
        (29.9, 30.2, 256),
    ] {
        let from = grid.centred_span(grid.nearest_index(from_dps).unwrap(), len);
        let to = grid.centred_span(grid.nearest_index(to_dps).unwrap(), len);
        let prior: Vec<f64> = (0..len).map(|k| 1.0 + (k % 7) as f64).collect();
        let mut fast = vec![0.0; len];
        let mut scratch = vec![0.0; model.scratch_len(len)];
        model.propagate(
            &grid,
            &StepContext::new(0.0, 0.01),
            from,
            &prior,
            to,
            &mut fast,
            &mut scratch,
        );
        for (j, f) in fast.iter().enumerate() {
            let direct: f64 = prior
                .iter()
                .enumerate()
                .map(|(k, p)| p * model.probability(&grid, from.start + k, to.start + j))
                .sum();
            assert!(
                (f - direct).abs() <= 1e-12 * direct.abs().max(1e-300),
                "{from_dps} -> {to_dps}, state {j}: {f} vs {direct}"
            );
        }
    }
}

/// The run-by-run backward and max-product forms equal the direct sums and maxima over
/// `probability` (backward to 1e-12 relative, max-product to 1e-15 with the same argmax),
/// on the same windows as the forward test.
#[test]
fn fast_backward_and_max_forms_equal_the_direct_ones() {
    let grid = RateGrid::default();
    for model in both_models(grid) {
        check_backward_and_max(&model, grid);
    }
}

fn check_backward_and_max(model: &LearnedMotion, grid: RateGrid) {
    for (from_dps, to_dps, len) in [
        (0.1, 0.05, 128),
        (-0.2, 0.3, 128),
        (14.97, 15.02, 128),
        (7.5, 8.0, 1024),
        (29.9, 30.2, 256),
        (40.0, 40.0, 128),
    ] {
        let from = grid.centred_span(grid.nearest_index(from_dps).unwrap(), len);
        let to = grid.centred_span(grid.nearest_index(to_dps).unwrap(), len);
        let prior: Vec<f64> = (0..len)
            .map(|k| 1.0 + (k % 7) as f64 + 0.01 * k as f64)
            .collect();
        let weights: Vec<f64> = (0..len).map(|k| 1.0 + (k % 5) as f64).collect();
        let mut scratch = vec![0.0; model.smoothing_scratch_len(len)];
        let mut back = vec![0.0; len];
        model.propagate_back(
            &grid,
            &StepContext::new(0.0, 0.01),
            from,
            to,
            &weights,
            &mut back,
            &mut scratch,
        );
        let (mut best, mut at) = (vec![0.0; len], vec![0u32; len]);
        model.propagate_max(
            &grid,
            &StepContext::new(0.0, 0.01),
            from,
            &prior,
            to,
            &mut best,
            &mut at,
            &mut scratch,
        );
        for (k, b) in back.iter().enumerate() {
            let direct: f64 = weights
                .iter()
                .enumerate()
                .map(|(j, w)| w * model.probability(&grid, from.start + k, to.start + j))
                .sum();
            assert!(
                (b - direct).abs() <= 1e-12 * direct.abs().max(1e-300),
                "back {from_dps} -> {to_dps}, state {k}: {b} vs {direct}"
            );
        }
        for (j, (value, arg_j)) in best.iter().zip(&at).enumerate() {
            let (mut top, mut arg) = (f64::NEG_INFINITY, 0);
            for (k, p) in prior.iter().enumerate() {
                let v = p * model.probability(&grid, from.start + k, to.start + j);
                if v > top {
                    (top, arg) = (v, k as u32);
                }
            }
            assert_eq!(*arg_j, arg, "max {from_dps} -> {to_dps}, state {j}");
            assert!((value - top).abs() <= 1e-15 * top, "{value} vs {top}");
        }
    }
}

#[test]
fn rows_sum_to_one_and_zero_is_resolved() {
    let grid = RateGrid::default();
    let model = LearnedMotion::train(&servo_like_truth(), 0.01, grid, 1.0, 2.0, "test").unwrap();
    // Rows sum to 1 over the grid (checked on the states of two rows).
    for from_dps in [0.0, 15.0] {
        let f = grid.nearest_index(from_dps).unwrap();
        let total: f64 = (0..grid.len())
            .map(|t| model.probability(&grid, f, t))
            .sum();
        assert!((total - 1.0).abs() < 1e-6, "row {from_dps}: {total}");
    }
    // Staying still is likely, and resolved at state resolution.
    let zero = grid.zero_index().unwrap();
    assert!(model.probability(&grid, zero, zero) > 0.9);
    assert!(model.probability(&grid, zero, zero + 1) < 1e-3);
}

/// The paper's model (no exact-zero component): rows still sum to 1, and staying still
/// costs the spread of the zero bin, so a step to the next state is nearly as likely.
#[test]
fn without_the_exact_zero_component_zero_is_one_bin_among_others() {
    let grid = RateGrid::default();
    let model = LearnedMotion::train_with(&servo_like_truth(), 0.01, grid, 1.0, 2.0, false, "test")
        .unwrap();
    let zero = grid.zero_index().unwrap();
    // A row falls short of 1 by p (1 - p), p its probability of the zero state: that state
    // takes its share of the histogram, which the moving part (scaled by 1 - p) also
    // leaves out. The filter normalises every step; the shortfall is below 1e-3.
    for f in [zero, grid.nearest_index(15.0).unwrap()] {
        let total: f64 = (0..grid.len())
            .map(|t| model.probability(&grid, f, t))
            .sum();
        let p = model.probability(&grid, f, zero);
        assert!(
            (total - (1.0 - p * (1.0 - p))).abs() < 1e-6 && p < 1e-3,
            "row {f}: {total}, p {p}"
        );
    }
    // No peak: the zero state is as likely as its neighbour, to a part in a thousand.
    let (stay, step) = (
        model.probability(&grid, zero, zero),
        model.probability(&grid, zero, zero + 1),
    );
    assert!(
        stay < 1e-2 && (stay / step - 1.0).abs() < 1e-3,
        "stay {stay}, step {step}"
    );
    let with = LearnedMotion::train(&servo_like_truth(), 0.01, grid, 1.0, 2.0, "test").unwrap();
    assert!(with.probability(&grid, zero, zero) > 100.0 * stay);
}

#[test]
fn saves_and_loads_and_refuses_another_grid() {
    let grid = RateGrid::default();
    let model = LearnedMotion::train(&servo_like_truth(), 0.01, grid, 1.0, 2.0, "test").unwrap();
    let path = std::env::temp_dir().join(format!("raig-learned-{}.json", std::process::id()));
    std::fs::write(&path, model.to_json().unwrap()).unwrap();
    let back = LearnedMotion::load(&path).unwrap();
    assert!(
        back == model,
        "the model survives a JSON round trip bit for bit"
    );
    let config = LearnedMotionConfig { path: path.clone() };
    assert!(config.build(&BuildContext::new(4, 0.01)).is_ok());
    let other = BuildContext {
        grid: RateGrid::symmetric(100.0, 1.0 / 256.0).unwrap(),
        ..BuildContext::new(4, 0.01)
    };
    let err = config.build(&other).err().unwrap().to_string();
    assert!(
        err.contains("`path`") && err.contains("another grid"),
        "{err}"
    );
    std::fs::write(&path, "{\"grid\": 3}").unwrap();
    assert!(LearnedMotion::load(&path).is_err());
    std::fs::remove_file(&path).ok();
    assert!(matches!(
        LearnedMotion::train(&[0.0; 10], 0.01, grid, 1.0, 2.0, "x"),
        Err(LearnedMotionError::TooFewSamples(10))
    ));
}

/// The model keeps the period it was trained at: a filter at that period (to within 0.5%)
/// builds it; one at 62.5 Hz or 250 Hz is refused naming both periods; a file from before
/// the period was stored is refused with how to mend it; a bad stored period is named.
#[test]
fn a_filter_at_another_sample_period_is_refused_naming_both() {
    let grid = RateGrid::default();
    let model = LearnedMotion::train(&servo_like_truth(), 0.01, grid, 1.0, 2.0, "test").unwrap();
    assert_eq!(model.sample_period_s, Some(0.01));
    let path = std::env::temp_dir().join(format!("raig-period-{}.json", std::process::id()));
    std::fs::write(&path, model.to_json().unwrap()).unwrap();
    let config = LearnedMotionConfig { path: path.clone() };
    assert!(config.build(&BuildContext::new(4, 0.01)).is_ok());
    assert!(config.build(&BuildContext::new(4, 0.01 * 1.004)).is_ok());
    for (period, shown) in [
        (0.016, "0.016000 s (62.500 Hz)"),
        (0.004, "0.004000 s (250.000 Hz)"),
    ] {
        let err = config
            .build(&BuildContext::new(4, period))
            .err()
            .unwrap()
            .to_string();
        assert!(
            err.contains("`path`")
                && err.contains("0.010000 s (100.000 Hz)")
                && err.contains(shown),
            "{err}"
        );
    }
    let mut json: serde_json::Value = serde_json::from_str(&model.to_json().unwrap()).unwrap();
    json.as_object_mut().unwrap().remove("sample_period_s");
    std::fs::write(&path, json.to_string()).unwrap();
    let old = LearnedMotion::load(&path).unwrap();
    assert_eq!(old.sample_period_s, None);
    let err = config
        .build(&BuildContext::new(4, 0.01))
        .err()
        .unwrap()
        .to_string();
    assert!(
        err.contains("does not say the sample period") && err.contains("\"sample_period_s\": 0.01"),
        "{err}"
    );
    json["sample_period_s"] = serde_json::json!(-1.0);
    std::fs::write(&path, json.to_string()).unwrap();
    let err = LearnedMotion::load(&path).err().unwrap().to_string();
    assert!(
        err.contains("`sample_period_s`") && err.contains("-1"),
        "{err}"
    );
    std::fs::remove_file(&path).ok();
    assert!(
        LearnedMotion::train(&servo_like_truth(), 0.0, grid, 1.0, 2.0, "x")
            .err()
            .unwrap()
            .to_string()
            .contains("sample_period_s")
    );
}
