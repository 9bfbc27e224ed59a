//! Serializable configs: plain, non-generic data (serde; typetag where users may add their own
//! kinds) with `validate()` and a `build()` into the runtime objects (the Config/init split).
//! Loading always validates, so a config that loads is a config that builds.

use std::fmt::Debug;

use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::error::ConfigError;
use crate::filter::RateFilter;
use crate::grid::RateGrid;
use crate::models::{BiasModel, MotionModel, NoiseModel, RateObservation, StateWindow};

/// What a config needs to know to build its runtime object.
#[derive(Clone, Debug, PartialEq)]
pub struct BuildContext {
    /// Number of gyros the filter will see.
    pub n_gyros: usize,
    /// Nominal time between frames, s.
    pub sample_period_s: f64,
    /// The rate grid of the HMM (ignored by filters without one).
    pub grid: RateGrid,
    /// The sensors' full scale, deg/s: a reading at it is saturated (`None`: not known, no
    /// saturation test).
    pub full_scale_dps: Option<f64>,
    /// The largest rate the filter must represent, deg/s (the full scale, or the data's
    /// largest reading); an HMM without an explicit grid covers it.
    pub rate_range_dps: Option<f64>,
    /// The recording's declared inputs, in the order every step's
    /// [`crate::StepContext::inputs`] holds them (empty: none). A model that reads an input
    /// finds its index here when it is built ([`BuildContext::input_index`]).
    pub input_names: Vec<String>,
}

impl BuildContext {
    /// A context on the default grid, with no known full scale.
    pub fn new(n_gyros: usize, sample_period_s: f64) -> Self {
        Self {
            n_gyros,
            sample_period_s,
            grid: RateGrid::default(),
            full_scale_dps: None,
            rate_range_dps: None,
            input_names: Vec::new(),
        }
    }

    /// The same context for a recording that declares these inputs.
    pub fn with_inputs(mut self, input_names: Vec<String>) -> Self {
        self.input_names = input_names;
        self
    }

    /// The index in every step's inputs of the input called `name`, which the config's key
    /// `key` asks for; an error naming the key, the input and the inputs there are when the
    /// recording has no such input.
    pub fn input_index(&self, key: &str, name: &str) -> Result<usize, ConfigError> {
        self.input_names
            .iter()
            .position(|n| n == name)
            .ok_or_else(|| {
                let present = if self.input_names.is_empty() {
                    "the recording declares no inputs (declare columns with --inputs, or \
                     `[inputs]` in the array file)"
                        .to_string()
                } else {
                    format!("the recording's inputs are {}", self.input_names.join(", "))
                };
                ConfigError::Incompatible {
                    key: key.into(),
                    message: format!("no input `{name}`: {present}"),
                }
            })
    }

    /// The same context for a sensor of `full_scale_dps` whose data reach `rate_range_dps`.
    /// With a full scale, the rates to cover are the full scale's: a reading beyond it is
    /// saturated or a fault of that gyro at that frame (the fault monitor excludes it), never a
    /// reason to widen the grid. Without one, the data's range (which the caller keeps within
    /// [`crate::PLAUSIBLE_RATE_DPS`]).
    pub fn with_range(mut self, full_scale_dps: Option<f64>, rate_range_dps: Option<f64>) -> Self {
        self.full_scale_dps = full_scale_dps;
        self.rate_range_dps = full_scale_dps.or(rate_range_dps);
        self
    }
}

/// Checks a config's values; every error names the key at fault.
pub trait Validate {
    /// `Ok` when every value is usable.
    fn validate(&self) -> Result<(), ConfigError>;
}

/// A filter config: the label-free description of one filter with all its models.
#[typetag::serde(tag = "type")]
pub trait FilterConfig: Debug + Send + Sync {
    /// Check every value, naming the key at fault.
    fn validate(&self) -> Result<(), ConfigError>;
    /// Make the runtime filter.
    fn build(&self, context: &BuildContext) -> Result<Box<dyn RateFilter>, ConfigError>;
    /// The offline pass this config asks for (`smooth = "fixed-interval"`); the filter it
    /// builds then records what the pass needs, and whoever runs it over a whole log reports
    /// the smoothed estimates. `None` (the default): the forward estimates.
    fn smoothing(&self) -> Option<crate::filter::Smoothing> {
        None
    }
}

