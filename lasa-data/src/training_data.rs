//! Training data: demonstration pairs (xₖ, ẋₖ) grouped into demonstrations with their sampling
//! intervals, and the row subsets that minibatches and monitors take of them. The one data type
//! of every model trained with `neural_field::trainer` (the ODE-driven DS and SDS-EF alike).

/// Why training data could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum DataError {
    /// Lengths that do not fit together.
    #[error("{what}: expected length {expected}, got {got}")]
    DimensionMismatch {
        /// What was being checked.
        what: &'static str,
        /// The length needed.
        expected: usize,
        /// The length given.
        got: usize,
    },
    /// A NaN or infinite value.
    #[error("non-finite value in {what}")]
    NonFinite {
        /// Where.
        what: &'static str,
    },
    /// Anything else out of range: no pairs, a bad `dt`, a bad subsample size.
    #[error("{0}")]
    Invalid(String),
}

/// Demonstration pairs (xₖ, ẋₖ), n × d row-major each, grouped into demonstrations (contiguous
/// runs of rows in time order, each with its sampling interval when known).
///
/// ```
/// use lasa_data::TrainingData;
/// // Two demonstrations in ℝ² sampled every 0.1 s.
/// let (a, b) = ([0.0, 0.0, 1.0, 0.0, 2.0, 0.0], [5.0, 5.0, 5.0, 6.0]);
/// let data = TrainingData::from_demos(2, &[(&a, &a, 0.1), (&b, &b, 0.1)])?;
/// assert_eq!((data.len(), data.demos().len()), (5, 2));
/// assert_eq!(data.mean_endpoint(), vec![3.5, 3.0]);
/// # Ok::<(), lasa_data::DataError>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct TrainingData {
    dim: usize,
    positions: Vec<f64>,
    velocities: Vec<f64>,
    demos: Vec<DemoSpan>,
}

/// One demonstration inside [`TrainingData`]: rows `start..start + len`, sampled every `dt`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DemoSpan {
    /// First row.
    pub start: usize,
    /// Number of rows.
    pub len: usize,
    /// Sampling interval in seconds, if known (needed to roll out from the demonstration).
    pub dt: Option<f64>,
}

impl TrainingData {
    /// Pairs from row-major positions and velocities of dimension `dim`, as one group with no
    /// known sampling interval.
    ///
    /// # Errors
    /// Lengths that differ or are not a multiple of `dim`, no pairs, or non-finite values.
    pub fn new(dim: usize, positions: Vec<f64>, velocities: Vec<f64>) -> Result<Self, DataError> {
        let n = positions.len().checked_div(dim).unwrap_or(0);
        Self::with_spans(
            dim,
            positions,
            velocities,
            vec![DemoSpan {
                start: 0,
                len: n,
                dt: None,
            }],
        )
    }

    /// Pairs from demonstrations in time order: `(positions, velocities, dt)` each, row-major
    /// of dimension `dim`. Stratified minibatches and rollout monitoring use the grouping.
    ///
    /// # Errors
    /// As [`TrainingData::new`]; a demonstration with no rows or a non-positive `dt`.
    pub fn from_demos(dim: usize, demos: &[(&[f64], &[f64], f64)]) -> Result<Self, DataError> {
        let rows: Vec<(&[f64], &[f64], Option<f64>)> =
            demos.iter().map(|&(p, v, dt)| (p, v, Some(dt))).collect();
        Self::from_rows(dim, &rows)
    }

