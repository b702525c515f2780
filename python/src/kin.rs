//! `odemorph.panda`: Franka Panda kinematics (franka-kin) on numpy arrays.

use franka_kin::{Arm, IkConfig, Tool, joints_from_slice, pose_from_row_major};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;

use crate::arrays::float_array;
use crate::errors;

/// The Panda with the flange (or, with `tcp`, the Franka Hand's TCP) as its tool.
fn arm(tcp: bool) -> Arm {
    Arm::panda().with_tool(if tcp { Tool::FrankaHand } else { Tool::Flange })
}

/// Seven joint angles from any array-like of 7 numbers.
fn joints(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<franka_kin::JointVector> {
    let q = float_array(obj, what, &[1])?;
    joints_from_slice(q.as_slice()?).map_err(errors::value)
}

/// A pose and a Jacobian as numpy arrays.
type PoseAndJacobian<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>);

/// Forward kinematics at joint angles `q` (7, rad): the base-frame pose `T` (4 × 4
/// homogeneous transform) of the flange, or of the Franka Hand TCP with `tcp=True`, and the
/// geometric Jacobian `J` (6 × 7, linear rows first).
#[pyfunction]
#[pyo3(signature = (q, tcp = false))]
fn fk<'py>(py: Python<'py>, q: &Bound<'py, PyAny>, tcp: bool) -> PyResult<PoseAndJacobian<'py>> {
    let q = joints(q, "q")?;
    let a = arm(tcp).fk_arrays(&q).map_err(errors::value)?;
    let t = ndarray::Array2::from_shape_fn((4, 4), |(r, c)| a.t[4 * r + c]);
    let j = ndarray::Array2::from_shape_fn((6, 7), |(r, c)| a.j[r][c]);
    Ok((t.into_pyarray(py), j.into_pyarray(py)))
}

/// Inverse kinematics: joint angles (7, rad) within the limits whose pose is `T` (4 × 4), from
/// the initial guess `q0` (default: Franka's ready pose); the flange's pose, or the Franka
/// Hand TCP's with `tcp=True`. Raises `ValueError` for an invalid or unreachable pose.
#[pyfunction]
#[pyo3(signature = (T, q0 = None, tcp = false))]
#[allow(non_snake_case)]
fn ik<'py>(
    py: Python<'py>,
    T: &Bound<'py, PyAny>,
    q0: Option<&Bound<'py, PyAny>>,
    tcp: bool,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let t = float_array(T, "T", &[2])?;
    if t.shape() != [4, 4] {
        return Err(errors::value(format!(
            "T: expected a 4 × 4 transform, got shape {:?}",
            t.shape()
        )));
    }
    let pose = pose_from_row_major(t.as_slice()?).map_err(errors::value)?;
    let initial = q0.map(|q| joints(q, "q0")).transpose()?;
    let arm = arm(tcp);
    let sol = py
        .detach(|| arm.inverse_kinematics(&pose, initial.as_ref(), &IkConfig::default()))
        .map_err(errors::value)?;
    Ok(ndarray::Array1::from_iter(sol.q.iter().copied()).into_pyarray(py))
}

/// Adds the functions to the `panda` submodule.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(fk, m)?)?;
    m.add_function(wrap_pyfunction!(ik, m)?)?;
    Ok(())
}
