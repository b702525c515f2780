//! The crate's error type.

use lasa_data::DataError;
use neural_field::TapeError;

/// What went wrong fitting or running a baseline.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum BaselineError {
    /// A demonstration is unusable (wrong length, too short, non-finite values, bad dt).
    #[error("demonstration {demo}: {problem}")]
    InvalidDemo {
        /// 0-based index of the demonstration.
        demo: usize,
        /// What is wrong with it.
        problem: String,
    },
    /// An argument other than a demonstration is out of range (a start point, dt, …).
    #[error("invalid argument: {0}")]
    InvalidArgument(String),
    /// A configuration field is out of range.
    #[error("invalid configuration: {0}")]
    InvalidConfig(String),
    /// A numerical failure (a singular Jacobian, a non-finite state).
    #[error("numerical failure: {0}")]
    Numerical(String),
    /// Training data could not be built.
    #[error(transparent)]
    Data(#[from] DataError),
    /// A tape operation failed (e.g. a singular per-row Jacobian in `rows_solve`).
    #[error(transparent)]
    Tape(#[from] TapeError),
}
