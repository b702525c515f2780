//! `odemorph.franka.Controller`: the per-tick controller of `robot-control` (FK → f(x) →
//! clipped twist → Cartesian limiter, or velocity IK → joint limiter) on numpy buffers.

use std::path::PathBuf;

use diffeo_ds::{Frame, SavedModel};
use franka_kin::{Arm, Tool};
use numpy::{PyArray1, PyReadonlyArray1, PyReadwriteArray1};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use robot_control::{CommandMode, ControlError, Controller, ControllerConfig, LimitMargins};

use crate::errors;
use crate::kin::robot_model;

/// The command output named by the Python keyword `mode`.
fn command_mode(name: &str) -> PyResult<CommandMode> {
    match name {
        "joint" => Ok(CommandMode::JointVelocity),
        "cartesian" => Ok(CommandMode::CartesianVelocity),
        other => Err(errors::value(format!(
            "mode: `{other}` is not a command mode; valid: joint, cartesian"
        ))),
    }
}

/// The tool frame named by the Python keyword `tool`.
fn tool(name: &str) -> PyResult<Tool> {
    match name {
        "flange" => Ok(Tool::Flange),
        "hand" => Ok(Tool::FrankaHand),
        other => Err(errors::value(format!(
            "tool: `{other}` is not a tool frame; valid: flange, hand"
        ))),
    }
}

/// A refused model or setting is bad input (`ValueError`); a failed tick is `RuntimeError`
/// (bad measurements, i.e. NaN joint angles, are `ValueError`).
fn control_error(e: ControlError) -> PyErr {
    let msg = {
        use std::error::Error;
        let mut msg = e.to_string();
        let mut source = e.source();
        while let Some(s) = source {
            msg.push_str(": ");
            msg.push_str(&s.to_string());
            source = s.source();
        }
        msg
    };
    match e {
        ControlError::NonFiniteState { .. }
        | ControlError::NoFrame
        | ControlError::UnsupportedFrame { .. }
        | ControlError::UnsupportedMode { .. }
        | ControlError::DimensionMismatch { .. }
        | ControlError::FrameDisagrees { .. }
        | ControlError::InvalidConfig { .. } => PyValueError::new_err(msg),
        _ => PyRuntimeError::new_err(msg),
    }
}

/// Seven numbers from a float64 array of shape (7,).
fn seven(a: &PyReadonlyArray1<'_, f64>, what: &str) -> PyResult<[f64; 7]> {
    let s = a.as_slice()?;
    <[f64; 7]>::try_from(s)
        .map_err(|_| errors::value(format!("{what}: expected 7 numbers, got {}", s.len())))
}

/// The per-tick controller of a learned DS on a Franka arm (Rust, no allocation per tick).
///
/// `Controller(model_path, robot="fr3", mode="joint", tool="flange", max_linear_speed=0.5,
/// max_angular_speed=1.0, frame=None, velocity_fraction=0.9, acceleration_fraction=0.9,
/// jerk_fraction=0.9, position_margin=0.05)` loads a model file and refuses (`ValueError`) one
/// whose frame the controller cannot drive (`task`; `joint` in Cartesian mode) or whose
/// dimension does not fit its frame (`cartesian` 3-D, `pose` 6-D, `joint` 7-D).
/// `frame="cartesian"` names the frame of a 3-D model that records none (a pose model must
/// record its target orientation). The fractions are the share of the arm's velocity,
/// acceleration and jerk limits the limiter allows; `position_margin` (rad) is kept from the
/// joint position limits.
/// Each `tick(q, dq, out)` writes the command into `out` (7 joint velocities in `joint` mode,
/// the 6-D twist [v; ω] of the tool frame in `cartesian` mode).
#[pyclass(name = "Controller", module = "odemorph.franka")]
pub struct PyController {
    inner: Controller,
    mode: CommandMode,
}

impl PyController {
    /// Copies the command of the mode in force into `out`.
    fn write(&self, out: &mut PyReadwriteArray1<'_, f64>) -> PyResult<()> {
        let c = self.inner.command();
        let src: &[f64] = match self.mode {
            CommandMode::JointVelocity => &c.joint_velocity,
            CommandMode::CartesianVelocity => &c.twist,
        };
        let dst = out.as_slice_mut()?;
        if dst.len() != src.len() {
            return Err(errors::value(format!(
                "out: expected {} numbers, got {}",
                src.len(),
                dst.len()
            )));
        }
        dst.copy_from_slice(src);
        Ok(())
    }
}

