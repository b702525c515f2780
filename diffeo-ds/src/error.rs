//! The crate's error type.

use std::path::PathBuf;

use ode_solvers::SolveError;
use thiserror::Error;

/// Everything that can go wrong in `diffeo-ds`: bad input, numerical failures, file problems.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum DsError {
    /// A vector or matrix had the wrong length for the model's dimension.
    #[error("{what}: expected length {expected}, got {got}")]
    DimensionMismatch {
        /// What was being checked.
        what: &'static str,
        /// The length the model needs.
        expected: usize,
        /// The length that was given.
        got: usize,
    },
    /// An input or a computed quantity was NaN or infinite.
    #[error("non-finite value in {what}")]
    NonFinite {
        /// Where the value appeared.
        what: &'static str,
    },
    /// The ODE solver failed (step size underflow, too many steps, non-finite state). The
    /// solver's error is the [`source`](std::error::Error::source), not repeated in the message.
    #[error("ODE solve failed")]
    Solver(#[from] SolveError),
    /// A Jacobian of the flow was singular (cannot happen for an exact flow; signals a
    /// numerically broken network or solver setting).
    #[error("the flow Jacobian at {what} is singular")]
    SingularJacobian {
        /// Where.
        what: &'static str,
    },
    /// A part of the system that training in `precision` does not support.
    #[error("{what} is not supported in {precision} training (train in f64)")]
    Unsupported {
        /// What is not supported.
        what: &'static str,
        /// The precision asked for.
        precision: crate::train::Precision,
    },
    /// A configuration value is out of range or inconsistent.
    #[error("invalid configuration: {0}")]
    InvalidConfig(String),
    /// Training produced non-finite losses or gradients too many times in a row.
    #[error(
        "training diverged at iteration {iteration}: {retries} consecutive non-finite steps \
         even after lowering the learning rate to {learning_rate:e}"
    )]
    Diverged {
        /// The iteration at which training gave up.
        iteration: usize,
        /// How many consecutive rollbacks were attempted.
        retries: usize,
        /// The learning rate at the last attempt.
        learning_rate: f64,
    },
    /// Reading or writing a model file failed.
    #[error("I/O error on {}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error (the [`source`](std::error::Error::source), not repeated in
        /// the message).
        #[source]
        source: std::io::Error,
    },
    /// A model file's numbers are not the ones that were saved: the checksum stored in it
    /// differs from the one computed from its contents (a damaged or edited file).
    #[error(
        "{}: checksum mismatch (stored {stored}, computed {computed}): the file was damaged or \
         edited after it was saved",
        path.display()
    )]
    ChecksumMismatch {
        /// The file.
        path: PathBuf,
        /// The checksum written in the file.
        stored: String,
        /// The checksum of the contents as read.
        computed: String,
    },
    /// A model file is not a valid model of this format and version.
    #[error("{}: {reason}", path.display())]
    ModelFile {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
}

impl From<lasa_data::DataError> for DsError {
    /// Bad training data, as the variant this crate uses for the same problem elsewhere.
    fn from(e: lasa_data::DataError) -> Self {
        use lasa_data::DataError;
        match e {
            DataError::DimensionMismatch {
                what,
                expected,
                got,
            } => Self::DimensionMismatch {
                what,
                expected,
                got,
            },
            DataError::NonFinite { what } => Self::NonFinite { what },
            other => Self::InvalidConfig(other.to_string()),
        }
    }
}
