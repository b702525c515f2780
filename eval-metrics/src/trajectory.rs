//! A borrowed trajectory: `T` points of dimension `d`, stored row-major.

use crate::error::{MetricError, Which};

/// A borrowed trajectory of `len()` points in ℝ^`dim()`, stored row-major
/// (`[x0_0, …, x0_{d-1}, x1_0, …]`, a `T × d` matrix).
///
/// Build one from a flat buffer with [`TrajectoryRef::new`], or convert from a slice of
/// fixed-size points (`&[[f64; D]]`, `&Vec<[f64; D]>`) with `.into()`; every metric takes
/// `impl Into<TrajectoryRef>`.
///
/// ```
/// use eval_metrics::TrajectoryRef;
/// let flat = [0.0, 0.0, 0.0, 1.0, 2.0, 3.0]; // two 3-D points
/// let t = TrajectoryRef::new(&flat, 3).unwrap();
/// assert_eq!((t.len(), t.dim()), (2, 3));
/// assert_eq!(t.point(1), &[1.0, 2.0, 3.0]);
/// let pts = [[0.0, 1.0], [2.0, 3.0]];
/// let u: TrajectoryRef = (&pts[..]).into();
/// assert_eq!(u.point(1), &[2.0, 3.0]);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrajectoryRef<'a> {
    data: &'a [f64],
    dim: usize,
}

impl<'a> TrajectoryRef<'a> {
    /// Views `data` as points of dimension `dim`.
    ///
    /// # Errors
    /// [`MetricError::BadShape`] if `dim == 0` or `data.len()` is not a multiple of `dim`.
    pub fn new(data: &'a [f64], dim: usize) -> Result<Self, MetricError> {
        if dim == 0 || !data.len().is_multiple_of(dim) {
            return Err(MetricError::BadShape {
                len: data.len(),
                dim,
            });
        }
        Ok(Self { data, dim })
    }

    /// Views an N × d ndarray view in standard (row-major) layout, without copying.
    ///
    /// ```
    /// let a = ndarray::array![[0.0, 0.0], [1.0, 2.0]];
    /// let t = eval_metrics::TrajectoryRef::from_view(a.view()).unwrap();
    /// assert_eq!(t.point(1), &[1.0, 2.0]);
    /// assert!(eval_metrics::TrajectoryRef::from_view(a.t()).is_err()); // column-major
    /// ```
    ///
    /// # Errors
    /// [`MetricError::NotRowMajor`] for any other layout (`as_standard_layout` copies into
    /// one); [`MetricError::BadShape`] for zero columns.
    #[cfg(feature = "ndarray")]
    pub fn from_view(view: ndarray::ArrayView2<'a, f64>) -> Result<Self, MetricError> {
        let dim = view.ncols();
        let data = view.to_slice().ok_or(MetricError::NotRowMajor)?;
        Self::new(data, dim)
    }

    /// Number of points `T`.
    pub fn len(&self) -> usize {
        self.data.len().checked_div(self.dim).unwrap_or(0)
    }

    /// `true` if there is no point.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// Dimension `d` of each point.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The row-major buffer.
    pub fn as_flat(&self) -> &'a [f64] {
        self.data
    }

    /// Point `i`.
    ///
    /// # Panics
    /// If `i >= self.len()`.
    #[track_caller]
    pub fn point(&self, i: usize) -> &'a [f64] {
        assert!(
            i < self.len(),
            "point {i} out of range (len {})",
            self.len()
        );
        &self.data[i * self.dim..(i + 1) * self.dim]
    }

    /// Iterator over the points.
    pub fn points(&self) -> std::slice::ChunksExact<'a, f64> {
        self.data.chunks_exact(self.dim.max(1))
    }

    /// Checks that the trajectory is non-empty and finite.
    pub(crate) fn check(&self, which: Which) -> Result<(), MetricError> {
        if self.is_empty() {
            return Err(MetricError::Empty(which));
        }
        match self.points().position(|p| p.iter().any(|v| !v.is_finite())) {
            Some(index) => Err(MetricError::NonFinite { which, index }),
            None => Ok(()),
        }
    }
}

impl<'a, const D: usize> From<&'a [[f64; D]]> for TrajectoryRef<'a> {
    /// Views fixed-size points. `D = 0` gives a trajectory that every metric rejects with
    /// [`MetricError::BadShape`].
    fn from(points: &'a [[f64; D]]) -> Self {
        Self {
            data: points.as_flattened(),
            dim: D,
        }
    }
}

impl<'a, const D: usize> From<&'a Vec<[f64; D]>> for TrajectoryRef<'a> {
    fn from(points: &'a Vec<[f64; D]>) -> Self {
        points.as_slice().into()
    }
}

impl<'a, const D: usize, const N: usize> From<&'a [[f64; D]; N]> for TrajectoryRef<'a> {
    fn from(points: &'a [[f64; D]; N]) -> Self {
        points.as_slice().into()
    }
}

/// Validates a pair of trajectories: shapes, dimensions, non-empty, finite, and equal lengths
/// when `aligned`.
pub(crate) fn check_pair(
    reference: &TrajectoryRef<'_>,
    estimate: &TrajectoryRef<'_>,
    aligned: bool,
) -> Result<(), MetricError> {
    for t in [reference, estimate] {
        if t.dim == 0 {
            return Err(MetricError::BadShape {
                len: t.data.len(),
                dim: 0,
            });
        }
    }
    if reference.dim != estimate.dim {
        return Err(MetricError::DimensionMismatch {
            reference: reference.dim,
            estimate: estimate.dim,
        });
    }
    reference.check(Which::Reference)?;
    estimate.check(Which::Estimate)?;
    if aligned && reference.len() != estimate.len() {
        return Err(MetricError::LengthMismatch {
            reference: reference.len(),
            estimate: estimate.len(),
        });
    }
    Ok(())
}

/// Euclidean distance between two points of equal dimension.
pub(crate) fn distance(a: &[f64], b: &[f64]) -> f64 {
    squared_distance(a, b).sqrt()
}

/// Squared Euclidean distance between two points of equal dimension.
pub(crate) fn squared_distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}
