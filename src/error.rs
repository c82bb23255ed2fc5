//! Error types. Every user-facing error names the file, the key path inside it
//! and the problem, e.g. `scenes/x.toml: media.fog.sigma_s = -1: must be >= 0`.

use std::path::PathBuf;

/// A problem with one key of a description: `key = value: problem`.
#[derive(Clone, Debug, PartialEq)]
pub struct KeyError {
    /// Dotted key path, e.g. `media.fog.sigma_s`.
    pub key: String,
    /// The offending value as written (may be empty when no value applies).
    pub value: String,
    /// What is wrong, e.g. `must be >= 0`.
    pub problem: String,
}

impl KeyError {
    /// A new key error.
    pub fn new(key: impl Into<String>, value: impl ToString, problem: impl Into<String>) -> Self {
        Self {
            key: key.into(),
            value: value.to_string(),
            problem: problem.into(),
        }
    }
}

impl std::fmt::Display for KeyError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.value.is_empty() {
            write!(f, "{}: {}", self.key, self.problem)
        } else {
            write!(f, "{} = {}: {}", self.key, self.value, self.problem)
        }
    }
}

impl std::error::Error for KeyError {}

/// Any error voltrace reports to a user.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A scene, study or grid file is malformed or has an invalid value.
    #[error("{}: {message}", file.display())]
    File {
        /// The file at fault.
        file: PathBuf,
        /// `key = value: problem`, or the parser's message.
        message: String,
    },
    /// An I/O failure on a named file.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file being read or written.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// Invalid command-line usage or settings.
    #[error("{0}")]
    Usage(String),
    /// A command's result could not be written to stdout (a full disk, a
    /// closed pipe: [`crate::console::out`]).
    #[error("cannot write the result to stdout: {0}")]
    Stdout(std::io::Error),
}

impl Error {
    /// A [`Error::File`] from a key error.
    pub fn key(file: impl Into<PathBuf>, e: KeyError) -> Self {
        Error::File {
            file: file.into(),
            message: e.to_string(),
        }
    }
}

/// Result alias for [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;
