//! `odemorph.demos`: recorded demonstration files (CSV or `.npy`), read, checked, trimmed and
//! normalised exactly as `odemorph train --demos` reads them, with the data record a model
//! trained on them stores.

use std::path::PathBuf;

use diffeo_ds::{DataRecord, Normalization};
use lasa_data::{DemoError, EndTolerance};
use learn::demos::{Demonstrations as Demos, FileOptions, FrameChoice};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArrayDyn};
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::view2;
use crate::errors;

/// Demonstrations read from files, in the model's normalised coordinates (the numbers the
/// CLI trains on: every demonstration ends at the origin), with the map back to the data's
/// units, x = scale · x̃ + offset, and the record a model trained on them stores.
#[pyclass(module = "odemorph.demos", frozen)]
pub struct Demonstrations {
    /// Positions, one T × d array per demonstration (normalised).
    #[pyo3(get)]
    positions: Vec<Py<PyArray2<f64>>>,
    /// Velocities, one T × d array per demonstration (normalised units per second).
    #[pyo3(get)]
    velocities: Vec<Py<PyArray2<f64>>>,
    /// Sampling interval of each demonstration, in seconds.
    #[pyo3(get)]
    dt: Vec<f64>,
    /// The coordinates' names (a pose: x, y, z, rx, ry, rz).
    #[pyo3(get)]
    columns: Vec<String>,
    /// Samples removed from the start of each demonstration (initial rest, start transient).
    #[pyo3(get)]
    trimmed: Vec<usize>,
    /// The normalised positions, row-major per demonstration, to check `DiffeoDS.fit`'s arrays.
    pub(crate) pos: Vec<Vec<f64>>,
    /// The normalised velocities, likewise.
    pub(crate) vel: Vec<Vec<f64>>,
    /// The state dimension d.
    pub(crate) dim: usize,
    /// The normalisation the model file stores.
    pub(crate) normalization: Normalization,
    /// The record the model file stores.
    pub(crate) record: DataRecord,
}

/// JSON text (or its serialisation error) as the Python object `json.loads` makes of it.
fn to_python<'py>(
    py: Python<'py>,
    text: serde_json::Result<String>,
) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?
        .call_method1("loads", (text.map_err(errors::value)?,))
}

#[pymethods]
impl Demonstrations {
    /// The normalisation as `DiffeoDS.fit(..., normalization=...)` takes it and the model file
    /// stores it: `{"scale": float, "offset": [...], "unit": str}`.
    #[getter]
    fn normalization<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("scale", self.normalization.scale)?;
        d.set_item("offset", self.normalization.offset.clone())?;
        d.set_item("unit", self.normalization.unit.clone())?;
        Ok(d)
    }

    /// Task units per normalised unit.
    #[getter]
    fn scale(&self) -> f64 {
        self.normalization.scale
    }

    /// The origin of the normalised coordinates in task units (the demonstrations' common end
    /// point; for a pose `[p*, r̄]`).
    #[getter]
    fn offset<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.normalization.offset.clone().into_pyarray(py)
    }

    /// The target x* in normalised coordinates (the origin), as the CLI trains with it.
    #[getter]
    fn target<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec![0.0; self.dim].into_pyarray(py)
    }

    /// The state dimension d.
    #[getter]
    fn dim(&self) -> usize {
        self.dim
    }

    /// What the coordinates mean, as the model file stores it: `{"kind": "task"}`,
    /// `"cartesian"`, `"joint"` or `{"kind": "pose", "target_orientation": [w, x, y, z]}`.
    #[getter]
    fn frame<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_python(py, serde_json::to_string(&self.record.frame))
    }

    /// The record a model trained on these data stores under `data` in its file (source,
    /// sha256 of the raw files, dimension, frame): the same as the CLI's.
    #[getter]
    fn data<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_python(py, serde_json::to_string(&self.record))
    }

    /// The files, as given (folders expanded), in training order.
    #[getter]
    fn files(&self) -> Vec<String> {
        match &self.record.source {
            diffeo_ds::DataSource::Files { names } => names.clone(),
            diffeo_ds::DataSource::Lasa { shape } => vec![shape.clone()],
        }
    }

    fn __len__(&self) -> usize {
        self.positions.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "Demonstrations(files={}, demos={}, dim={}, scale={})",
            self.files().len(),
            self.positions.len(),
            self.dim,
            self.normalization.scale
        )
    }
}

