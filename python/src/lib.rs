//! `odemorph._odemorph`: the native module of the `odemorph` Python package.
//!
//! A thin layer over the Rust crates: numpy arrays in and out through `ndarray` views, the
//! training pipeline and settings of the `odemorph` crate, errors as Python exceptions. Long
//! calls release the GIL; training checks for Ctrl-C between steps.

mod arrays;
mod bench;
mod control;
mod demos;
mod errors;
mod kin;
mod lasa;
mod metrics;
mod model;

use pyo3::prelude::*;

/// The native module; `odemorph/__init__.py` re-exports it.
#[pymodule]
fn _odemorph(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<model::PyDiffeoDs>()?;
    m.add_class::<control::PyController>()?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    let py = m.py();
    for (name, add) in [
        (
            "lasa",
            lasa::register as fn(&Bound<'_, PyModule>) -> PyResult<()>,
        ),
        ("metrics", metrics::register),
        ("demos", demos::register),
        ("panda", kin::register),
        ("bench", bench::register),
    ] {
        let sub = PyModule::new(py, name)?;
        add(&sub)?;
        m.add_submodule(&sub)?;
    }
    Ok(())
}