/// An attitude-filter config (`raig filter --attitude NAME`, an `[attitude]` table): plain
/// data, validated on load, built for the recording's nominal sample period.
#[typetag::serde(tag = "type")]
pub trait AttitudeConfig: Debug + Send + Sync {
    /// Check every value, naming the key at fault.
    fn validate(&self) -> Result<(), ConfigError>;
    /// Make the runtime filter for frames `sample_period_s` apart (nominally).
    fn build(
        &self,
        sample_period_s: f64,
    ) -> Result<Box<dyn crate::orientation::AttitudeFilter>, ConfigError>;
}

impl Validate for Box<dyn AttitudeConfig> {
    fn validate(&self) -> Result<(), ConfigError> {
        (**self).validate()
    }
}

/// The linear-Gaussian form of a noise model: white Gaussian noise on each gyro.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GaussianNoiseForm {
    /// Per-sample standard deviation shared by all gyros, deg/s; `None`: each gyro's standard
    /// deviation over the calibration segment.
    pub sigma_dps: Option<f64>,
}

/// The linear-Gaussian form of a bias model: each bias a random walk.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BiasRandomWalkForm {
    /// Intensity of each bias's random walk, (deg/s)^2/s (a step of `dt` adds variance
    /// `q * dt`); 0 for constant biases.
    pub q_bias_dps2_per_s: f64,
}

/// The linear-Gaussian form of a motion model: the rate itself a random walk.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RateRandomWalkForm {
    /// Intensity of the rate's random walk, (deg/s)^2/s; `None`: the filter's own default for
    /// an uninformative model (large).
    pub q_rate_dps2_per_s: Option<f64>,
}

fn no_linear_form(kind: &str, name: &str, needed: &str) -> ConfigError {
    ConfigError::Incompatible {
        key: "type".into(),
        message: format!(
            "the `{name}` {kind} model has no linear-Gaussian form, which a Kalman-type filter needs; use {needed}"
        ),
    }
}

/// A noise-model config.
#[typetag::serde(tag = "type")]
pub trait NoiseModelConfig: Debug + Send + Sync {
    /// Check every value, naming the key at fault.
    fn validate(&self) -> Result<(), ConfigError>;
    /// Make the runtime model.
    fn build(&self, context: &BuildContext) -> Result<Box<dyn NoiseModel>, ConfigError>;
    /// The model's linear-Gaussian form, for filters that need one; models without one
    /// refuse with an error naming themselves.
    fn gaussian_form(&self) -> Result<GaussianNoiseForm, ConfigError> {
        Err(no_linear_form("noise", self.typetag_name(), "`gaussian`"))
    }
}

/// A bias-model config.
#[typetag::serde(tag = "type")]
pub trait BiasModelConfig: Debug + Send + Sync {
    /// Check every value, naming the key at fault.
    fn validate(&self) -> Result<(), ConfigError>;
    /// Make the runtime model.
    fn build(&self, context: &BuildContext) -> Result<Box<dyn BiasModel>, ConfigError>;
    /// The model's linear-Gaussian form at the context's sample period, for filters that need
    /// one; models without one refuse with an error naming themselves.
    fn random_walk_form(&self, context: &BuildContext) -> Result<BiasRandomWalkForm, ConfigError> {
        let _ = context;
        Err(no_linear_form(
            "bias",
            self.typetag_name(),
            "`calibrated`, `random-walk` or `rate-random-walk`",
        ))
    }
}

/// A config of an observation of the rate other than the gyros ([`RateObservation`]); the
/// HMM's `[[observations]]` tables.
#[typetag::serde(tag = "type")]
pub trait RateObservationConfig: Debug + Send + Sync {
    /// Check every value, naming the key at fault.
    fn validate(&self) -> Result<(), ConfigError>;
    /// Make the runtime model (its input resolved against `context`'s inputs).
    fn build(&self, context: &BuildContext) -> Result<Box<dyn RateObservation>, ConfigError>;
}

