//! Declarative claims on an analysis's named quantities: the `[[claims]]` of
//! `experiments/paper/static.toml` (Figs. 2, 4, 5, 6). Each names its figure, says what the
//! paper says, and checks one or more quantities against bounds or a relative target; its
//! texts are templates (`{name}`, `{name:.3}`, `{name:+.3}`) filled from the quantities. A
//! quantity with a 95% interval is judged on it: the claim holds when every interval lies
//! inside what is accepted, fails when one lies outside, and is inconclusive otherwise.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::experiment::{ClaimResult, Verdict};

/// An analysis's named results (what claims and templates refer to).
pub type Quantities = BTreeMap<&'static str, f64>;

/// The 95% intervals of some of those quantities, `(low, high)`: a check on a quantity with an
/// interval is judged on it (holds inside the accepted range, fails outside, inconclusive
/// across an end), on the point value otherwise.
pub type Intervals = BTreeMap<&'static str, (f64, f64)>;

/// One claim of a static analysis, as written in the file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QuantityClaim {
    /// The figure whose quantities it checks (`Fig. 5`).
    pub figure: String,
    /// The claim in words (a template).
    pub claim: String,
    /// What the paper says.
    pub paper: String,
    /// raig's value in words (a template).
    pub raig: String,
    /// What must hold, all of it.
    pub checks: Vec<Check>,
}

/// One condition on one quantity: any of the bounds, or a target with a relative tolerance.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Check {
    /// The quantity's name.
    pub quantity: String,
    /// At least this.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min: Option<f64>,
    /// At most this.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max: Option<f64>,
    /// Strictly above this.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub above: Option<f64>,
    /// Strictly below this.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub below: Option<f64>,
    /// Within `tolerance` (a fraction) of this.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target: Option<f64>,
    /// Relative tolerance around `target`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tolerance: Option<f64>,
}

impl Check {
    fn validate(&self, key: &str, known: &[&str]) -> Result<(), String> {
        if !known.contains(&self.quantity.as_str()) {
            return Err(format!(
                "{key}.quantity: unknown quantity `{}`; this figure has {}",
                self.quantity,
                known.join(", ")
            ));
        }
        let values = [
            ("min", self.min),
            ("max", self.max),
            ("above", self.above),
            ("below", self.below),
            ("target", self.target),
            ("tolerance", self.tolerance),
        ];
        if let Some((name, v)) = values
            .iter()
            .find(|(_, v)| v.is_some_and(|v| !v.is_finite()))
        {
            return Err(format!(
                "{key}.{name}: expected a finite number, found {}",
                v.unwrap_or_default()
            ));
        }
        if self.target.is_some() != self.tolerance.is_some() {
            return Err(format!(
                "{key}: `target` and `tolerance` go together (a relative tolerance around the target)"
            ));
        }
        if self.tolerance.is_some_and(|t| t < 0.0) {
            return Err(format!("{key}.tolerance: expected a fraction >= 0"));
        }
        if self.target == Some(0.0) {
            return Err(format!(
                "{key}.target: a relative tolerance needs a non-zero target; use min/max"
            ));
        }
        if values.iter().all(|(_, v)| v.is_none()) {
            return Err(format!(
                "{key}: expected a condition: min, max, above, below, or target with tolerance"
            ));
        }
        if let (Some(lo), Some(hi)) = (self.min, self.max)
            && lo > hi
        {
            return Err(format!("{key}: min {lo} is above max {hi}"));
        }
        Ok(())
    }

    /// The accepted range `[low, high]` of the quantity (infinite where unbounded; `above` and
    /// `below` as closed ends, their strictness kept by [`Check::holds`]).
    fn accepted(&self) -> (f64, f64) {
        let mut low = f64::NEG_INFINITY;
        let mut high = f64::INFINITY;
        for v in [self.min, self.above].into_iter().flatten() {
            low = low.max(v);
        }
        for v in [self.max, self.below].into_iter().flatten() {
            high = high.min(v);
        }
        if let (Some(t), Some(tol)) = (self.target, self.tolerance) {
            let (a, b) = (t * (1.0 - tol), t * (1.0 + tol));
            low = low.max(a.min(b));
            high = high.min(a.max(b));
        }
        (low, high)
    }

