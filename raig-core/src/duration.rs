//! Durations written the way people write them (`30s`, `10min`, `1h`, `2h30m`), parsed into
//! seconds; serde support so configs can say `calibration = "30s"`.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// A non-negative duration in seconds, written in configs and on the command line as a
/// human duration (`30s`, `1.5s`, `10min`, `1h`, `2h 30m`, `250ms`).
#[derive(Clone, Copy, Debug, PartialEq, PartialOrd)]
pub struct Seconds(pub f64);

impl Seconds {
    /// The value in seconds.
    pub fn as_secs(self) -> f64 {
        self.0
    }
}

impl FromStr for Seconds {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let text = text.trim();
        let expected = "a duration with a unit such as `30s`, `1.5s`, `10min`, `1h` or `2h30m`";
        if text.is_empty() {
            return Err(format!("expected {expected}, found an empty string"));
        }
        // A decimal number of seconds, minutes or hours (`1.5s`, `0.5h`): humantime takes integers only.
        for (suffix, factor) in [("ms", 1e-3), ("s", 1.0), ("min", 60.0), ("h", 3600.0)] {
            if let Some(number) = text.strip_suffix(suffix)
                && let Ok(value) = number.trim().parse::<f64>()
            {
                if !value.is_finite() || value < 0.0 {
                    return Err(format!("expected {expected}, found `{text}`"));
                }
                return Ok(Self(value * factor));
            }
        }
        match humantime::parse_duration(text) {
            Ok(duration) => Ok(Self(duration.as_secs_f64())),
            Err(_) => Err(format!("expected {expected}, found `{text}`")),
        }
    }
}

impl fmt::Display for Seconds {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = self.0;
        if s >= 3600.0 && (s % 3600.0) == 0.0 {
            write!(f, "{}h", s / 3600.0)
        } else if s >= 60.0 && (s % 60.0) == 0.0 {
            write!(f, "{}min", s / 60.0)
        } else {
            write!(f, "{s}s")
        }
    }
}

impl Serialize for Seconds {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for Seconds {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let text = String::deserialize(deserializer)?;
        text.parse().map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_common_forms() {
        let cases = [
            ("30s", 30.0),
            ("1.5s", 1.5),
            ("10min", 600.0),
            ("1h", 3600.0),
            ("2h30m", 9000.0),
            ("250ms", 0.25),
            ("0.5h", 1800.0),
        ];
        for (text, secs) in cases {
            assert_eq!(text.parse::<Seconds>().unwrap().as_secs(), secs, "{text}");
        }
    }

    #[test]
    fn rejects_non_durations() {
        for text in ["", "30", "abc", "-5s", "nan s"] {
            let err = text.parse::<Seconds>().unwrap_err();
            assert!(err.contains("expected a duration"), "{text}: {err}");
        }
    }

    #[test]
    fn display_round_trips() {
        for secs in [30.0, 1.5, 600.0, 3600.0, 7200.0, 90.0] {
            let text = Seconds(secs).to_string();
            assert_eq!(text.parse::<Seconds>().unwrap().as_secs(), secs, "{text}");
        }
    }
}
