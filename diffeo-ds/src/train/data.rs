//! Training data: demonstration pairs (xₖ, ẋₖ) grouped into demonstrations with their sampling
//! intervals, and the row subsets that minibatches and the rollout monitor take of them.

use crate::DsError;
use crate::flow::check_batch;

/// Demonstration pairs (xₖ, ẋₖ), n × d row-major each, grouped into demonstrations (contiguous
/// runs of rows in time order, each with its sampling interval when known).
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
    pub fn new(dim: usize, positions: Vec<f64>, velocities: Vec<f64>) -> Result<Self, DsError> {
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
    pub fn from_demos(dim: usize, demos: &[(&[f64], &[f64], f64)]) -> Result<Self, DsError> {
        let rows: Vec<(&[f64], &[f64], Option<f64>)> =
            demos.iter().map(|&(p, v, dt)| (p, v, Some(dt))).collect();
        Self::from_rows(dim, &rows)
    }

    /// [`TrainingData::from_demos`] with an optional sampling interval per demonstration.
    pub(crate) fn from_rows(
        dim: usize,
        demos: &[(&[f64], &[f64], Option<f64>)],
    ) -> Result<Self, DsError> {
        let (mut positions, mut velocities, mut spans) = (Vec::new(), Vec::new(), Vec::new());
        for (i, (p, v, dt)) in demos.iter().enumerate() {
            if dim == 0 || p.is_empty() || !p.len().is_multiple_of(dim) {
                return Err(DsError::InvalidConfig(format!(
                    "demonstration {i} holds no whole rows of dimension {dim}"
                )));
            }
            if v.len() != p.len() {
                return Err(DsError::DimensionMismatch {
                    what: "velocities of a demonstration (as many as positions)",
                    expected: p.len(),
                    got: v.len(),
                });
            }
            if let Some(dt) = dt
                && !(dt.is_finite() && *dt > 0.0)
            {
                return Err(DsError::InvalidConfig(format!(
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
    ) -> Result<Self, DsError> {
        if dim == 0 {
            return Err(DsError::InvalidConfig(
                "dimension must be at least 1".into(),
            ));
        }
        check_batch(&positions, dim)?;
        if velocities.len() != positions.len() {
            return Err(DsError::DimensionMismatch {
                what: "velocities (as many as positions)",
                expected: positions.len(),
                got: velocities.len(),
            });
        }
        if positions.is_empty() {
            return Err(DsError::InvalidConfig(
                "training data holds no pairs".into(),
            ));
        }
        if !positions.iter().chain(&velocities).all(|v| v.is_finite()) {
            return Err(DsError::NonFinite {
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
    /// [`DsError::InvalidConfig`] if `n < 2` or a demonstration has fewer than `n` pairs.
    pub fn subsample_to(&self, n: usize) -> Result<Self, DsError> {
        if n < 2 {
            return Err(DsError::InvalidConfig(format!(
                "need at least 2 points per demonstration, asked for {n}"
            )));
        }
        let mut picked = Vec::with_capacity(self.demos.len());
        for (i, span) in self.demos.iter().enumerate() {
            if span.len < n {
                return Err(DsError::InvalidConfig(format!(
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
    pub(crate) fn starts<'a>(&self, spans: impl IntoIterator<Item = &'a DemoSpan>) -> Vec<f64> {
        spans
            .into_iter()
            .flat_map(|s| self.demo_positions(s)[..self.dim].iter().copied())
            .collect()
    }

    /// The rows `rows` as new data (one group, no sampling interval).
    pub(super) fn subset(&self, rows: &[usize]) -> Self {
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

    pub(super) fn gather(&self, rows: &[usize]) -> (Vec<f64>, Vec<f64>) {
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
    pub(crate) fn stratified_rows(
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
