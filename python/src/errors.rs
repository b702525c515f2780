//! Rust errors as Python exceptions, with the Rust message.
//!
//! Bad input (shapes, dimensions, NaN, settings, corrupt model files) raises `ValueError`;
//! a file that cannot be read or written raises `OSError`; a numerical failure of a valid
//! input (a diverged training, a failed solve) raises `RuntimeError`.

use diffeo_ds::DsError;
use pyo3::PyErr;
use pyo3::exceptions::{PyOSError, PyRuntimeError, PyValueError};

/// A `diffeo-ds` error as the matching Python exception.
pub fn ds(e: DsError) -> PyErr {
    ds_with_message(&e, e.to_string())
}

/// The exception class of `e` carrying `msg`.
fn ds_with_message(e: &DsError, msg: String) -> PyErr {
    match e {
        DsError::Io { .. } => PyOSError::new_err(msg),
        DsError::Solver(_) | DsError::SingularJacobian { .. } | DsError::Diverged { .. } => {
            PyRuntimeError::new_err(msg)
        }
        _ => PyValueError::new_err(msg),
    }
}

/// An error of the `odemorph` pipeline (with its context chain) as a Python exception,
/// classified by the `diffeo-ds` or `lasa-data` error at its root.
pub fn pipeline(e: anyhow::Error) -> PyErr {
    let msg = format!("{e:#}");
    for cause in e.chain() {
        if let Some(d) = cause.downcast_ref::<DsError>() {
            return ds_with_message(d, msg);
        }
        if let Some(lasa_data::LasaError::Io { .. }) = cause.downcast_ref() {
            return PyOSError::new_err(msg);
        }
    }
    PyValueError::new_err(msg)
}

/// Any other error of bad input as `ValueError`.
pub fn value(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}