/// A motion-model config.
#[typetag::serde(tag = "type")]
pub trait MotionModelConfig: Debug + Send + Sync {
    /// Check every value, naming the key at fault.
    fn validate(&self) -> Result<(), ConfigError>;
    /// Make the runtime model.
    fn build(&self, context: &BuildContext) -> Result<Box<dyn MotionModel>, ConfigError>;
    /// The model's linear-Gaussian form, for filters that need one; models without one (the
    /// zero-velocity peak, a learned histogram) refuse with an error naming themselves.
    fn random_walk_form(&self) -> Result<RateRandomWalkForm, ConfigError> {
        Err(no_linear_form(
            "motion",
            self.typetag_name(),
            "`uninformative`",
        ))
    }
}

/// A state-window config.
#[typetag::serde(tag = "type")]
pub trait WindowConfig: Debug + Send + Sync {
    /// Check every value, naming the key at fault.
    fn validate(&self) -> Result<(), ConfigError>;
    /// Make the runtime window.
    fn build(&self, context: &BuildContext) -> Result<Box<dyn StateWindow>, ConfigError>;
}

impl Validate for Box<dyn FilterConfig> {
    fn validate(&self) -> Result<(), ConfigError> {
        (**self).validate()
    }
}

impl Validate for Box<dyn RateObservationConfig> {
    fn validate(&self) -> Result<(), ConfigError> {
        (**self).validate()
    }
}

impl Validate for Box<dyn MotionModelConfig> {
    fn validate(&self) -> Result<(), ConfigError> {
        (**self).validate()
    }
}

/// Parse TOML into a config and validate it. `origin` (a path or `<string>`) starts every
/// error message; TOML errors carry the line, column and key.
pub fn from_toml_str<T: DeserializeOwned + Validate>(
    text: &str,
    origin: &str,
) -> Result<T, ConfigError> {
    let value: T = toml::from_str(text).map_err(|e| ConfigError::Parse {
        origin: origin.to_string(),
        message: toml_error_message(text, &e),
    })?;
    value.validate()?;
    Ok(value)
}

/// The dotted key whose `key = value` line holds byte `offset` of `text`, under the last
/// `[table]` / `[[array]]` header above it (None off such a line).
fn key_at(text: &str, offset: usize) -> Option<String> {
    let mut table = String::new();
    let mut start = 0;
    for line in text.split_inclusive('\n') {
        let end = start + line.len();
        let trimmed = line.trim();
        if trimmed.starts_with('[') {
            table = trimmed
                .trim_start_matches('[')
                .split(']')
                .next()
                .unwrap_or("")
                .trim()
                .to_string();
        }
        if (start..end).contains(&offset) {
            let (key, _) = trimmed.split_once('=')?;
            let key = key.trim().trim_matches('"');
            // A continuation line (inside a multi-line array or inline table) has no key of
            // its own: say nothing rather than name a wrong one.
            let plain = |c: char| c.is_ascii_alphanumeric() || "_-.".contains(c);
            if key.is_empty() || !key.chars().all(plain) {
                return None;
            }
            return Some(if table.is_empty() {
                key.to_string()
            } else {
                format!("{table}.{key}")
            });
        }
        start = end;
    }
    None
}

/// A TOML error as `line L, column C, key `a.b`: what`. Tagged configs (`type = "..."`) are
/// parsed from a buffer, so the parser's own position is the start of the document and its
/// message ends in `in `key`` lines, innermost first; the key path is rebuilt from those and
/// its line found in the text.
pub fn toml_error_message(text: &str, error: &toml::de::Error) -> String {
    let full = error.to_string();
    let message = error.message().trim();
    let mut keys: Vec<&str> = Vec::new();
    for line in message.lines() {
        if let Some(key) = line
            .trim()
            .strip_prefix("in `")
            .and_then(|l| l.strip_suffix('`'))
        {
            keys.push(key);
        }
    }
    keys.reverse();
    let what = message.lines().next().unwrap_or("").trim();
    // `unknown field `foo`` and `missing field `type``: the field is the key at fault.
    let field = ["unknown field `", "missing field `"]
        .iter()
        .find_map(|p| what.strip_prefix(p).and_then(|rest| rest.split('`').next()));
    if let Some(f) = field {
        keys.push(f);
    }
    let span_is_start = error.span().is_none_or(|s| s.start == 0);
    if keys.is_empty() || !span_is_start {
        // The parser's own position is right: keep its message (the caret snippet included),
        // naming the key the position lies in.
        if let Some((line, column, key)) = error
            .span()
            .and_then(|s| key_of_found_value(text, s.start, what))
        {
            // A tagged table (`[data] type = ...`) is parsed from a buffer, so the position is
            // its header: the key is the one of that table holding the value refused.
            return format!("line {line}, column {column}, key `{key}`: {what}");
        }
        return match error.span().and_then(|s| key_at(text, s.start)) {
            Some(key) => format!("key `{key}`: {}", full.trim_end()),
            None => full.trim_end().to_string(),
        };
    }
    let path = keys.join(".");
    match find_key_line(text, &keys) {
        Some((line, column)) => format!("line {line}, column {column}, key `{path}`: {what}"),
        None => format!("key `{path}`: {what}"),
    }
}

