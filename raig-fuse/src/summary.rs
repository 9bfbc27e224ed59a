//! What a run tells its user besides the estimate: which Kalman algorithm ran, and one line per
//! gyro the fault monitor left out.

/// Which algorithm a time-varying Kalman filter ran (from its diagnostics `structured` and
/// `dense_from_step`), or `None` for other filters.
pub fn kalman_algorithm_line(diagnostics: &raig_core::FilterDiagnostics) -> Option<String> {
    let structured = *diagnostics.get("structured")? == 1.0;
    Some(match (structured, diagnostics.get("dense_from_step")) {
        (true, None) => "the structured O(n) algorithm ran throughout".to_string(),
        (true, Some(k)) => format!(
            "the structured O(n) algorithm ran until step {k}, then the dense Joseph form (the fault monitor left a gyro out)"
        ),
        (false, _) => "the dense Joseph form ran: the model has no structured form (for identical gyros set noise_level = \"pooled\" or sigma_dps, with one correlation for noise and drift)".to_string(),
    })
}

/// One line per gyro the fault monitor left out at some point (from a filter's diagnostics,
/// see [`raig_filters::FaultMonitor::add_diagnostics`]), naming it by `gyro_names`: the
/// fraction of frames excluded and saturated and the first and last fault times; then the
/// range of the gyros' estimated gains (when a gyro was out) and the frame counts.
pub fn fault_summary(
    diagnostics: &raig_core::FilterDiagnostics,
    gyro_names: &[String],
) -> Vec<String> {
    let mut lines = Vec::new();
    for (i, name) in gyro_names.iter().enumerate() {
        let get = |what: &str| diagnostics.get(&format!("faults.gyro{i}.{what}")).copied();
        let excluded = get("excluded_fraction");
        let saturated = get("saturated_fraction");
        if excluded.is_none() && saturated.is_none() {
            continue;
        }
        // Each gyro by its name (a column's, or an IMU's in an array's body axis); what was
        // not counted (no exclusion with fault handling off) is not printed.
        let mut parts = Vec::new();
        if let Some(e) = excluded {
            parts.push(format!("excluded {:.2}% of frames", 100.0 * e));
        }
        if let Some(s) = saturated {
            parts.push(format!("saturated {:.2}% of frames", 100.0 * s));
        }
        let mut line = format!("{name}: {}", parts.join(", "));
        if let Some(start) = get("first_start_s") {
            line.push_str(&format!(", first fault at {start:.2} s"));
            match get("last_end_s") {
                Some(end) => line.push_str(&format!(", last readmitted at {end:.2} s")),
                None => line.push_str(", still excluded at the end"),
            }
        }
        lines.push(line);
    }
    if !lines.is_empty()
        && let (Some(lo), Some(hi)) = (
            diagnostics.get("faults.gain_min"),
            diagnostics.get("faults.gain_max"),
        )
    {
        lines.push(format!(
            "gyro gains relative to the others' median, from the moving frames: {lo:.4} to {hi:.4}"
        ));
    }
    if let Some(n) = diagnostics.get("faults.frames_all_rejected")
        && *n > 0.0
    {
        lines.push(format!(
            "{n} frames where the residual test rejected every gyro (motion beyond the scale-factor and time-skew tolerances): all unsaturated gyros were used"
        ));
    }
    if let Some(n) = diagnostics.get("off_grid_steps")
        && *n > 0.0
    {
        lines.push(format!(
            "{n} frames beyond the rate grid: the estimate there follows the prefilter, no bias was learnt"
        ));
    }
    if let Some(n) = diagnostics.get("window_edge_steps")
        && *n > 0.0
    {
        lines.push(format!(
            "{n} frames with the posterior's peak on the window's edge: the estimate there follows the prefilter, no bias was learnt"
        ));
    }
    lines
}