    /// [`TrainingData::from_demos`] with an optional sampling interval per demonstration (one
    /// without cannot be rolled out from).
    ///
    /// # Errors
    /// As [`TrainingData::from_demos`].
    pub fn from_rows(
        dim: usize,
        demos: &[(&[f64], &[f64], Option<f64>)],
    ) -> Result<Self, DataError> {
        let (mut positions, mut velocities, mut spans) = (Vec::new(), Vec::new(), Vec::new());
        for (i, (p, v, dt)) in demos.iter().enumerate() {
            if dim == 0 || p.is_empty() || !p.len().is_multiple_of(dim) {
                return Err(DataError::Invalid(format!(
                    "demonstration {i} holds no whole rows of dimension {dim}"
                )));
            }
            if v.len() != p.len() {
                return Err(DataError::DimensionMismatch {
                    what: "velocities of a demonstration (as many as positions)",
                    expected: p.len(),
                    got: v.len(),
                });
            }
            if let Some(dt) = dt
                && !(dt.is_finite() && *dt > 0.0)
            {
                return Err(DataError::Invalid(format!(
                    "demonstration {i}: dt must be positive, got {dt}"
                )));
            }
            spans.push(DemoSpan {
                start: positions.len() / dim,
                len: p.len() / dim,
                dt: *dt,
            });
            positions.extend_from_slice(p);
            velocities.extend_from_slice(v);
        }
        Self::with_spans(dim, positions, velocities, spans)
    }

    fn with_spans(
        dim: usize,
        positions: Vec<f64>,
        velocities: Vec<f64>,
        demos: Vec<DemoSpan>,
    ) -> Result<Self, DataError> {
        if dim == 0 {
            return Err(DataError::Invalid("dimension must be at least 1".into()));
        }
        if !positions.len().is_multiple_of(dim) {
            return Err(DataError::DimensionMismatch {
                what: "positions (a multiple of the dimension)",
                expected: positions.len().div_ceil(dim) * dim,
                got: positions.len(),
            });
        }
        if velocities.len() != positions.len() {
            return Err(DataError::DimensionMismatch {
                what: "velocities (as many as positions)",
                expected: positions.len(),
                got: velocities.len(),
            });
        }
        if positions.is_empty() {
            return Err(DataError::Invalid("training data holds no pairs".into()));
        }
        if !positions.iter().chain(&velocities).all(|v| v.is_finite()) {
            return Err(DataError::NonFinite {
                what: "training data",
            });
        }
        Ok(Self {
            dim,
            positions,
            velocities,
            demos,
        })
    }

    /// Dimension d.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Number of pairs.
    pub fn len(&self) -> usize {
        self.positions.len() / self.dim
    }