/// For an error positioned at a `[table]` header (byte `offset` of `text`) whose message `what`
/// ends in ``found `VALUE` ``: the line, column and dotted key of that table's `key = VALUE`
/// (quoted or not), when exactly one key there holds it.
fn key_of_found_value(text: &str, offset: usize, what: &str) -> Option<(usize, usize, String)> {
    let value = what.rsplit_once("found `")?.1.strip_suffix('`')?;
    let mut start = 0;
    let mut table: Option<String> = None;
    let mut hits = Vec::new();
    for (i, raw) in text.split_inclusive('\n').enumerate() {
        let line = raw.trim();
        let here = (start..start + raw.len()).contains(&offset);
        start += raw.len();
        if line.starts_with('[') {
            // Only the table whose header the error points at.
            table = here.then(|| {
                line.trim_matches(|c| c == '[' || c == ']')
                    .trim()
                    .to_string()
            });
            continue;
        }
        if let Some(t) = &table
            && let Some((key, v)) = line.split_once('=')
        {
            let v = v.split('#').next().unwrap_or("").trim();
            if v.trim_matches('"') == value {
                let column = raw.len() - raw.trim_start().len() + 1;
                hits.push((i + 1, column, format!("{t}.{}", key.trim())));
            }
        }
    }
    if hits.len() == 1 { hits.pop() } else { None }
}

/// Where `keys` (a table path, then a key) is written in `text`, 1-based line and column: the
/// key's own line, or its table's header when the key is missing.
fn find_key_line(text: &str, keys: &[&str]) -> Option<(usize, usize)> {
    let (tables, last) = keys.split_at(keys.len().saturating_sub(1));
    let header = format!("[{}]", tables.join("."));
    let mut in_table = tables.is_empty();
    let mut header_line = None;
    for (i, raw) in text.lines().enumerate() {
        let line = raw.trim_start();
        let column = raw.len() - line.len() + 1;
        if line.starts_with('[') {
            in_table = !tables.is_empty() && line.trim_end() == header;
            if in_table {
                header_line = Some((i + 1, column));
            }
            continue;
        }
        if in_table
            && let Some(key) = last.first()
            && let Some(rest) = line.strip_prefix(key)
            && rest.trim_start().starts_with('=')
        {
            return Some((i + 1, column));
        }
        // An inline table or dotted key: `window = { type = ... }`, `window.type = ...`.
        if tables.len() == 1
            && tables.first().is_some_and(|t| {
                line.strip_prefix(t)
                    .is_some_and(|r| r.trim_start().starts_with('=') || r.starts_with('.'))
            })
            && header_line.is_none()
        {
            return Some((i + 1, column));
        }
    }
    header_line
}

/// Parse JSON into a config and validate it.
pub fn from_json_str<T: DeserializeOwned + Validate>(
    text: &str,
    origin: &str,
) -> Result<T, ConfigError> {
    let value: T = serde_json::from_str(text).map_err(|e| ConfigError::Parse {
        origin: origin.to_string(),
        message: e.to_string(),
    })?;
    value.validate()?;
    Ok(value)
}

/// Render a config as TOML.
pub fn to_toml_string<T: Serialize + ?Sized>(value: &T) -> Result<String, ConfigError> {
    toml::to_string_pretty(value).map_err(|e| ConfigError::Parse {
        origin: "<serialize>".into(),
        message: e.to_string(),
    })
}