    /// The verdict on `value`, or on its 95% interval when it has one.
    fn verdict(&self, value: f64, interval: Option<(f64, f64)>) -> Verdict {
        match interval {
            None => {
                if self.holds(value) {
                    Verdict::Holds
                } else {
                    Verdict::Fails
                }
            }
            Some((lo, hi)) if !(lo.is_finite() && hi.is_finite()) => Verdict::Inconclusive,
            Some((lo, hi)) => {
                let (a, b) = self.accepted();
                if self.holds(lo) && self.holds(hi) {
                    Verdict::Holds
                } else if hi < a
                    || lo > b
                    || (self.above.is_some() && hi <= a)
                    || (self.below.is_some() && lo >= b)
                {
                    Verdict::Fails
                } else {
                    Verdict::Inconclusive
                }
            }
        }
    }

    fn holds(&self, value: f64) -> bool {
        value.is_finite()
            && self.min.is_none_or(|m| value >= m)
            && self.max.is_none_or(|m| value <= m)
            && self.above.is_none_or(|m| value > m)
            && self.below.is_none_or(|m| value < m)
            && match (self.target, self.tolerance) {
                (Some(t), Some(tol)) => (value / t - 1.0).abs() <= tol,
                _ => true,
            }
    }
}

/// Fill `{name}`, `{name:.N}` and `{name:+.N}` in `template` from `quantities`.
pub fn fill(template: &str, quantities: &Quantities) -> Result<String, String> {
    let mut out = String::new();
    let mut rest = template;
    while let Some(open) = rest.find('{') {
        out.push_str(&rest[..open]);
        let close = rest[open..]
            .find('}')
            .ok_or_else(|| format!("`{template}`: a `{{` without its `}}`"))?
            + open;
        let inner = &rest[open + 1..close];
        let (name, spec) = inner.split_once(':').unwrap_or((inner, ""));
        let value = *quantities
            .get(name)
            .ok_or_else(|| format!("`{template}`: unknown quantity `{name}`"))?;
        let (plus, precision) = match spec.strip_prefix('+') {
            Some(p) => (true, p),
            None => (false, spec),
        };
        let text = match precision.strip_prefix('.') {
            Some(digits) => {
                let p: usize = digits
                    .parse()
                    .map_err(|_| format!("`{template}`: `{spec}` is not a format (.N or +.N)"))?;
                if plus {
                    format!("{value:+.p$}")
                } else {
                    format!("{value:.p$}")
                }
            }
            None if precision.is_empty() && !plus => format!("{value}"),
            None => {
                return Err(format!(
                    "`{template}`: `{spec}` is not a format (.N or +.N)"
                ));
            }
        };
        out.push_str(&text);
        rest = &rest[close + 1..];
    }
    out.push_str(rest);
    Ok(out)
}