    /// Always false (construction rejects empty data).
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }

    /// Positions, n × d row-major.
    pub fn positions(&self) -> &[f64] {
        &self.positions
    }

    /// Velocities, n × d row-major.
    pub fn velocities(&self) -> &[f64] {
        &self.velocities
    }

    /// The demonstrations (a single span for data built with [`TrainingData::new`]).
    pub fn demos(&self) -> &[DemoSpan] {
        &self.demos
    }

    /// Rows `span.start..span.start + span.len` of the positions.
    pub fn demo_positions(&self, span: &DemoSpan) -> &[f64] {
        &self.positions[span.start * self.dim..(span.start + span.len) * self.dim]
    }

    /// The mean of the demonstrations' last positions (the usual target x*).
    pub fn mean_endpoint(&self) -> Vec<f64> {
        let d = self.dim;
        let mut sum = vec![0.0; d];
        for span in &self.demos {
            let last = &self.demo_positions(span)[(span.len - 1) * d..];
            sum.iter_mut().zip(last).for_each(|(s, x)| *s += x);
        }
        let n = self.demos.len() as f64;
        sum.iter_mut().for_each(|s| *s /= n);
        sum
    }

    /// `n` evenly spread pairs of each demonstration, always including the first and the
    /// last: row round(i (T − 1) / (n − 1)) for i = 0..n, the rule of LASA's
    /// `ShapeData::subsample_to`. A demonstration's dt is multiplied by (T − 1)/(n − 1).
    ///
    /// # Errors
    /// [`DataError::Invalid`] if `n < 2` or a demonstration has fewer than `n` pairs.
    pub fn subsample_to(&self, n: usize) -> Result<Self, DataError> {
        if n < 2 {
            return Err(DataError::Invalid(format!(
                "need at least 2 points per demonstration, asked for {n}"
            )));
        }
        let mut picked = Vec::with_capacity(self.demos.len());
        for (i, span) in self.demos.iter().enumerate() {
            if span.len < n {
                return Err(DataError::Invalid(format!(
                    "demonstration {i} has {} samples, fewer than the {n} requested",
                    span.len
                )));
            }
            let last = span.len - 1;
            let rows: Vec<usize> = (0..n)
                .map(|k| span.start + (k * last + (n - 1) / 2) / (n - 1))
                .collect();
            let (p, v) = self.gather(&rows);
            let dt = span.dt.map(|dt| dt * (last as f64 / (n - 1) as f64));
            picked.push((p, v, dt));
        }
        let refs: Vec<(&[f64], &[f64], Option<f64>)> = picked
            .iter()
            .map(|(p, v, dt)| (p.as_slice(), v.as_slice(), *dt))
            .collect();
        Self::from_rows(self.dim, &refs)
    }

    /// The first position of each of `spans`, row-major (the rollout starts).
    pub fn starts<'a>(&self, spans: impl IntoIterator<Item = &'a DemoSpan>) -> Vec<f64> {
        spans
            .into_iter()
            .flat_map(|s| self.demo_positions(s)[..self.dim].iter().copied())
            .collect()
    }

    /// The rows `rows` as new data (one group, no sampling interval).
    ///
    /// # Panics
    /// If a row is out of range.
    pub fn subset(&self, rows: &[usize]) -> Self {
        let (positions, velocities) = self.gather(rows);
        Self {
            dim: self.dim,
            positions,
            velocities,
            demos: vec![DemoSpan {
                start: 0,
                len: rows.len(),
                dt: None,
            }],
        }
    }

    /// The positions and velocities of `rows`, row-major.
    ///
    /// # Panics
    /// If a row is out of range.
    pub fn gather(&self, rows: &[usize]) -> (Vec<f64>, Vec<f64>) {
        let d = self.dim;
        let pick = |src: &[f64]| {
            rows.iter()
                .flat_map(|&r| src[r * d..(r + 1) * d].iter().copied())
                .collect()
        };
        (pick(&self.positions), pick(&self.velocities))
    }

    /// Every demonstration's rows at a stride of ⌊len / per_demo⌋ (at least 1) from `offset(span,
    /// stride)`: `per_demo` evenly spread rows per demonstration (all of a shorter one).
    pub fn stratified_rows(
        &self,
        per_demo: usize,
        mut offset: impl FnMut(usize) -> usize,
    ) -> Vec<usize> {
        let mut rows = Vec::new();
        for span in &self.demos {
            let take = per_demo.min(span.len);
            let stride = (span.len / take).max(1);
            let o = offset(stride).min(span.len - 1 - (take - 1) * stride);
            rows.extend((0..take).map(|i| span.start + o + i * stride));
        }
        rows
    }
}

/// One demonstration as arrays: positions and velocities (T × d each) and, when known, the
/// sampling interval.
#[cfg(feature = "ndarray")]
pub type DemoArrays<'a> = (
    ndarray::ArrayView2<'a, f64>,
    ndarray::ArrayView2<'a, f64>,
    Option<f64>,
);

/// The rows of an N × `d` array as one row-major slice: borrowed when the array is in standard
/// layout, copied once otherwise.
///
/// # Errors
/// [`DataError::DimensionMismatch`] (naming `what`) if the array does not have `d` columns.
#[cfg(feature = "ndarray")]
pub fn row_major<'a>(
    a: &ndarray::ArrayView2<'a, f64>,
    d: usize,
    what: &'static str,
) -> Result<std::borrow::Cow<'a, [f64]>, DataError> {
    if a.ncols() != d {
        return Err(DataError::DimensionMismatch {
            what,
            expected: d,
            got: a.ncols(),
        });
    }
    Ok(match a.to_slice() {
        Some(s) => std::borrow::Cow::Borrowed(s),
        None => std::borrow::Cow::Owned(a.iter().copied().collect()),
    })
}