/// Require `name` (a model's `input` key) to name an input: not empty. Whether the recording
/// has it is checked when the model is built ([`BuildContext::input_index`]).
pub fn require_input_name(key: &str, name: &str) -> Result<(), ConfigError> {
    if name.trim().is_empty() {
        return Err(ConfigError::invalid(
            key,
            "the name of one of the recording's inputs",
            "an empty name",
        ));
    }
    Ok(())
}

/// Require `value` to be finite and positive.
pub fn require_positive(key: &str, value: f64, unit: &str) -> Result<(), ConfigError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(ConfigError::invalid(
            key,
            format!("a positive finite value in {unit}"),
            value,
        ))
    }
}

/// Require `value` to be finite and not negative.
pub fn require_non_negative(key: &str, value: f64, unit: &str) -> Result<(), ConfigError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(ConfigError::invalid(
            key,
            format!("a finite value >= 0 in {unit}"),
            value,
        ))
    }
}

/// Apply `key=value` overrides (the CLI's `--set`) to a config and validate the result.
///
/// A key is a dotted path into the config's TOML form (`noise.sigma_dps`); a plain key that
/// the top level lacks but exactly one nested table has (`rho` for `correlation.rho`) goes
/// there. The value is read as a TOML value (`0.1`, `true`, `"text"`), else taken as a string
/// (`gain=steady-state`). Setting a `type` replaces the table with one holding just the new
/// type, so the new kind starts from its own defaults. Unknown keys fail on re-reading, with
/// the expected keys named.
pub fn apply_overrides<T: Serialize + DeserializeOwned + Validate>(
    config: &T,
    overrides: &[String],
) -> Result<T, ConfigError> {
    match overrides_applied(config, overrides) {
        // A value the parser refused names no key, or only its last part: name the override
        // at fault by its full key (the first that fails on its own).
        Err(ConfigError::Parse { origin, message }) if origin == "--set" => {
            let root = toml::Table::try_from(config).ok();
            let culprit = overrides.iter().find_map(|o| {
                overrides_applied(config, std::slice::from_ref(o)).err()?;
                let key = o.split_once('=').map_or(o.as_str(), |(k, _)| k.trim());
                Some(
                    root.as_ref()
                        .and_then(|r| resolve_key(r, key).ok())
                        .map_or_else(|| key.to_string(), |p| p.join(".")),
                )
            });
            let message = match &culprit {
                Some(key) => {
                    let rest = message
                        .strip_prefix("key `")
                        .and_then(|r| r.split_once("`: "))
                        .map_or(message.as_str(), |(_, rest)| rest);
                    format!("`{key}`: {rest}")
                }
                None => message,
            };
            Err(ConfigError::Parse { origin, message })
        }
        other => other,
    }
}

/// [`apply_overrides`] without naming the key at fault in a parse error.
fn overrides_applied<T: Serialize + DeserializeOwned + Validate>(
    config: &T,
    overrides: &[String],
) -> Result<T, ConfigError> {
    let mut root = toml::Table::try_from(config).map_err(|e| ConfigError::Parse {
        origin: "<serialize>".into(),
        message: e.to_string(),
    })?;
    let mut inserted: Vec<Vec<String>> = Vec::new();
    for item in overrides {
        let Some((key, raw)) = item.split_once('=') else {
            return Err(ConfigError::invalid(
                item.as_str(),
                "an override of the form key=value",
                item,
            ));
        };
        let key = key.trim();
        let value = toml::from_str::<toml::Table>(&format!("v = {raw}"))
            .ok()
            .and_then(|mut t| t.remove("v"))
            .unwrap_or_else(|| toml::Value::String(raw.to_string()));
        let path = resolve_key(&root, key)?;
        let (leaf, parents) = path.split_last().expect("a key has at least one part");
        let mut table = &mut root;
        for (depth, part) in parents.iter().enumerate() {
            let entry = table
                .entry(part.clone())
                .or_insert_with(|| toml::Value::Table(toml::Table::new()));
            table = entry.as_table_mut().ok_or_else(|| {
                ConfigError::invalid(
                    parents[..=depth].join("."),
                    "a table (it holds a single value, so it has no keys to set)",
                    key,
                )
            })?;
        }
        if leaf == "type" {
            table.clear();
        }
        table.insert(leaf.clone(), value);
        inserted.push(path);
    }
    // A key set by a documented alias (`p_rate` for `p_rate_dps2`) duplicates the long name the
    // serialised config carries: the alias wins, so the long name is dropped and the parse
    // retried (at most once per override).
    let mut result = parse_overridden(&root);
    for _ in 0..inserted.len() {
        let Err(ConfigError::Parse { message, .. }) = &result else {
            break;
        };
        let Some(field) = message
            .split("duplicate field `")
            .nth(1)
            .and_then(|rest| rest.split('`').next())
            .map(str::to_string)
        else {
            break;
        };
        // Both the alias and the long name set: a real conflict, reported as it is.
        if inserted.iter().any(|p| p.last() == Some(&field)) {
            break;
        }
        let mut dropped = false;
        for path in &inserted {
            let (leaf, parents) = path.split_last().expect("a key has at least one part");
            if *leaf == field {
                continue;
            }
            let mut table = Some(&mut root);
            for part in parents {
                table = table
                    .and_then(|t| t.get_mut(part))
                    .and_then(|v| v.as_table_mut());
            }
            if let Some(t) = table
                && t.remove(&field).is_some()
            {
                dropped = true;
                break;
            }
        }
        if !dropped {
            break;
        }
        result = parse_overridden(&root);
    }
    result
}

