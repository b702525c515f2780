//! The crate's error type.

use std::path::PathBuf;

use crate::shape::ParseShapeError;

/// Everything that can go wrong reading or preprocessing LASA data.
///
/// File errors name the file (`path`) and say what was wrong with it.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LasaError {
    /// The file could not be read (missing, unreadable, …).
    #[error("cannot read {}", path.display())]
    Io {
        /// The file that was being read.
        path: PathBuf,
        /// The underlying I/O error (the [`source`](std::error::Error::source), not repeated
        /// in the message).
        #[source]
        source: std::io::Error,
    },
    /// The bytes are not a MAT v5 (level 5 / "v7") file: bad header, bad element tags,
    /// truncated elements or a corrupt compressed stream.
    #[error("{} is not a valid MAT v5 file: {problem}", path.display())]
    NotMat5 {
        /// The file that was being read.
        path: PathBuf,
        /// What was wrong.
        problem: String,
    },
    /// The file is a MAT v5 file, but its variables are not laid out as a LASA file
    /// (a 1×1 `dt` and a cell `demos` of structs with `pos`, `t`, `vel`, `acc`, `dt`).
    #[error("{} does not hold LASA data: {problem}", path.display())]
    Layout {
        /// The file that was being read.
        path: PathBuf,
        /// What was missing or malformed.
        problem: String,
    },
    /// A shape name did not parse.
    #[error(transparent)]
    UnknownShape(#[from] ParseShapeError),
    /// A preprocessing parameter is out of range (e.g. subsampling step 0, a demo index past
    /// the end, a split that leaves no training demonstration).
    #[error("invalid argument: {0}")]
    InvalidArgument(String),
    /// The data cannot be normalised (all positions at the origin, or non-finite values).
    #[error("cannot normalise {shape}: {problem}")]
    Degenerate {
        /// The shape whose data is degenerate.
        shape: crate::Shape,
        /// What was wrong.
        problem: String,
    },
}