#[pymethods]
impl PyController {
    #[new]
    #[pyo3(signature = (model_path, robot = "fr3", mode = "joint", tool = "flange",
                        max_linear_speed = 0.5, max_angular_speed = 1.0, frame = None,
                        velocity_fraction = None, acceleration_fraction = None,
                        jerk_fraction = None, position_margin = None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        model_path: PathBuf,
        robot: &str,
        mode: &str,
        tool: &str,
        max_linear_speed: f64,
        max_angular_speed: f64,
        frame: Option<&str>,
        velocity_fraction: Option<f64>,
        acceleration_fraction: Option<f64>,
        jerk_fraction: Option<f64>,
        position_margin: Option<f64>,
    ) -> PyResult<Self> {
        let arm = Arm::new(robot_model(robot)?, self::tool(tool)?);
        let mode = command_mode(mode)?;
        let frame = match frame {
            None => None,
            Some("cartesian") => Some(Frame::Cartesian),
            Some(other) => {
                return Err(errors::value(format!(
                    "frame: `{other}` cannot drive the arm; valid: cartesian (pose models record their target)"
                )));
            }
        };
        let d = LimitMargins::default();
        let margins = LimitMargins {
            velocity_fraction: velocity_fraction.unwrap_or(d.velocity_fraction),
            acceleration_fraction: acceleration_fraction.unwrap_or(d.acceleration_fraction),
            jerk_fraction: jerk_fraction.unwrap_or(d.jerk_fraction),
            position_margin: position_margin.unwrap_or(d.position_margin),
        };
        let config = ControllerConfig {
            mode,
            max_linear_speed,
            max_angular_speed,
            margins,
            ..ControllerConfig::default()
        };
        let model = py
            .detach(|| SavedModel::load(&model_path))
            .map_err(errors::ds)?;
        let inner = match frame {
            Some(f) => Controller::with_frame(model, f, arm, config),
            None => Controller::new(model, arm, config),
        }
        .map_err(control_error)?;
        Ok(Self { inner, mode })
    }

    /// One tick from the measured joint angles `q` and velocities `dq` (float64 arrays of 7):
    /// writes the command into `out` (float64, 7 in joint mode, 6 in Cartesian mode).
    /// `period` (s) is the time since the previous state (libfranka's period; default the
    /// 1 ms tick). Raises `ValueError` for NaN/∞ measurements and `RuntimeError` if no command
    /// could be computed; after either, `out` is untouched: stop the arm.
    #[pyo3(signature = (q, dq, out, period = None))]
    fn tick(
        &mut self,
        q: PyReadonlyArray1<'_, f64>,
        dq: Option<PyReadonlyArray1<'_, f64>>,
        mut out: PyReadwriteArray1<'_, f64>,
        period: Option<f64>,
    ) -> PyResult<()> {
        let q = seven(&q, "q")?;
        let dq = dq.map(|d| seven(&d, "dq")).transpose()?;
        match period {
            Some(p) => self.inner.tick_after(&q, dq.as_ref(), p),
            None => self.inner.tick(&q, dq.as_ref()),
        }
        .map_err(control_error)?;
        self.write(&mut out)
    }

    /// One tick of the stop ramp (the command decelerates to zero within the limits); call
    /// it every tick until `is_stopped`. `period` as for `tick`.
    #[pyo3(signature = (q, out, period = None))]
    fn stop_tick(
        &mut self,
        q: PyReadonlyArray1<'_, f64>,
        mut out: PyReadwriteArray1<'_, f64>,
        period: Option<f64>,
    ) -> PyResult<()> {
        let q = seven(&q, "q")?;
        match period {
            Some(p) => self.inner.stop_tick_after(&q, p),
            None => self.inner.stop_tick(&q),
        }
        .map_err(control_error)?;
        self.write(&mut out)
    }

    /// `True` once the stop ramp has brought the command to zero.
    #[getter]
    fn is_stopped(&self) -> bool {
        self.inner.is_stopped()
    }

    /// Forgets the limiters' memory (and a Cartesian model's held orientation).
    fn reset(&mut self) {
        self.inner.reset();
    }

    /// ‖p − p*‖ (m) at the last tick's measured configuration.
    #[getter]
    fn position_error(&self) -> f64 {
        self.inner.command().position_error
    }

    /// The angle (rad) from the target (or held) orientation at the last tick.
    #[getter]
    fn orientation_error(&self) -> f64 {
        self.inner.command().orientation_error
    }

    /// The last twist [v; ω] of the tool frame (6, base frame; in joint mode J(q) q̇).
    #[getter]
    fn twist<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.inner.command().twist)
    }

    /// The target position p* (3, m, base frame).
    #[getter]
    fn target_position<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.inner.target_position())
    }

    /// The target orientation q* (w, x, y, z) of a pose model, `None` for a Cartesian model.
    #[getter]
    fn target_orientation<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.inner
            .target_orientation()
            .map(|q| PyArray1::from_slice(py, &q))
    }

    /// "joint" or "cartesian".
    #[getter]
    fn mode(&self) -> &'static str {
        match self.mode {
            CommandMode::JointVelocity => "joint",
            CommandMode::CartesianVelocity => "cartesian",
        }
    }

    /// The number of numbers a command has (7 or 6).
    #[getter]
    fn command_len(&self) -> usize {
        match self.mode {
            CommandMode::JointVelocity => 7,
            CommandMode::CartesianVelocity => 6,
        }
    }

    /// The model's dimension (3 or 6).
    #[getter]
    fn dim(&self) -> usize {
        self.inner.ds().dim()
    }
}
