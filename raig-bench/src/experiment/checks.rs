//! The checks an experiment file passes before any work starts, one stage each: the
//! protocol and labels, what claims refer to, the data and its fit, the memory budget, the
//! `[[learn]]` and `[[tune]]` outputs, and each filter's config. Every message names the key.

use std::collections::BTreeSet;
use std::path::Path;

use raig_core::config::FilterConfig;
use raig_sim::SimConfig;

use super::error::{ExperimentError, invalid};
use super::schema::{Claim, DataSource, ExperimentFile};
use crate::protocol::SegmentChoice;
use crate::tune::TuneSpec;

/// Rewrite `path` of every `type = "learned"` table: names of `[[learn]]` outputs go to the
/// output folder, other paths are relative to the experiment file and must exist.
fn resolve_learned_paths(
    value: &mut toml::Value,
    key: &str,
    learned: &BTreeSet<String>,
    base_dir: &Path,
    out_dir: &Path,
) -> Result<(), String> {
    if let toml::Value::Table(table) = value {
        if table.get("type").and_then(|t| t.as_str()) == Some("learned")
            && let Some(toml::Value::String(p)) = table.get("path").cloned()
        {
            let resolved = if learned.contains(&p) {
                out_dir.join(&p)
            } else {
                let candidate = base_dir.join(&p);
                if !candidate.is_file() {
                    return Err(format!(
                        "{key}.path: no such file {} (nor a [[learn]] output of that name)",
                        candidate.display()
                    ));
                }
                candidate
            };
            table.insert(
                "path".into(),
                toml::Value::String(resolved.display().to_string()),
            );
        }
        for (name, inner) in table.iter_mut() {
            resolve_learned_paths(inner, &format!("{key}.{name}"), learned, base_dir, out_dir)?;
        }
    }
    Ok(())
}

/// The protocol's numbers and the filters' labels: a name, runs, gyro counts, durations, at
/// least one filter, no label twice. Returns the labels.
pub(super) fn check_protocol(
    file: &ExperimentFile,
    path: &Path,
) -> Result<BTreeSet<String>, ExperimentError> {
    let p = &file.protocol;
    if file.name.trim().is_empty() {
        return Err(invalid(path, "name: expected a non-empty name"));
    }
    if p.runs == 0 {
        return Err(invalid(path, "protocol.runs: expected at least 1 run"));
    }
    if p.n.is_empty() || p.n.contains(&0) {
        return Err(invalid(
            path,
            format!("protocol.n: expected gyro counts >= 1, found {:?}", p.n),
        ));
    }
    if p.period.as_secs().is_nan() || p.period.as_secs() <= 0.0 {
        return Err(invalid(
            path,
            "protocol.period: expected a positive duration",
        ));
    }
    if p.calibration.as_secs().is_nan() || p.calibration.as_secs() <= 0.0 {
        return Err(invalid(
            path,
            "protocol.calibration: expected a positive duration",
        ));
    }
    if file.filters.is_empty() {
        return Err(invalid(
            path,
            "filters: expected at least one [[filters]] entry",
        ));
    }
    let mut labels = BTreeSet::new();
    for f in &file.filters {
        if !labels.insert(f.label.clone()) {
            return Err(invalid(
                path,
                format!("filters: the label `{}` is used twice", f.label),
            ));
        }
    }
    Ok(labels)
}

/// Every filter a baseline or claim names is one of `labels`, and a flattening claim's gyro
/// counts are in `protocol.n`.
pub(super) fn check_references(
    file: &ExperimentFile,
    labels: &BTreeSet<String>,
    path: &Path,
) -> Result<(), ExperimentError> {
    let known = |label: &str, key: &str| -> Result<(), ExperimentError> {
        if labels.contains(label) {
            Ok(())
        } else {
            Err(invalid(
                path,
                format!(
                    "{key}: no filter labelled `{label}`; the labels are {}",
                    labels.iter().cloned().collect::<Vec<_>>().join(", ")
                ),
            ))
        }
    };
    if let Some(b) = &file.baseline {
        known(b, "baseline")?;
    }
    for (i, claim) in file.claims.iter().enumerate() {
        let key = format!("claims[{i}]");
        match claim {
            Claim::Reduction {
                filter, against, ..
            }
            | Claim::Within {
                filter, against, ..
            } => {
                known(filter, &format!("{key}.filter"))?;
                known(against, &format!("{key}.against"))?;
            }
            Claim::Flattening {
                filter,
                from_n,
                to_n,
                ..
            } => {
                known(filter, &format!("{key}.filter"))?;
                for (k, n) in [("from_n", from_n), ("to_n", to_n)] {
                    if !file.protocol.n.contains(n) {
                        return Err(invalid(
                            path,
                            format!("{key}.{k}: n = {n} is not in protocol.n"),
                        ));
                    }
                }
            }
        }
    }
    Ok(())
}

