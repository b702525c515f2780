//! The crate's error type.

/// Which argument of a two-trajectory metric an error refers to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Which {
    /// The reference (demonstrated) trajectory x_r.
    Reference,
    /// The estimated (reproduced) trajectory x̂.
    Estimate,
}

/// Input a metric cannot be computed on.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum MetricError {
    /// A trajectory has no points (or a sample of values is empty).
    #[error("the {0:?} trajectory is empty")]
    Empty(Which),
    /// A flat buffer whose length is not a multiple of the dimension, or dimension 0.
    #[error("{len} values do not form points of dimension {dim}")]
    BadShape {
        /// Length of the flat buffer.
        len: usize,
        /// Requested dimension.
        dim: usize,
    },
    /// The two trajectories live in spaces of different dimension.
    #[error("dimension mismatch: reference has {reference}, estimate has {estimate}")]
    DimensionMismatch {
        /// Dimension of the reference.
        reference: usize,
        /// Dimension of the estimate.
        estimate: usize,
    },
    /// An index-aligned metric got trajectories of different lengths.
    #[error("length mismatch: reference has {reference} points, estimate has {estimate}")]
    LengthMismatch {
        /// Points in the reference.
        reference: usize,
        /// Points in the estimate.
        estimate: usize,
    },
    /// A coordinate is NaN or infinite.
    #[error("non-finite coordinate in point {index} of the {which:?} trajectory")]
    NonFinite {
        /// The trajectory holding it.
        which: Which,
        /// Index of the point.
        index: usize,
    },
    /// An array view whose rows are not contiguous and row-major (copy it to standard layout).
    #[error("the trajectory array is not in row-major (C) layout")]
    NotRowMajor,
    /// The swept error area is defined for planar (2-D) trajectories only.
    #[error("the swept error area needs 2-D points, got dimension {0}")]
    NotPlanar(usize),
    /// [`summarize`](crate::summarize) got no values.
    #[error("cannot summarise an empty sample")]
    EmptySample,
    /// [`summarize`](crate::summarize) got a NaN or infinite value.
    #[error("non-finite value at index {0} of the sample")]
    NonFiniteSample(usize),
}
