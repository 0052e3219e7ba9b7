//! One error type for the whole crate, and the exit codes of architecture §1.
//!
//! * [`Error::Input`] and [`Error::Usage`]: the user gave us something we cannot
//!   use (a bad header, a truncated file, a wrong flag). Exit code 2.
//! * [`Error::Io`] and [`Error::Other`]: the machine failed us (disk full, a pipe
//!   closed, a memory budget exceeded). Exit code 1.
//!
//! Every message names the file and the problem, so the command line can print it
//! as one paragraph without a backtrace.

use std::fmt;
use std::path::Path;

/// Everything that can go wrong in crease.
#[derive(Debug)]
pub enum Error {
    /// Bad input data or header: `path` names the file (or `-` for stdin).
    Input { path: String, msg: String },
    /// Bad command-line usage that clap could not catch (conflicting flags...).
    Usage(String),
    /// An operating-system I/O failure while reading or writing `path`.
    Io { path: String, err: std::io::Error },
    /// Anything else (memory budget, internal limits).
    Other(String),
    /// The caller asked the run to stop (a progress callback returned
    /// `false`, Ctrl-C in Python). Exit code 130, as for SIGINT.
    Interrupted(String),
}

/// The crate's result type.
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// A bad-input error about `path`.
    pub fn input(path: impl AsRef<Path>, msg: impl Into<String>) -> Self {
        Error::Input {
            path: path.as_ref().display().to_string(),
            msg: msg.into(),
        }
    }

    /// An I/O error while working on `path`.
    pub fn io(path: impl AsRef<Path>, err: std::io::Error) -> Self {
        Error::Io {
            path: path.as_ref().display().to_string(),
            err,
        }
    }

    /// The process exit code this error maps to (architecture §1).
    pub fn exit_code(&self) -> i32 {
        match self {
            Error::Input { .. } | Error::Usage(_) => 2,
            Error::Io { .. } | Error::Other(_) => 1,
            Error::Interrupted(_) => 130,
        }
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Input { path, msg } => write!(f, "{path}: {msg}"),
            Error::Usage(msg) => write!(f, "{msg}"),
            Error::Io { path, err } => write!(f, "{path}: {err}"),
            Error::Other(msg) | Error::Interrupted(msg) => write!(f, "{msg}"),
        }
    }
}

impl std::error::Error for Error {}