/// Parse a config table that `--set` overrides were applied to.
fn parse_overridden<T: DeserializeOwned + Validate>(root: &toml::Table) -> Result<T, ConfigError> {
    let text = toml::to_string(root).map_err(|e| ConfigError::Parse {
        origin: "--set".into(),
        message: e.to_string(),
    })?;
    from_toml_str(&text, "--set").map_err(|e| match e {
        // The parser quotes the re-serialised text, which the user never wrote: keep its
        // message (which names the key) and drop the quote.
        ConfigError::Parse { origin, message } => ConfigError::Parse {
            origin,
            message: message
                .lines()
                .rev()
                .find(|l| !l.trim().is_empty())
                .unwrap_or_default()
                .to_string(),
        },
        other => other,
    })
}

fn resolve_key(root: &toml::Table, key: &str) -> Result<Vec<String>, ConfigError> {
    let parts: Vec<String> = key.split('.').map(str::to_string).collect();
    if parts.iter().any(String::is_empty) {
        return Err(ConfigError::invalid(
            key,
            "a dotted key such as noise.sigma_dps",
            key,
        ));
    }
    if parts.len() > 1 || root.contains_key(key) {
        return Ok(parts);
    }
    fn find(table: &toml::Table, key: &str, prefix: &mut Vec<String>, hits: &mut Vec<Vec<String>>) {
        for (name, value) in table {
            if let toml::Value::Table(inner) = value {
                prefix.push(name.clone());
                if inner.contains_key(key) {
                    let mut hit = prefix.clone();
                    hit.push(key.to_string());
                    hits.push(hit);
                }
                find(inner, key, prefix, hits);
                prefix.pop();
            }
        }
    }
    let mut hits = Vec::new();
    find(root, key, &mut Vec::new(), &mut hits);
    match hits.len() {
        1 => Ok(hits.pop().expect("one hit")),
        0 => Ok(parts),
        _ => Err(ConfigError::invalid(
            key,
            format!(
                "a key that names one place; it is in {}, so write the full path",
                hits.iter()
                    .map(|h| h.join("."))
                    .collect::<Vec<_>>()
                    .join(" and ")
            ),
            key,
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::key_at;

    #[test]
    fn key_at_names_the_key_of_a_line_and_nothing_on_a_continuation_line() {
        let text = "name = \"x\"\n[protocol]\nsampling = \"sometimes\"\n[[claims]]\nchecks = [\n    { quantity = \"a\", min = 1 },\n]\n";
        let at = |needle: &str| text.find(needle).unwrap();
        assert_eq!(key_at(text, at("\"x\"")).as_deref(), Some("name"));
        assert_eq!(
            key_at(text, at("\"sometimes\"")).as_deref(),
            Some("protocol.sampling")
        );
        assert_eq!(key_at(text, at("[\n")).as_deref(), Some("claims.checks"));
        assert_eq!(key_at(text, at("quantity")), None);
    }
}
