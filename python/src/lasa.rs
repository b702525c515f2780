//! `odemorph.lasa`: the bundled LASA handwriting shapes, normalised as the CLI trains on them.

use lasa_data::Shape;
use learn::pipeline::ShapeSet;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors;

/// One LASA shape's demonstrations in normalised coordinates (within [−0.5, 0.5]², every
/// demonstration ending at the origin), with the map back to millimetres:
/// x_mm = scale · x + offset.
#[pyclass(module = "odemorph.lasa", frozen)]
pub struct Demonstrations {
    /// The shape's name.
    #[pyo3(get)]
    name: String,
    /// Positions, one T × 2 array per demonstration.
    #[pyo3(get)]
    positions: Vec<Py<PyArray2<f64>>>,
    /// Velocities, one T × 2 array per demonstration.
    #[pyo3(get)]
    velocities: Vec<Py<PyArray2<f64>>>,
    /// Sampling interval of each demonstration, in seconds.
    #[pyo3(get)]
    dt: Vec<f64>,
    /// Millimetres per normalised unit.
    #[pyo3(get)]
    scale: f64,
    /// The origin in millimetres (the demonstrations' mean end point).
    #[pyo3(get)]
    offset: Py<PyArray1<f64>>,
}

#[pymethods]
impl Demonstrations {
    /// The normalisation as `DiffeoDS.fit(..., normalization=...)` takes it and the model
    /// file stores it: `{"scale": float, "offset": [x, y], "unit": "mm"}`.
    #[getter]
    fn normalization<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("scale", self.scale)?;
        d.set_item("offset", self.offset.bind(py).to_vec()?)?;
        d.set_item("unit", "mm")?;
        Ok(d)
    }

    fn __len__(&self) -> usize {
        self.positions.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "Demonstrations(name={:?}, demos={}, scale={})",
            self.name,
            self.positions.len(),
            self.scale
        )
    }
}

/// The names of the 30 LASA shapes, in Khansari-Zadeh's index order.
#[pyfunction]
fn names() -> Vec<&'static str> {
    Shape::ALL.iter().map(|s| s.name()).collect()
}

/// Loads a bundled LASA shape by name (case-insensitive) and normalises it; raises
/// `ValueError` for an unknown name (the message lists the valid ones).
#[pyfunction]
fn load(py: Python<'_>, name: &str) -> PyResult<Demonstrations> {
    let shape: Shape = name.parse().map_err(errors::value)?;
    let set = py
        .detach(|| ShapeSet::load(shape))
        .map_err(errors::pipeline)?;
    let n = &set.normalized;
    let demos = &n.data.demos;
    Ok(Demonstrations {
        name: shape.name().to_string(),
        positions: demos
            .iter()
            .map(|d| d.pos_array().into_pyarray(py).unbind())
            .collect(),
        velocities: demos
            .iter()
            .map(|d| d.vel_array().into_pyarray(py).unbind())
            .collect(),
        dt: demos.iter().map(|d| d.dt).collect(),
        scale: n.scale,
        offset: n.origin.to_vec().into_pyarray(py).unbind(),
    })
}

/// Adds the functions to the `lasa` submodule.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(names, m)?)?;
    m.add_function(wrap_pyfunction!(load, m)?)?;
    m.add_class::<Demonstrations>()?;
    Ok(())
}