/// The simulated data (presets, config files, recording paths), when the data is simulated,
/// with the protocol fitting in it: enough seconds for the runs, enough gyros for every n.
pub(super) fn check_data(
    file: &ExperimentFile,
    base_dir: &Path,
    path: &Path,
) -> Result<Option<SimConfig>, ExperimentError> {
    let p = &file.protocol;
    let sim = file
        .data
        .sim_config(base_dir)
        .map_err(|m| invalid(path, m))?;
    if let Some(sim) = &sim {
        let needed = match p.segments {
            SegmentChoice::Random => p.calibration.as_secs() + p.period.as_secs(),
            SegmentChoice::Sequential => {
                (p.calibration.as_secs() + p.period.as_secs()) * p.runs as f64
            }
        };
        if needed > sim.duration.as_secs() {
            return Err(invalid(
                path,
                format!(
                    "protocol: runs need {needed} s of data (calibration + period{}), data.duration is {} s",
                    if p.segments == SegmentChoice::Sequential {
                        ", times runs for sequential segments"
                    } else {
                        ""
                    },
                    sim.duration.as_secs()
                ),
            ));
        }
        if let Some(n) = p.n.iter().find(|n| **n > sim.n_gyros) {
            return Err(invalid(
                path,
                format!(
                    "protocol.n: n = {n} gyros asked for, the data has {}",
                    sim.n_gyros
                ),
            ));
        }
    }
    Ok(sim)
}

/// Caps before work: the data held in memory, the learning data, and the cases.
pub(super) fn check_budget(
    file: &ExperimentFile,
    sim: Option<&SimConfig>,
    base_dir: &Path,
    allow_large: bool,
    path: &Path,
) -> Result<(), ExperimentError> {
    let p = &file.protocol;
    let cases = p.n.len() as f64 * p.runs as f64 * file.filters.len() as f64;
    let mut estimate = cases * 512.0;
    let mut what = format!(
        "{} runs x {} gyro counts x {} filters",
        p.runs,
        p.n.len(),
        file.filters.len()
    );
    // A body simulation holds every IMU's three axes and accelerometers, not the one gyro per
    // IMU its checks of gyro counts see.
    let held = |data: &DataSource, sim: SimConfig| match data.body_config() {
        Some(Ok(body)) => (body.sized(), body.size_description()),
        _ => {
            let description = sim.size_description();
            (sim, description)
        }
    };
    if let Some(sim) = sim {
        let (sized, description) = held(&file.data, sim.clone());
        estimate += sized.memory_estimate_bytes();
        what.push_str(&format!(" on {description}"));
    }
    for data in file
        .learn
        .iter()
        .map(|l| &l.data)
        .chain(file.tune.iter().map(|t| &t.data))
    {
        if let Ok(Some(sim)) = data.sim_config(base_dir) {
            estimate += held(data, sim).0.memory_estimate_bytes();
        }
    }
    raig_core::budget::check(
        what,
        estimate,
        raig_core::budget::Resource::Memory,
        allow_large || p.allow_large,
        "reduce protocol.runs or data.duration, or set protocol.allow_large = true (raig experiment --allow-large)",
    )
    .map_err(|e| invalid(path, format!("protocol: {e}")))?;
    Ok(())
}

/// The `[[learn]]` outputs: unique plain file names, each with valid data. Returns them.
pub(super) fn check_learn(
    file: &ExperimentFile,
    base_dir: &Path,
    path: &Path,
) -> Result<BTreeSet<String>, ExperimentError> {
    let mut learned = BTreeSet::new();
    for (i, l) in file.learn.iter().enumerate() {
        if l.output.contains('/') || l.output.is_empty() || !learned.insert(l.output.clone()) {
            return Err(invalid(
                path,
                format!(
                    "learn[{i}].output: expected a unique plain file name, found `{}`",
                    l.output
                ),
            ));
        }
        l.data
            .sim_config(base_dir)
            .map_err(|m| invalid(path, format!("learn[{i}].{m}")))?;
    }
    Ok(learned)
}