#[cfg(feature = "ndarray")]
impl TrainingData {
    /// Pairs from demonstrations given as T × d arrays, as [`TrainingData::from_rows`] (a
    /// demonstration without a sampling interval cannot be rolled out from). Arrays in standard
    /// layout are read in place, others copied once.
    ///
    /// # Errors
    /// Arrays of different column counts or shapes; as [`TrainingData::from_demos`].
    pub fn from_arrays(demos: &[DemoArrays<'_>]) -> Result<Self, DataError> {
        let d = demos.first().map_or(0, |(p, _, _)| p.ncols());
        let mut flat = Vec::with_capacity(demos.len());
        for (p, v, dt) in demos {
            if v.dim() != p.dim() {
                return Err(DataError::DimensionMismatch {
                    what: "velocities (the positions' shape)",
                    expected: p.len(),
                    got: v.len(),
                });
            }
            flat.push((
                row_major(p, d, "positions (columns)")?,
                row_major(v, d, "velocities (columns)")?,
                *dt,
            ));
        }
        let refs: Vec<(&[f64], &[f64], Option<f64>)> = flat
            .iter()
            .map(|(p, v, dt)| (p.as_ref(), v.as_ref(), *dt))
            .collect();
        Self::from_rows(d, &refs)
    }

    /// The positions as an N × d view.
    pub fn positions_array(&self) -> ndarray::ArrayView2<'_, f64> {
        self.view(self.positions())
    }

    /// The velocities as an N × d view.
    pub fn velocities_array(&self) -> ndarray::ArrayView2<'_, f64> {
        self.view(self.velocities())
    }

    fn view<'a>(&self, values: &'a [f64]) -> ndarray::ArrayView2<'a, f64> {
        ndarray::ArrayView2::from_shape((self.len(), self.dim()), values)
            .expect("construction keeps len × dim values")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn demos(lens: &[usize]) -> TrainingData {
        let flat: Vec<(Vec<f64>, Vec<f64>)> = lens
            .iter()
            .map(|&n| {
                let p: Vec<f64> = (0..2 * n).map(|i| i as f64 * 1e-3).collect();
                (p.clone(), p)
            })
            .collect();
        let refs: Vec<(&[f64], &[f64], f64)> = flat
            .iter()
            .map(|(p, v)| (p.as_slice(), v.as_slice(), 0.01))
            .collect();
        TrainingData::from_demos(2, &refs).unwrap()
    }

    #[test]
    fn stratified_draws_take_per_demo_rows_at_one_stride_from_each_demonstration() {
        let data = demos(&[1000, 1000, 37]);
        for offset in [0, 5, 32] {
            let rows = data.stratified_rows(30, |stride| offset.min(stride - 1));
            // 30 + 30 from the long demonstrations, and all 30 of 37 (stride 1) from the last.
            assert_eq!(rows.len(), 90);
            let first: Vec<usize> = rows[..30].to_vec();
            assert!(first.windows(2).all(|w| w[1] - w[0] == 33), "{first:?}");
            assert_eq!(first[0], offset);
            assert!(rows[30..60].iter().all(|&r| (1000..2000).contains(&r)));
            assert!(rows[60..].iter().all(|&r| (2000..2037).contains(&r)));
        }
        // A demonstration shorter than the draw gives all its rows.
        assert_eq!(
            demos(&[12]).stratified_rows(30, |_| 0),
            (0..12).collect::<Vec<_>>()
        );
    }

    #[test]
    fn malformed_data_is_a_typed_error() {
        let p = [0.0, 1.0, 2.0, 3.0];
        assert!(matches!(
            TrainingData::new(2, p.to_vec(), p[..2].to_vec()),
            Err(DataError::DimensionMismatch { .. })
        ));
        assert!(matches!(
            TrainingData::new(3, p.to_vec(), p.to_vec()),
            Err(DataError::DimensionMismatch { .. })
        ));
        assert!(matches!(
            TrainingData::new(2, vec![0.0, f64::NAN], vec![0.0, 0.0]),
            Err(DataError::NonFinite { .. })
        ));
        assert!(matches!(
            TrainingData::from_demos(2, &[]),
            Err(DataError::Invalid(_))
        ));
        assert!(matches!(
            TrainingData::from_demos(2, &[(&p, &p, 0.0)]),
            Err(DataError::Invalid(_))
        ));
        let data = TrainingData::from_demos(2, &[(&p, &p, 0.1)]).unwrap();
        assert!(matches!(data.subsample_to(3), Err(DataError::Invalid(_))));
        assert_eq!(data.subsample_to(2).unwrap(), data);
    }
}
