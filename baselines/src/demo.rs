//! Row-major demonstrations as plain slices, and the trait both baselines implement.

use lasa_data::TrainingData;

use crate::error::BaselineError;

/// One demonstration: `T` samples in ℝᵈ, row-major (`positions[k * d + i]` is coordinate i of
/// sample k), the velocities in the same layout, and the sampling step.
#[derive(Clone, Copy, Debug)]
pub struct Demonstration<'a> {
    /// Positions, `T × d` row-major.
    pub positions: &'a [f64],
    /// Velocities, `T × d` row-major.
    pub velocities: &'a [f64],
    /// Time step between samples (> 0).
    pub dt: f64,
}

impl<'a> Demonstration<'a> {
    /// Bundles the slices (checked when a model is fitted).
    pub fn new(positions: &'a [f64], velocities: &'a [f64], dt: f64) -> Self {
        Self {
            positions,
            velocities,
            dt,
        }
    }

    /// Checks the layout for dimension `dim` and returns the number of samples `T`.
    ///
    /// # Errors
    /// [`BaselineError::InvalidDemo`] (tagged with `index`) if the lengths are not multiples of
    /// `dim` or differ, there are fewer than `min_len` samples, a value is not finite, or `dt` is
    /// not positive and finite.
    pub fn check(&self, dim: usize, index: usize, min_len: usize) -> Result<usize, BaselineError> {
        let bad = |problem: String| BaselineError::InvalidDemo {
            demo: index,
            problem,
        };
        if dim == 0 {
            return Err(BaselineError::InvalidArgument(
                "dimension must be at least 1".into(),
            ));
        }
        if !self.positions.len().is_multiple_of(dim) {
            return Err(bad(format!(
                "{} position values are not rows of {dim}",
                self.positions.len()
            )));
        }
        if self.velocities.len() != self.positions.len() {
            return Err(bad(format!(
                "{} velocity values for {} position values",
                self.velocities.len(),
                self.positions.len()
            )));
        }
        let t = self.positions.len() / dim;
        if t < min_len {
            return Err(bad(format!("{t} samples, at least {min_len} needed")));
        }
        if let Some(k) = self
            .positions
            .iter()
            .chain(self.velocities)
            .position(|v| !v.is_finite())
        {
            return Err(bad(format!("value {k} is not finite")));
        }
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return Err(bad(format!("dt = {} is not positive", self.dt)));
        }
        Ok(t)
    }

    /// Sample `k` (a slice of length `dim`).
    ///
    /// # Panics
    /// If `k` is out of range.
    #[track_caller]
    pub fn position(&self, k: usize, dim: usize) -> &'a [f64] {
        &self.positions[k * dim..(k + 1) * dim]
    }
}

/// The demonstrations as training data (their pairs concatenated in order, one span each).
///
/// ```
/// use baselines::{Demonstration, training_data};
/// let (x, v) = ([0.0, 1.0, 0.5, 0.5], [1.0, -1.0, 1.0, -1.0]);
/// let data = training_data(&[Demonstration::new(&x, &v, 0.1)], 2)?;
/// assert_eq!((data.len(), data.demos().len()), (2, 1));
/// # Ok::<(), baselines::BaselineError>(())
/// ```
///
/// # Errors
/// [`BaselineError::InvalidArgument`] if there is no demonstration,
/// [`BaselineError::InvalidDemo`] for a malformed one.
pub fn training_data(
    demos: &[Demonstration<'_>],
    dim: usize,
) -> Result<TrainingData, BaselineError> {
    if demos.is_empty() {
        return Err(BaselineError::InvalidArgument("no demonstrations".into()));
    }
    for (n, d) in demos.iter().enumerate() {
        d.check(dim, n, 1)?;
    }
    let rows: Vec<(&[f64], &[f64], f64)> = demos
        .iter()
        .map(|d| (d.positions, d.velocities, d.dt))
        .collect();
    Ok(TrainingData::from_demos(dim, &rows)?)
}

/// A learned motion that can be rolled out from a start point: the common interface of the
/// baselines for the LASA comparison.
///
/// The returned trajectory has `steps + 1` rows (row 0 is `start`), row-major `(steps + 1) × d`,
/// with row k the state at time k·dt.
///
/// What "rollout" means differs by method, and the comparison must say so:
/// - a [`crate::Dmp`] is **time-indexed**: it replays its phase variable over the duration of
///   the demonstration it was fitted to, from `start` to that demonstration's goal
///   (re-targeted to the new start); `dt · steps` should equal that duration;
/// - [`crate::SdsEf`] is a **state-feedback field** ẋ = f(x), integrated with explicit Euler
///   x ← x + dt f(x), as the official release does.
pub trait MotionModel {
    /// State dimension d.
    fn dim(&self) -> usize;

    /// Rolls out `steps` steps of size `dt` from `start`.
    ///
    /// # Errors
    /// [`BaselineError::InvalidArgument`] for a start of the wrong length or with non-finite
    /// values, or a non-positive `dt`; [`BaselineError::Numerical`] if the state stops being
    /// finite.
    fn rollout(&self, start: &[f64], dt: f64, steps: usize) -> Result<Vec<f64>, BaselineError>;
}

/// Checks a rollout's start point and step.
pub(crate) fn check_rollout_args(dim: usize, start: &[f64], dt: f64) -> Result<(), BaselineError> {
    if start.len() != dim {
        return Err(BaselineError::InvalidArgument(format!(
            "start has {} values, the model's dimension is {dim}",
            start.len()
        )));
    }
    if start.iter().any(|v| !v.is_finite()) {
        return Err(BaselineError::InvalidArgument("start is not finite".into()));
    }
    if !(dt.is_finite() && dt > 0.0) {
        return Err(BaselineError::InvalidArgument(format!(
            "dt = {dt} is not positive"
        )));
    }
    Ok(())
}
