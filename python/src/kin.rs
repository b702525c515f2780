//! `odemorph.panda`: Franka kinematics (franka-kin) of the Panda (FER) or the FR3 on numpy
//! arrays.

use franka_kin::{
    Arm, IkConfig, JointLimits, Pose, RobotModel, Tool, joints_from_slice, pose_from_row_major,
    pose_to_row_major,
};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::float_array;
use crate::errors;

/// The robot named by the Python keyword `robot` (`"panda"` or `"fr3"`), parsed once.
pub fn robot_model(name: &str) -> PyResult<RobotModel> {
    match name {
        "panda" => Ok(RobotModel::Panda),
        "fr3" => Ok(RobotModel::Fr3),
        other => Err(errors::value(format!(
            "robot: `{other}` is not a Franka arm; valid: panda, fr3"
        ))),
    }
}

/// The arm with the flange (or, with `tcp`, the Franka Hand's TCP) as its tool.
fn arm(robot: &str, tcp: bool) -> PyResult<Arm> {
    let tool = if tcp { Tool::FrankaHand } else { Tool::Flange };
    Ok(Arm::new(robot_model(robot)?, tool))
}

/// Seven joint angles from any array-like of 7 numbers.
pub fn joints(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<franka_kin::JointVector> {
    let q = float_array(obj, what, &[1])?;
    joints_from_slice(q.as_slice()?).map_err(errors::value)
}

/// A pose and a Jacobian as numpy arrays.
type PoseAndJacobian<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>);

/// Forward kinematics at joint angles `q` (7, rad) of `robot` (`"panda"` or `"fr3"`): the
/// base-frame pose `T` (4 × 4 homogeneous transform) of the flange, or of the Franka Hand TCP
/// with `tcp=True`, and the geometric Jacobian `J` (6 × 7, linear rows first).
#[pyfunction]
#[pyo3(signature = (q, tcp = false, robot = "panda"))]
fn fk<'py>(
    py: Python<'py>,
    q: &Bound<'py, PyAny>,
    tcp: bool,
    robot: &str,
) -> PyResult<PoseAndJacobian<'py>> {
    let arm = arm(robot, tcp)?;
    let q = joints(q, "q")?;
    let a = arm.fk_arrays(&q).map_err(errors::value)?;
    let t = ndarray::Array2::from_shape_fn((4, 4), |(r, c)| a.t[4 * r + c]);
    let j = ndarray::Array2::from_shape_fn((6, 7), |(r, c)| a.j[r][c]);
    Ok((t.into_pyarray(py), j.into_pyarray(py)))
}

/// Every frame along the chain at `q` (7, rad): a 9 × 4 × 4 array of base-frame transforms,
/// the DH frames 1..7 (joint i turns about frame i's z axis), then the flange, then the
/// Franka Hand TCP.
#[pyfunction]
#[pyo3(signature = (q, robot = "panda"))]
fn link_frames<'py>(
    py: Python<'py>,
    q: &Bound<'py, PyAny>,
    robot: &str,
) -> PyResult<Bound<'py, PyArray3<f64>>> {
    let arm = arm(robot, true)?;
    let q = joints(q, "q")?;
    let f = arm.link_frames(&q).map_err(errors::value)?;
    let frames: Vec<[f64; 16]> = f
        .joints
        .iter()
        .chain([&f.flange, &f.tool])
        .map(pose_to_row_major)
        .collect();
    let out =
        ndarray::Array3::from_shape_fn((frames.len(), 4, 4), |(i, r, c)| frames[i][4 * r + c]);
    Ok(out.into_pyarray(py))
}

/// Inverse kinematics: joint angles (7, rad) within the limits of `robot` whose pose is `T`
/// (4 × 4), from the initial guess `q0` (default: Franka's ready pose); the flange's pose, or
/// the Franka Hand TCP's with `tcp=True`. Raises `ValueError` for an invalid or unreachable
/// pose.
#[pyfunction]
#[pyo3(signature = (T, q0 = None, tcp = false, robot = "panda"))]
#[allow(non_snake_case)]
fn ik<'py>(
    py: Python<'py>,
    T: &Bound<'py, PyAny>,
    q0: Option<&Bound<'py, PyAny>>,
    tcp: bool,
    robot: &str,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let arm = arm(robot, tcp)?;
    let t = float_array(T, "T", &[2])?;
    if t.shape() != [4, 4] {
        return Err(errors::value(format!(
            "T: expected a 4 × 4 transform, got shape {:?}",
            t.shape()
        )));
    }
    let pose: Pose = pose_from_row_major(t.as_slice()?).map_err(errors::value)?;
    let initial = q0.map(|q| joints(q, "q0")).transpose()?;
    let sol = py
        .detach(|| arm.inverse_kinematics(&pose, initial.as_ref(), &IkConfig::default()))
        .map_err(errors::value)?;
    Ok(ndarray::Array1::from_iter(sol.q.iter().copied()).into_pyarray(py))
}

/// The joint limits of `robot`: a dict of 7-arrays `q_min`, `q_max` (rad), `dq_max` (rad/s),
/// `ddq_max` (rad/s²) and `dddq_max` (rad/s³).
#[pyfunction]
#[pyo3(signature = (robot = "panda"))]
fn limits<'py>(py: Python<'py>, robot: &str) -> PyResult<Bound<'py, PyDict>> {
    let l: JointLimits = robot_model(robot)?.joint_limits();
    let d = PyDict::new(py);
    for (name, values) in [
        ("q_min", l.q_min),
        ("q_max", l.q_max),
        ("dq_max", l.dq_max),
        ("ddq_max", l.ddq_max),
        ("dddq_max", l.dddq_max),
    ] {
        d.set_item(name, values.to_vec().into_pyarray(py))?;
    }
    Ok(d)
}

/// Adds the functions to the `panda` submodule.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(fk, m)?)?;
    m.add_function(wrap_pyfunction!(ik, m)?)?;
    m.add_function(wrap_pyfunction!(link_frames, m)?)?;
    m.add_function(wrap_pyfunction!(limits, m)?)?;
    Ok(())
}
