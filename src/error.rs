//! Library errors. Every variant names what is wrong, where (file, line, field) and how to fix it.

use std::path::PathBuf;

/// Errors of the `auv_dgm` library.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be read or written.
    #[error("{path}: {source} (check that the path exists and is readable/writable)")]
    Io {
        /// The file concerned.
        path: PathBuf,
        /// The operating-system error.
        source: std::io::Error,
    },
    /// A configuration file (TOML) is malformed or holds a bad value.
    #[error("{path}: {message}")]
    Config {
        /// The configuration file (or `<built-in>` for presets and command-line values).
        path: PathBuf,
        /// What is wrong, with line and field where known.
        message: String,
    },
    /// A checkpoint or model file is missing, truncated or does not describe a DGM network.
    #[error("{path}: {message}")]
    Checkpoint {
        /// The checkpoint file.
        path: PathBuf,
        /// What is wrong, naming the tensor or metadata field.
        message: String,
    },
    /// A CSV input file is malformed.
    #[error("{path}:{line}: {message}")]
    Csv {
        /// The CSV file.
        path: PathBuf,
        /// 1-based line number (the header is line 1).
        line: usize,
        /// What is wrong, naming the column.
        message: String,
    },
    /// Training produced a non-finite loss or parameter.
    #[error(
        "training diverged at step {step}: {what} is not finite; the last good checkpoint ({checkpoint}) is kept. \
         Lower the learning rate or resume from that checkpoint with another seed"
    )]
    Diverged {
        /// The Adam step (1-based) at which the non-finite value appeared.
        step: u64,
        /// Which quantity was not finite (e.g. `interior loss`).
        what: String,
        /// The checkpoint left in place.
        checkpoint: String,
    },
    /// A value given to the library is out of its valid range.
    #[error("invalid {what}: {message}")]
    Invalid {
        /// The parameter or field concerned.
        what: String,
        /// Why it is invalid and what would be valid.
        message: String,
    },
}

impl Error {
    /// Shorthand for [`Error::Invalid`].
    pub fn invalid(what: impl Into<String>, message: impl Into<String>) -> Self {
        Error::Invalid {
            what: what.into(),
            message: message.into(),
        }
    }

    /// Shorthand for [`Error::Io`].
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }

    /// Shorthand for [`Error::Config`]: `message` about the configuration file `path`.
    pub fn config(path: &std::path::Path, message: impl std::fmt::Display) -> Self {
        Error::Config {
            path: path.to_path_buf(),
            message: message.to_string(),
        }
    }

    /// Shorthand for [`Error::Checkpoint`].
    pub fn checkpoint(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        Error::Checkpoint {
            path: path.into(),
            message: message.into(),
        }
    }
}

/// `Ok(())` when `ok`, else [`Error::Invalid`]: `what` (a field, for example
/// `"training.learning_rate"`) and the message that says what it must be.
pub fn ensure(ok: bool, what: &str, message: impl Into<String>) -> Result<()> {
    if ok {
        Ok(())
    } else {
        Err(Error::invalid(what, message))
    }
}

/// Result alias of the library.
pub type Result<T, E = Error> = std::result::Result<T, E>;
