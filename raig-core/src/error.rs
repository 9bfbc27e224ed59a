//! Error types of raig-core: invalid configs (naming the key) and inconsistent recordings.

use thiserror::Error;

/// The most characters of a user's input an error message quotes.
pub const EXCERPT_CHARS: usize = 80;

/// `text` as an error message quotes it: control characters escaped (`\u{1b}`, `\n`), and at
/// most [`EXCERPT_CHARS`] characters, cut with an ellipsis and the full length: a 10-MB field
/// or a binary header makes a short, printable message.
pub fn excerpt(text: &str) -> String {
    excerpt_within(text, EXCERPT_CHARS)
}

/// [`excerpt`] with a limit of `max_chars` characters.
pub fn excerpt_within(text: &str, max_chars: usize) -> String {
    let mut out = String::new();
    for (shown, c) in text.chars().enumerate() {
        if shown == max_chars {
            out.push_str(&format!("... ({} characters in all)", text.chars().count()));
            return out;
        }
        if c.is_control() {
            out.extend(c.escape_default());
        } else {
            out.push(c);
        }
    }
    out
}

/// A config or parameter that cannot be used. Every variant names the key at fault.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ConfigError {
    /// A value outside what the key accepts.
    #[error("`{key}`: expected {expected}, found {}", excerpt(.found))]
    Invalid {
        /// Dotted path of the offending key, e.g. `filter.noise.sigma_dps`.
        key: String,
        /// What the key accepts, in words.
        expected: String,
        /// What was given.
        found: String,
    },
    /// A config file or string that does not parse (syntax, unknown key, wrong type).
    #[error("{origin}: {message}")]
    Parse {
        /// Where the text came from (a path, or `<string>`).
        origin: String,
        /// The parser's message, which names the key and line where it can.
        message: String,
    },
    /// A config that is valid alone but cannot be built in this context.
    #[error("`{key}`: {message}")]
    Incompatible {
        /// The key whose value does not fit.
        key: String,
        /// Why.
        message: String,
    },
}

impl ConfigError {
    /// Shorthand for [`ConfigError::Invalid`].
    pub fn invalid(
        key: impl Into<String>,
        expected: impl Into<String>,
        found: impl std::fmt::Display,
    ) -> Self {
        Self::Invalid {
            key: key.into(),
            expected: expected.into(),
            found: found.to_string(),
        }
    }

    /// Prefix the key with a parent path (`noise` + `sigma_dps` -> `noise.sigma_dps`).
    #[must_use]
    pub fn within(self, parent: &str) -> Self {
        let join = |key: String| {
            if key.is_empty() {
                parent.to_string()
            } else {
                format!("{parent}.{key}")
            }
        };
        match self {
            Self::Invalid {
                key,
                expected,
                found,
            } => Self::Invalid {
                key: join(key),
                expected,
                found,
            },
            Self::Incompatible { key, message } => Self::Incompatible {
                key: join(key),
                message,
            },
            other => other,
        }
    }
}

/// A recording whose parts do not fit together.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum RecordingError {
    /// A frame with a different number of gyro rates than the recording has gyros.
    #[error("frame {frame}: {found} gyro rates, the recording has {expected} gyros")]
    GyroCount {
        /// Index of the frame.
        frame: usize,
        /// Gyros in the recording.
        expected: usize,
        /// Rates in the frame.
        found: usize,
    },
    /// A time that does not increase.
    #[error("frame {frame}: time {time_s} s is not after the previous frame's {previous_s} s")]
    NonIncreasingTime {
        /// Index of the frame.
        frame: usize,
        /// Its time.
        time_s: f64,
        /// The previous frame's time.
        previous_s: f64,
    },
    /// NaN or infinity in a frame.
    #[error("frame {frame}: {what} is {value}, expected a finite number")]
    NonFinite {
        /// Index of the frame.
        frame: usize,
        /// Which value.
        what: String,
        /// The value.
        value: f64,
    },
    /// Truth given for some frames but not others.
    #[error(
        "frame {frame}: {what} is {presence} here but not in frame 0; truth must be given for every frame or none"
    )]
    TruthPresence {
        /// Index of the frame.
        frame: usize,
        /// Which truth column.
        what: &'static str,
        /// `present` or `missing`.
        presence: &'static str,
    },
    /// No gyros at all.
    #[error("a recording needs at least one gyro")]
    NoGyros,
    /// A gyro index or frame range outside the recording.
    #[error("{what} out of range: {detail}")]
    OutOfRange {
        /// What was out of range.
        what: &'static str,
        /// Details.
        detail: String,
    },
}

#[cfg(test)]
mod excerpt_tests {
    use super::*;

    #[test]
    fn an_excerpt_is_short_and_printable() {
        assert_eq!(excerpt("g0"), "g0");
        assert_eq!(excerpt("a\u{1b}[31m\u{7}b"), "a\\u{1b}[31m\\u{7}b");
        let long = "9".repeat(10_000_000);
        let text = excerpt(&long);
        assert!(text.starts_with(&"9".repeat(EXCERPT_CHARS)), "{text}");
        assert!(text.ends_with("... (10000000 characters in all)"), "{text}");
        assert_eq!(
            text.chars().count(),
            EXCERPT_CHARS + "... (10000000 characters in all)".len()
        );
        assert_eq!(excerpt_within("abcdef", 3), "abc... (6 characters in all)");
    }
}