/// The `[[tune]]` specs, parsed and validated, with unique `.toml` outputs that no
/// `[[learn]]` output shares.
pub(super) fn tune_specs(
    file: &ExperimentFile,
    learned: &BTreeSet<String>,
    base_dir: &Path,
    path: &Path,
) -> Result<Vec<TuneSpec>, ExperimentError> {
    let mut tune_specs = Vec::new();
    for (i, t) in file.tune.iter().enumerate() {
        let key = format!("tune[{i}]");
        if t.output.contains('/')
            || !t.output.ends_with(".toml")
            || t.output == ".toml"
            || learned.contains(&t.output)
            || file.tune[..i].iter().any(|o| o.output == t.output)
        {
            return Err(invalid(
                path,
                format!(
                    "{key}.output: expected a unique plain file name ending in .toml, found `{}`",
                    t.output
                ),
            ));
        }
        t.data
            .sim_config(base_dir)
            .map_err(|m| invalid(path, format!("{key}.{m}")))?;
        let spec: TuneSpec = toml::Value::Table(t.spec.clone())
            .try_into()
            .map_err(|e: toml::de::Error| invalid(path, format!("{key}.spec: {}", e.message())))?;
        spec.validate(&format!("{key}.spec"))
            .map_err(|e| invalid(path, e.to_string()))?;
        tune_specs.push(spec);
    }
    Ok(tune_specs)
}

/// The filters of an experiment: each `[[filters]]` entry's label and config, and the
/// `[[tune]]` that tunes it.
pub(super) type ResolvedFilters = (Vec<(String, Box<dyn FilterConfig>)>, Vec<Option<usize>>);

/// Each `[[filters]]` entry's config (its own, with learned paths resolved, or its tuner's
/// base config) and the `[[tune]]` that tunes it.
pub(super) fn resolve_filters(
    file: &ExperimentFile,
    (learned, tune_specs): (&BTreeSet<String>, &[TuneSpec]),
    base_dir: &Path,
    out_dir: &Path,
    path: &Path,
) -> Result<ResolvedFilters, ExperimentError> {
    let mut filters = Vec::new();
    let mut tuned_by = Vec::new();
    for (i, entry) in file.filters.iter().enumerate() {
        let key = format!("filters[{i}] (`{}`)", entry.label);
        let (config, tune) = match (&entry.config, &entry.tuned) {
            (Some(value), None) => {
                let key = format!("{key}.config");
                let mut value = value.clone();
                resolve_learned_paths(&mut value, &key, learned, base_dir, out_dir)
                    .map_err(|m| invalid(path, m))?;
                let config: Box<dyn FilterConfig> =
                    value.try_into().map_err(|e: toml::de::Error| {
                        invalid(path, format!("{key}: {}", e.message()))
                    })?;
                config
                    .validate()
                    .map_err(|e| invalid(path, format!("{key}: {e}")))?;
                (config, None)
            }
            (None, Some(name)) => {
                let t = file
                    .tune
                    .iter()
                    .position(|t| &t.output == name)
                    .ok_or_else(|| {
                        invalid(
                            path,
                            format!(
                                "{key}.tuned: no [[tune]] has output `{name}`; the outputs are {}",
                                file.tune
                                    .iter()
                                    .map(|t| format!("`{}`", t.output))
                                    .collect::<Vec<_>>()
                                    .join(", ")
                            ),
                        )
                    })?;
                let config = tune_specs[t]
                    .base_config(&format!("tune[{t}].spec"))
                    .map_err(|e| invalid(path, format!("tune[{t}].spec: {e}")))?;
                (config, Some(t))
            }
            _ => {
                return Err(invalid(
                    path,
                    format!(
                        "{key}: expected exactly one of `config` (a filter config) and `tuned` (a [[tune]] output)"
                    ),
                ));
            }
        };
        filters.push((entry.label.clone(), config));
        tuned_by.push(tune);
    }
    Ok((filters, tuned_by))
}