impl Demonstrations {
    /// `DiffeoDS.fit(positions, velocities, data=self)`: the arrays must be exactly these
    /// demonstrations, or the model would record data it was not trained on.
    pub(crate) fn check_arrays(
        &self,
        positions: &[PyReadonlyArrayDyn<'_, f64>],
        velocities: &[PyReadonlyArrayDyn<'_, f64>],
    ) -> PyResult<()> {
        let same = |arrays: &[PyReadonlyArrayDyn<'_, f64>], own: &[Vec<f64>]| {
            arrays.len() == own.len()
                && arrays.iter().zip(own).all(|(a, o)| {
                    let v = view2(a);
                    v.ncols() == self.dim
                        && v.len() == o.len()
                        && v.iter().zip(o).all(|(x, y)| x.to_bits() == y.to_bits())
                })
        };
        if same(positions, &self.pos) && same(velocities, &self.vel) {
            Ok(())
        } else {
            Err(PyValueError::new_err(
                "data= names demonstrations other than the arrays given: pass \
                 fit(d.positions, d.velocities, dt=d.dt, data=d) for d = odemorph.demos.load(...)",
            ))
        }
    }
}

/// The frame of `frame=`, by its CLI name.
fn frame_choice(name: &str) -> PyResult<FrameChoice> {
    Ok(match name {
        "auto" => FrameChoice::Auto,
        "task" => FrameChoice::Task,
        "cartesian" => FrameChoice::Cartesian,
        "joint" => FrameChoice::Joint,
        "pose" => FrameChoice::Pose,
        other => {
            return Err(PyValueError::new_err(format!(
                "unknown frame {other:?}; valid: auto, task, cartesian, joint, pose"
            )));
        }
    })
}

/// One path or a list of them.
fn paths_of(arg: &Bound<'_, PyAny>) -> PyResult<Vec<PathBuf>> {
    if let Ok(p) = arg.extract::<PathBuf>() {
        return Ok(vec![p]);
    }
    arg.extract::<Vec<PathBuf>>()
        .map_err(|_| PyValueError::new_err("paths: a path (str or os.PathLike) or a list of paths"))
}

/// A reading error as the Python exception: `OSError` for a file that cannot be read,
/// `ValueError` for bad contents; the message is the CLI's (file and line).
fn read_error(e: anyhow::Error) -> PyErr {
    if let Some(DemoError::Io { .. }) = e.chain().find_map(|c| c.downcast_ref::<DemoError>()) {
        return PyOSError::new_err(format!("{e:#}"));
    }
    errors::pipeline(e)
}

/// Reads demonstration files as `odemorph train --demos` does: each path a `.csv` (a header,
/// `t` then one column per coordinate) or `.npy` (T × (1 + d)) file or a folder of them. The
/// frame comes from the CSV header unless `frame` ("task", "cartesian", "joint", "pose") says
/// it; the ends must agree within `end_tolerance` (a fraction of the data's extent, default
/// 0.02). A bad file raises `ValueError` naming the file and the line (`OSError` if it
/// cannot be read).
#[pyfunction]
#[pyo3(signature = (paths, *, frame = "auto", end_tolerance = None))]
fn load(
    py: Python<'_>,
    paths: &Bound<'_, PyAny>,
    frame: &str,
    end_tolerance: Option<f64>,
) -> PyResult<Demonstrations> {
    let paths = paths_of(paths)?;
    let mut options = FileOptions {
        frame: frame_choice(frame)?,
        ..FileOptions::default()
    };
    if let Some(f) = end_tolerance {
        options.end_tolerance = EndTolerance::new(f).map_err(errors::value)?;
    }
    let (demos, (normalized, normalization)) = py
        .detach(|| -> anyhow::Result<_> {
            let demos = Demos::from_files(&paths, &options)?;
            let n = demos.normalized()?;
            Ok((demos, n))
        })
        .map_err(read_error)?;
    let set = &normalized.set;
    let d = set.dim;
    let array = |flat: &[f64]| -> PyResult<Py<PyArray2<f64>>> {
        let a = ndarray::Array2::from_shape_vec((flat.len() / d, d), flat.to_vec())
            .map_err(errors::value)?;
        Ok(a.into_pyarray(py).unbind())
    };
    Ok(Demonstrations {
        positions: set
            .demos
            .iter()
            .map(|t| array(&t.pos))
            .collect::<PyResult<_>>()?,
        velocities: set
            .demos
            .iter()
            .map(|t| array(&t.vel))
            .collect::<PyResult<_>>()?,
        dt: set.demos.iter().map(|t| t.dt).collect(),
        columns: set.columns.clone(),
        trimmed: demos.trimmed.clone(),
        pos: set.demos.iter().map(|t| t.pos.clone()).collect(),
        vel: set.demos.iter().map(|t| t.vel.clone()).collect(),
        dim: d,
        normalization,
        record: demos.record,
    })
}

/// Adds the functions to the `demos` submodule.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(load, m)?)?;
    m.add_class::<Demonstrations>()?;
    Ok(())
}
