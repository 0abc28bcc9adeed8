//! Library errors. Every variant names what is wrong, where (file, line, field) and how to fix it.

use std::path::PathBuf;

/// Errors of the `auv_dgm` library.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be read or written.
    #[error("{path}: {cause}{}", io_hint(cause))]
    Io {
        /// The file concerned.
        path: PathBuf,
        /// The operating-system error (shown in the message, not repeated as a source).
        cause: std::io::Error,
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
    /// A current-forecast file (CF-NetCDF) cannot serve: no velocity found, unknown units, a
    /// time or space range that does not cover the problem, ...
    #[error("{path}: {message}")]
    Forecast {
        /// The forecast file.
        path: PathBuf,
        /// What is wrong, naming the variable or attribute and what would do.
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
    /// Training was interrupted (Ctrl-C in the Python bindings) after `step` steps.
    #[error(
        "training interrupted after step {step}; the checkpoint of that step is in {}: continue with `auv-dgm train --resume {}` (or `auv_dgm.resume` in Python)",
        dir.display(),
        dir.display()
    )]
    Interrupted {
        /// The steps done.
        step: u64,
        /// The run directory, resumable.
        dir: PathBuf,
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
    pub fn io(path: impl Into<PathBuf>, cause: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            cause,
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

/// What to do about an I/O error of this kind (empty where the system's message says it all).
fn io_hint(e: &std::io::Error) -> &'static str {
    use std::io::ErrorKind as K;
    match e.kind() {
        K::NotFound => " (check that the path exists)",
        K::PermissionDenied => " (check the file's permissions)",
        K::InvalidData => " (the file is not UTF-8 text: is it the right file?)",
        K::StorageFull => " (free some space or write elsewhere)",
        K::IsADirectory => " (a file is expected here)",
        K::AlreadyExists => " (a file stands where a directory is expected, or the reverse)",
        _ => "",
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

/// `v` finite and above zero, else [`Error::Invalid`] for the field `what`.
pub fn ensure_positive(what: &str, v: f64) -> Result<()> {
    ensure(
        v.is_finite() && v > 0.0,
        what,
        format!("must be finite and > 0, got {}", Num(v)),
    )
}

/// `v` finite and not below zero, else [`Error::Invalid`] for the field `what`; `unit` (say
/// `" m (0: off)"`) follows the bound in the message.
pub fn ensure_non_negative(what: &str, v: f64, unit: &str) -> Result<()> {
    ensure(
        v.is_finite() && v >= 0.0,
        what,
        format!("must be finite and >= 0{unit}, got {}", Num(v)),
    )
}

/// A number as messages print it: plain where short, else in scientific form (`1e300`, not
/// 300 digits).
pub fn short(v: f64) -> String {
    let plain = format!("{v}");
    if plain.len() <= 12 {
        plain
    } else {
        format!("{v:e}")
    }
}

/// A number shown as messages show it ([`short`]): `1e300`, not 300 digits.
#[derive(Debug, Clone, Copy)]
pub struct Num(pub f64);

impl std::fmt::Display for Num {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&short(self.0))
    }
}

/// Numbers shown as messages show them, `[a, b, ...]` ([`short`] each).
#[derive(Debug, Clone, Copy)]
pub struct Nums<'a>(pub &'a [f64]);

impl std::fmt::Display for Nums<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let parts: Vec<String> = self.0.iter().map(|v| short(*v)).collect();
        write!(f, "[{}]", parts.join(", "))
    }
}

/// Result alias of the library.
pub type Result<T, E = Error> = std::result::Result<T, E>;

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::ErrorKind;

    /// The system's message appears once (not again as a source in a `{:#}` chain), with the
    /// hint of its kind and no other.
    #[test]
    fn io_errors_say_the_cause_once_with_the_hint_of_its_kind() {
        let utf8 =
            std::io::Error::new(ErrorKind::InvalidData, "stream did not contain valid UTF-8");
        let chain = format!("{:#}", anyhow::Error::from(Error::io("a.csv", utf8)));
        assert_eq!(chain.matches("valid UTF-8").count(), 1, "{chain}");
        assert!(
            chain.starts_with("a.csv: ") && chain.contains("not UTF-8 text"),
            "{chain}"
        );
        assert!(!chain.contains("path exists"), "{chain}");
        let missing = Error::io("b.toml", std::io::Error::from(ErrorKind::NotFound)).to_string();
        assert!(missing.contains("check that the path exists"), "{missing}");
    }
}
