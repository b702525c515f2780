//! `odemorph.metrics`: eval-metrics on numpy arrays (T × d trajectories).

use eval_metrics::{MetricError, TrajectoryRef};
use pyo3::prelude::*;

use crate::arrays::{matrix, view2};
use crate::errors;

/// Both trajectories as `TrajectoryRef`s, then `metric` on them (GIL released).
fn on_pair<T: Send>(
    reference: &Bound<'_, PyAny>,
    estimate: &Bound<'_, PyAny>,
    metric: impl FnOnce(TrajectoryRef<'_>, TrajectoryRef<'_>) -> Result<T, MetricError> + Send,
) -> PyResult<T> {
    let (r, e) = (
        matrix(reference, "reference")?,
        matrix(estimate, "estimate")?,
    );
    let (r, e) = (view2(&r), view2(&e));
    reference
        .py()
        .detach(|| metric(TrajectoryRef::from_view(r)?, TrajectoryRef::from_view(e)?))
        .map_err(errors::value)
}

/// Mean squared error (1/T) Σ ‖r_t − e_t‖² of index-aligned T × d trajectories (paper eq. 14).
#[pyfunction]
fn mse(reference: &Bound<'_, PyAny>, estimate: &Bound<'_, PyAny>) -> PyResult<f64> {
    on_pair(reference, estimate, |r, e| eval_metrics::mse(r, e))
}

/// Swept error area (paper eq. 15) of index-aligned T × 2 trajectories: the areas of the
/// quadrilaterals between consecutive point pairs, summed and divided by T.
#[pyfunction]
fn sea(reference: &Bound<'_, PyAny>, estimate: &Bound<'_, PyAny>) -> PyResult<f64> {
    on_pair(reference, estimate, |r, e| {
        eval_metrics::swept_error_area(r, e)
    })
}

/// Dynamic time warping distance (Euclidean point cost, no window) between trajectories of
/// any lengths; divided by the warping path's length when `mean` is true (as `metrics.json`
/// reports it), else the total cost.
#[pyfunction]
#[pyo3(signature = (reference, estimate, *, mean = true))]
fn dtw(reference: &Bound<'_, PyAny>, estimate: &Bound<'_, PyAny>, mean: bool) -> PyResult<f64> {
    let d = on_pair(reference, estimate, |r, e| eval_metrics::dtw(r, e))?;
    Ok(if mean { d.mean() } else { d.total })
}

/// Discrete Fréchet distance between trajectories of any lengths.
#[pyfunction]
fn frechet(reference: &Bound<'_, PyAny>, estimate: &Bound<'_, PyAny>) -> PyResult<f64> {
    on_pair(reference, estimate, |r, e| {
        eval_metrics::discrete_frechet(r, e)
    })
}

/// Distance between the last points of two trajectories.
#[pyfunction]
fn endpoint_error(reference: &Bound<'_, PyAny>, estimate: &Bound<'_, PyAny>) -> PyResult<f64> {
    on_pair(reference, estimate, |r, e| {
        eval_metrics::endpoint_error(r, e)
    })
}

/// Adds the functions to the `metrics` submodule.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(mse, m)?)?;
    m.add_function(wrap_pyfunction!(sea, m)?)?;
    m.add_function(wrap_pyfunction!(dtw, m)?)?;
    m.add_function(wrap_pyfunction!(frechet, m)?)?;
    m.add_function(wrap_pyfunction!(endpoint_error, m)?)?;
    Ok(())
}
