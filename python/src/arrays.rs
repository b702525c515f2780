//! numpy in: any array-like of real numbers becomes a C-contiguous float64 array (copied only
//! when its dtype or layout is not already that); anything else raises `ValueError`.

use numpy::{PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyAnyMethods;

/// `obj` as a C-contiguous float64 array of `ndim` dimensions in `allowed`.
///
/// # Errors
/// `ValueError` naming `what` for a non-numeric or complex dtype, a ragged list, or another
/// number of dimensions.
pub fn float_array<'py>(
    obj: &Bound<'py, PyAny>,
    what: &str,
    allowed: &[usize],
) -> PyResult<PyReadonlyArrayDyn<'py, f64>> {
    let py = obj.py();
    let np = py.import("numpy")?;
    let raw = np
        .call_method1("asarray", (obj,))
        .map_err(|e| PyValueError::new_err(format!("{what}: not an array of numbers ({e})")))?;
    let dtype = raw.getattr("dtype")?;
    let kind: String = dtype.getattr("kind")?.extract()?;
    if !matches!(kind.as_str(), "b" | "i" | "u" | "f") {
        return Err(PyValueError::new_err(format!(
            "{what}: expected real numbers, got dtype {}",
            dtype.str()?
        )));
    }
    let arr = np
        .call_method1("ascontiguousarray", (raw, "float64"))?
        .cast_into::<PyArrayDyn<f64>>()?;
    if !allowed.contains(&arr.ndim()) {
        let want: Vec<String> = allowed.iter().map(|n| format!("{n}-D")).collect();
        return Err(PyValueError::new_err(format!(
            "{what}: expected a {} array, got shape {:?}",
            want.join(" or "),
            arr.shape()
        )));
    }
    Ok(arr.readonly())
}

/// Points as an N × d view: a 2-D array, or one point as a 1-D array (`single` is then true).
pub struct Points<'py> {
    /// The array (1-D or 2-D, C-contiguous float64).
    pub array: PyReadonlyArrayDyn<'py, f64>,
    /// True if the input was one 1-D point.
    pub single: bool,
}

impl<'py> Points<'py> {
    /// Reads `obj` as one point (1-D) or a batch (2-D).
    ///
    /// # Errors
    /// As [`float_array`].
    pub fn new(obj: &Bound<'py, PyAny>, what: &str) -> PyResult<Self> {
        let array = float_array(obj, what, &[1, 2])?;
        let single = array.ndim() == 1;
        Ok(Self { array, single })
    }

    /// The N × d view (1 × d for a single point), without a copy.
    pub fn view(&self) -> ndarray::ArrayView2<'_, f64> {
        let a = self.array.as_array();
        let shape = a.shape().to_vec();
        let (n, d) = if self.single {
            (1, shape[0])
        } else {
            (shape[0], shape[1])
        };
        a.into_shape_with_order((n, d))
            .expect("a C-contiguous 1-D or 2-D array reshapes to N × d")
    }
}

/// A 2-D float64 array as an N × d view of a C-contiguous array.
///
/// # Errors
/// As [`float_array`].
pub fn matrix<'py>(obj: &Bound<'py, PyAny>, what: &str) -> PyResult<PyReadonlyArrayDyn<'py, f64>> {
    float_array(obj, what, &[2])
}

/// The 2-D view of an array that [`matrix`] returned.
pub fn view2<'a>(a: &'a PyReadonlyArrayDyn<'_, f64>) -> ndarray::ArrayView2<'a, f64> {
    a.as_array()
        .into_dimensionality()
        .expect("matrix() checked two dimensions")
}
