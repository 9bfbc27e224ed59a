//! Why an experiment cannot be loaded or run (`ExperimentError`, every message naming the
//! file and the key) and the two constructors every stage uses: [`invalid`] and
//! [`write_error`]. A leaf: it imports no other stage.

use std::path::Path;

use thiserror::Error;

use crate::protocol::ProtocolError;

/// Why an experiment cannot be loaded or run. Messages name the file and the key.
#[derive(Debug, Error)]
pub enum ExperimentError {
    /// The file cannot be read.
    #[error("{path}: cannot read: {source}")]
    Read {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The file does not parse or a value is wrong; `key` names where.
    #[error("{path}: {message}")]
    Invalid {
        /// The file.
        path: String,
        /// What is wrong, with the key.
        message: String,
    },
    /// A run failed.
    #[error("{path}: {source}")]
    Protocol {
        /// The file.
        path: String,
        /// The cause.
        source: ProtocolError,
    },
    /// Output could not be written.
    #[error("{path}: cannot write: {message}")]
    Write {
        /// The output file.
        path: String,
        /// The cause.
        message: String,
    },
}

/// An invalid-file error naming `path`.
pub fn invalid(path: &Path, message: impl Into<String>) -> ExperimentError {
    ExperimentError::Invalid {
        path: path.display().to_string(),
        message: message.into(),
    }
}

/// A write error naming the file.
pub fn write_error(path: &Path, e: impl std::fmt::Display) -> ExperimentError {
    ExperimentError::Write {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}