impl QuantityClaim {
    /// Check the claim's keys (`key` is `claims[i]`) against `figures`: each figure's name and
    /// the quantities it has.
    pub fn validate(&self, key: &str, figures: &[(&str, &[&'static str])]) -> Result<(), String> {
        let Some((_, known)) = figures.iter().find(|(f, _)| *f == self.figure) else {
            return Err(format!(
                "{key}.figure: unknown figure `{}`; expected one of {}",
                self.figure,
                figures
                    .iter()
                    .map(|(f, _)| *f)
                    .collect::<Vec<_>>()
                    .join(", ")
            ));
        };
        if self.checks.is_empty() {
            return Err(format!("{key}.checks: expected at least one check"));
        }
        for (j, check) in self.checks.iter().enumerate() {
            check.validate(&format!("{key}.checks[{j}]"), known)?;
        }
        let sample: Quantities = known.iter().map(|q| (*q, 1.0)).collect();
        for (name, template) in [("claim", &self.claim), ("raig", &self.raig)] {
            fill(template, &sample).map_err(|e| format!("{key}.{name}: {e}"))?;
        }
        Ok(())
    }

    /// Judge the claim on its figure's quantities, each check on its quantity's 95% interval
    /// where `intervals` has one (the raig text then names the intervals).
    pub fn judge(&self, quantities: &Quantities, intervals: &Intervals) -> ClaimResult {
        let text = |t: &str| fill(t, quantities).unwrap_or_else(|e| e);
        let verdict =
            Verdict::all(
                self.checks
                    .iter()
                    .map(|c| match quantities.get(c.quantity.as_str()) {
                        Some(v) => c.verdict(*v, intervals.get(c.quantity.as_str()).copied()),
                        None => Verdict::Fails,
                    }),
            );
        let mut raig = text(&self.raig);
        let mut named = Vec::new();
        for c in &self.checks {
            if let Some((lo, hi)) = intervals.get(c.quantity.as_str())
                && !named.iter().any(|(q, _)| *q == c.quantity.as_str())
            {
                named.push((c.quantity.as_str(), format!("[{}, {}]", sig(*lo), sig(*hi))));
            }
        }
        match named.as_slice() {
            [] => {}
            [(_, i)] => raig.push_str(&format!(" (95% {i})")),
            many => {
                let parts: Vec<String> = many.iter().map(|(q, i)| format!("{q} {i}")).collect();
                raig.push_str(&format!(" (95%: {})", parts.join(", ")));
            }
        }
        ClaimResult {
            claim: text(&self.claim),
            paper: self.paper.clone(),
            raig,
            verdict,
            runs_to_decide: None,
        }
    }
}

/// Three significant digits, signed like the value: interval ends in claim texts.
fn sig(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let digits = (2 - v.abs().log10().floor() as i32).max(0) as usize;
    format!("{v:.digits$}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn templates_fill_and_checks_judge() {
        let q: Quantities = [("a", 0.256), ("n", 72.0)].into_iter().collect();
        assert_eq!(
            fill("{a:.2} of {n} and {a:+.1}", &q).unwrap(),
            "0.26 of 72 and +0.3"
        );
        assert!(fill("{b}", &q).is_err());
        assert!(fill("{a:x}", &q).is_err());
        let claim = QuantityClaim {
            figure: "Fig. 5".into(),
            claim: "a near 0.25".into(),
            paper: "0.25".into(),
            raig: "{a:.3}".into(),
            checks: vec![Check {
                quantity: "a".into(),
                target: Some(0.25),
                tolerance: Some(0.05),
                ..Check::default()
            }],
        };
        assert!(claim.judge(&q, &Intervals::new()).holds());
        let strict = QuantityClaim {
            checks: vec![Check {
                quantity: "a".into(),
                below: Some(0.256),
                ..Check::default()
            }],
            ..claim.clone()
        };
        assert!(!strict.judge(&q, &Intervals::new()).holds());
        // On an interval: inside the range holds, across an end is inconclusive, outside fails.
        let verdict =
            |lo: f64, hi: f64| claim.judge(&q, &Intervals::from([("a", (lo, hi))])).verdict;
        assert_eq!(verdict(0.24, 0.26), Verdict::Holds);
        assert_eq!(verdict(0.25, 0.27), Verdict::Inconclusive);
        assert_eq!(verdict(0.27, 0.28), Verdict::Fails);
        assert_eq!(verdict(f64::NAN, 0.26), Verdict::Inconclusive);
        let text = claim
            .judge(&q, &Intervals::from([("a", (0.24, 0.26))]))
            .raig;
        assert_eq!(text, "0.256 (95% [0.240, 0.260])");
        let above = QuantityClaim {
            checks: vec![Check {
                quantity: "a".into(),
                above: Some(0.0),
                ..Check::default()
            }],
            ..claim.clone()
        };
        let judge_above =
            |lo: f64, hi: f64| above.judge(&q, &Intervals::from([("a", (lo, hi))])).verdict;
        assert_eq!(judge_above(0.1, 0.3), Verdict::Holds);
        assert_eq!(judge_above(0.0, 0.3), Verdict::Inconclusive);
        assert_eq!(judge_above(-0.2, 0.0), Verdict::Fails);
        let figures: &[(&str, &[&'static str])] = &[("Fig. 5", &["a", "n"])];
        assert!(claim.validate("claims[0]", figures).is_ok());
        let bad = QuantityClaim {
            checks: vec![Check {
                quantity: "b".into(),
                min: Some(0.0),
                ..Check::default()
            }],
            ..claim.clone()
        };
        let err = bad.validate("claims[3]", figures).unwrap_err();
        assert!(err.contains("claims[3].checks[0].quantity"), "{err}");
        let lonely = QuantityClaim {
            checks: vec![Check {
                quantity: "a".into(),
                target: Some(1.0),
                ..Check::default()
            }],
            ..claim
        };
        assert!(
            lonely
                .validate("claims[0]", figures)
                .unwrap_err()
                .contains("go together")
        );
    }
}
