//! The per-tick controller.

use diffeo_ds::pose::{self, PoseFrame};
use diffeo_ds::{DiffeoDs, FlowWorkspace, Frame, SavedModel};
use franka_kin::{
    Arm, JointVector, Pose, PositionBasedVelocityLimits, RobotModel, StepLimits, Task, rotation_log,
};
use nalgebra::{Matrix3, Rotation3, Vector3, Vector6};

use crate::limiter::Channel;
use crate::{CommandMode, ControlError, ControllerConfig};

/// One tick's output. Only the part of the [`CommandMode`] in force is a command; the rest is
/// information.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Command {
    /// The tool's twist [v; ω] (m/s, rad/s; base frame, linear first). Cartesian mode: the
    /// command, after the Cartesian limiter. Joint mode: J(q) q̇ of the commanded q̇.
    pub twist: [f64; 6],
    /// Joint velocities (rad/s). Joint mode: the command, after the joint limiter. Cartesian
    /// mode: zero (not computed).
    pub joint_velocity: [f64; 7],
    /// ‖p − p*‖ (m) at this tick's measured configuration.
    pub position_error: f64,
    /// The rotation angle (rad) from the target orientation (pose model) or from the held
    /// orientation (Cartesian model), at this tick's measured configuration.
    pub orientation_error: f64,
}

/// What the model's coordinates are, resolved from its frame.
#[derive(Debug, Clone, Copy)]
enum Coordinates {
    /// x = the tool position; the orientation is held at `hold` (set at the first tick).
    Cartesian { hold: Option<Rotation3<f64>> },
    /// s = (p, Log(q*⁻¹ ⊗ q)) in this frame.
    Pose(PoseFrame),
    /// x = q, the joint angles; f(x) is the joint velocity. The target is the tool pose at q*.
    Joint { target: Pose },
}

/// The per-tick controller of a learned DS on a Franka arm: one call per 1 kHz tick, no heap
/// allocation after [`Controller::new`].
///
/// Each [`Controller::tick`]: measured q → FK (pose and Jacobian of the arm's tool) → the model's
/// coordinates (its normalisation; for a pose model s = (p, Log(q*⁻¹ ⊗ q))) → f(x) → the twist
/// (pose: ω = R* J_l(r) ṙ) clipped to the speed limits → the Cartesian limiter (Cartesian mode)
/// or the velocity IK and the joint limiter (joint mode). A joint-space model (frame `joint`,
/// 7-D) gives q̇ directly: it is clipped so the tool's speeds stay within the limits and goes
/// through the joint limiter (joint mode only).
///
/// The speed clip of a pose model scales the whole state rate ṡ by one factor in (0, 1], which
/// keeps V̇ < 0 (see [`diffeo_ds::pose`]); the limiters act on the command after that.
#[derive(Debug)]
pub struct Controller {
    ds: DiffeoDs,
    arm: Arm,
    config: ControllerConfig,
    coordinates: Coordinates,
    /// Normalisation: x_task = scale · x_model + offset (zeros and 1 without one).
    scale: f64,
    offset: [f64; 7],
    /// p*, task units.
    target_position: [f64; 3],
    ws: FlowWorkspaceBox,
    /// Model-coordinate query and result (the first `dim` entries are used).
    x_model: [f64; 7],
    f_model: [f64; 7],
    /// The joint limiter's memory: the last commanded q̇ and its acceleration.
    previous_dq: Option<JointVector>,
    previous_ddq: JointVector,
    /// The period of the current tick (s).
    period: f64,
    /// The Cartesian limiter's memory.
    linear: Channel,
    angular: Channel,
    command: Command,
}

/// The DS's scratch space (not `Debug` itself).
struct FlowWorkspaceBox(FlowWorkspace);

impl std::fmt::Debug for FlowWorkspaceBox {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("FlowWorkspace")
    }
}

impl Controller {
    /// A controller for a model that records its frame (`cartesian` 3-D, `pose` 6-D, or `joint`
    /// 7-D in joint mode).
    ///
    /// # Errors
    /// [`ControlError::NoFrame`] without a data record; [`ControlError::UnsupportedFrame`] for a
    /// task model; [`ControlError::UnsupportedMode`] for a joint model in Cartesian mode;
    /// [`ControlError::DimensionMismatch`]; a bad configuration; a pose target that is not a
    /// unit quaternion; a joint target outside the arm's limits.
    pub fn new(
        model: SavedModel,
        arm: Arm,
        config: ControllerConfig,
    ) -> Result<Self, ControlError> {
        let frame = model
            .data
            .as_ref()
            .map(|d| d.frame.clone())
            .ok_or(ControlError::NoFrame)?;
        Self::build(model, frame, arm, config)
    }

    /// A controller with the frame named explicitly (for a model without a data record); if the
    /// model records a frame, the two must agree.
    ///
    /// # Errors
    /// As [`Controller::new`]; [`ControlError::FrameDisagrees`].
    pub fn with_frame(
        model: SavedModel,
        frame: Frame,
        arm: Arm,
        config: ControllerConfig,
    ) -> Result<Self, ControlError> {
        if let Some(recorded) = model.data.as_ref().map(|d| &d.frame)
            && *recorded != frame
        {
            return Err(ControlError::FrameDisagrees {
                recorded: recorded.name(),
                given: frame.name(),
            });
        }
        Self::build(model, frame, arm, config)
    }

    fn build(
        model: SavedModel,
        frame: Frame,
        arm: Arm,
        config: ControllerConfig,
    ) -> Result<Self, ControlError> {
        config.validate()?;
        let dim = model.ds.dim();
        let expected = match &frame {
            Frame::Cartesian => 3,
            Frame::Pose { .. } => 6,
            Frame::Joint if config.mode == CommandMode::CartesianVelocity => {
                return Err(ControlError::UnsupportedMode { frame: "joint" });
            }
            Frame::Joint => 7,
            other => {
                return Err(ControlError::UnsupportedFrame {
                    frame: other.name(),
                });
            }
        };
        if dim != expected {
            return Err(ControlError::DimensionMismatch {
                frame: frame.name(),
                expected,
                got: dim,
            });
        }
        let (scale, mut offset) = (1.0, [0.0; 7]);
        let scale = match &model.normalization {
            Some(n) => {
                check_unit(&frame, &n.unit)?;
                if n.offset.len() != dim {
                    return Err(ControlError::DimensionMismatch {
                        frame: "normalization offset of this",
                        expected: dim,
                        got: n.offset.len(),
                    });
                }
                offset[..dim].copy_from_slice(&n.offset);
                n.scale
            }
            None => scale,
        };
        let target: Vec<f64> = (0..dim)
            .map(|i| scale * model.ds.target()[i] + offset[i])
            .collect();
        let mut target_position = [target[0], target[1], target[2]];
        let coordinates = match frame {
            Frame::Joint => {
                let q_star = JointVector::from_column_slice(&target);
                arm.limits().check(&q_star)?;
                let target = arm.forward_kinematics(&q_star)?;
                let p = target.translation.vector;
                target_position = [p.x, p.y, p.z];
                Coordinates::Joint { target }
            }
            Frame::Pose { target_orientation } => {
                let angle =
                    (target[3] * target[3] + target[4] * target[4] + target[5] * target[5]).sqrt();
                if angle > 1e-9 {
                    return Err(ControlError::InvalidConfig {
                        name: "pose model target rotation vector ‖r*‖",
                        value: angle,
                        requirement: "a pose model's target must be r = 0 (the target orientation)",
                    });
                }
                Coordinates::Pose(PoseFrame::new(target_position, target_orientation)?)
            }
            _ => Coordinates::Cartesian { hold: None },
        };
        let mut ws = model.ds.workspace();
        // One evaluation sizes every buffer of the workspace, so no tick allocates.
        let mut f = vec![0.0; dim];
        let mut x = model.ds.target().to_vec();
        x[0] += 1e-3;
        model
            .ds
            .velocity_into(&x, config.jacobian_mode, &mut f, &mut ws)?;
        Ok(Self {
            ds: model.ds,
            arm,
            config,
            coordinates,
            scale,
            offset,
            target_position,
            ws: FlowWorkspaceBox(ws),
            x_model: [0.0; 7],
            f_model: [0.0; 7],
            previous_dq: None,
            previous_ddq: JointVector::zeros(),
            period: config.dt,
            linear: Channel::default(),
            angular: Channel::default(),
            command: Command::default(),
        })
    }

    /// The arm.
    pub fn arm(&self) -> &Arm {
        &self.arm
    }

    /// The settings.
    pub fn config(&self) -> &ControllerConfig {
        &self.config
    }

    /// The learned system.
    pub fn ds(&self) -> &DiffeoDs {
        &self.ds
    }

    /// The target position p* (m, base frame).
    pub fn target_position(&self) -> [f64; 3] {
        self.target_position
    }

    /// The target orientation q* of a pose model (`None` for a Cartesian model, which holds the
    /// orientation of its first tick).
    pub fn target_orientation(&self) -> Option<pose::Quaternion> {
        match &self.coordinates {
            Coordinates::Pose(f) => Some(f.orientation()),
            Coordinates::Joint { target } => {
                let m = target.rotation.matrix();
                let r: pose::Matrix3 = std::array::from_fn(|i| std::array::from_fn(|j| m[(i, j)]));
                Some(pose::quaternion_from_matrix(&r))
            }
            Coordinates::Cartesian { .. } => None,
        }
    }

    /// The last command.
    pub fn command(&self) -> &Command {
        &self.command
    }

    /// Forgets the limiters' memory and the held orientation: the next tick starts a new motion
    /// from rest (or from its measured `dq`).
    pub fn reset(&mut self) {
        self.previous_dq = None;
        self.previous_ddq = JointVector::zeros();
        self.linear = Channel::default();
        self.angular = Channel::default();
        self.command = Command::default();
        if let Coordinates::Cartesian { hold } = &mut self.coordinates {
            *hold = None;
        }
    }

    /// `true` when the last command is zero (after [`Controller::stop_tick`] has ramped down).
    pub fn is_stopped(&self) -> bool {
        let zero = |v: &f64| v.abs() < 1e-12;
        match self.config.mode {
            CommandMode::JointVelocity => self.command.joint_velocity.iter().all(zero),
            CommandMode::CartesianVelocity => self.command.twist.iter().all(zero),
        }
    }

    /// One tick from the measured joint angles `q` (and, optionally, velocities `dq`, used only
    /// on the first tick after [`Controller::new`] or [`Controller::reset`] to start the limiters
    /// from the arm's actual motion instead of rest). Does not allocate.
    ///
    /// # Errors
    /// [`ControlError::NonFiniteState`] for NaN/∞ in `q` or `dq`; a joint outside its limits
    /// (joint mode); a failed DS evaluation; a pose outside the log domain; a non-finite
    /// command. After an error no command was produced: stop the arm.
    pub fn tick(&mut self, q: &[f64; 7], dq: Option<&[f64; 7]>) -> Result<&Command, ControlError> {
        self.tick_after(q, dq, self.config.dt)
    }

    /// [`Controller::tick`] when `period` (s) has passed since the last tick instead of the
    /// configured `dt` (libfranka reports the period; it is 2 ms after one lost packet). The
    /// limiters use it for this tick.
    ///
    /// # Errors
    /// As [`Controller::tick`]; [`ControlError::InvalidConfig`] for a period that is not finite
    /// and positive.
    pub fn tick_after(
        &mut self,
        q: &[f64; 7],
        dq: Option<&[f64; 7]>,
        period: f64,
    ) -> Result<&Command, ControlError> {
        self.set_period(period)?;
        let qv = measured(q, "joint angles")?;
        let dqv = dq.map(|d| measured(d, "joint velocities")).transpose()?;
        let kin = self.arm.kinematics(&qv)?;
        let first = self.previous_dq.is_none();
        if first {
            let start = dqv.unwrap_or_else(JointVector::zeros);
            let twist = kin.jacobian * start;
            self.previous_dq = Some(start);
            self.linear.velocity = [twist[0], twist[1], twist[2]];
            self.angular.velocity = [twist[3], twist[4], twist[5]];
        }
        let p = kin.pose.translation.vector;
        let rot = kin.pose.rotation.matrix();
        let position_error = (p - Vector3::from(self.target_position)).norm();
        if let Coordinates::Joint { target } = &self.coordinates {
            self.command.orientation_error =
                rotation_log(&(target.rotation.matrix() * rot.transpose())).norm();
            self.command.position_error = position_error;
            return self.joint_model_tick(&qv, &kin.jacobian);
        }
        let desired = self.desired_twist(&p, rot, position_error)?;
        self.apply(&qv, &kin.jacobian, desired)
    }

    /// A tick of a joint-space model: q̇ = scale · f((q − offset)/scale), scaled by one factor so
    /// the tool's speeds stay within the clip (the direction in joint space, hence V̇ < 0, is
    /// kept), then the joint limiter.
    fn joint_model_tick(
        &mut self,
        q: &JointVector,
        jacobian: &franka_kin::Jacobian,
    ) -> Result<&Command, ControlError> {
        self.arm.limits().check(q)?;
        let (offset, scale) = (&self.offset, self.scale);
        self.x_model = std::array::from_fn(|i| (q[i] - offset[i]) / scale);
        self.ds.velocity_into(
            &self.x_model,
            self.config.jacobian_mode,
            &mut self.f_model,
            &mut self.ws.0,
        )?;
        let dq = JointVector::from_fn(|i, _| scale * self.f_model[i]);
        let t = jacobian * dq;
        let (v, w) = (t.fixed_rows::<3>(0).norm(), t.fixed_rows::<3>(3).norm());
        let (vmax, wmax) = (self.config.max_linear_speed, self.config.max_angular_speed);
        let k = 1.0_f64
            .min(if v > vmax { vmax / v } else { 1.0 })
            .min(if w > wmax { wmax / w } else { 1.0 });
        let desired = dq * k;
        if !desired.iter().all(|v| v.is_finite()) {
            return Err(ControlError::NonFiniteCommand {
                what: "joint velocity",
            });
        }
        let limits = self.step_limits();
        let scaled = self.arm.limits().scale_velocity(q, &desired, &limits)?;
        self.commit_joint(jacobian, scaled.dq)
    }

    /// The clipped twist the DS asks for at the measured pose (and the tick's errors).
    fn desired_twist(
        &mut self,
        p: &Vector3<f64>,
        rot: &Matrix3<f64>,
        position_error: f64,
    ) -> Result<Vector6<f64>, ControlError> {
        let (vmax, wmax) = (self.config.max_linear_speed, self.config.max_angular_speed);
        match &mut self.coordinates {
            Coordinates::Cartesian { hold } => {
                let hold = *hold.get_or_insert(Rotation3::from_matrix_unchecked(*rot));
                for i in 0..3 {
                    self.x_model[i] = (p[i] - self.offset[i]) / self.scale;
                }
                self.ds.velocity_into(
                    &self.x_model[..3],
                    self.config.jacobian_mode,
                    &mut self.f_model[..3],
                    &mut self.ws.0,
                )?;
                let mut v = Vector3::from_fn(|i, _| self.scale * self.f_model[i]);
                let speed = v.norm();
                if speed > vmax {
                    v *= vmax / speed;
                }
                let err = rotation_log(&(hold.matrix() * rot.transpose()));
                let mut w = err * self.config.orientation_gain;
                let spin = w.norm();
                if spin > wmax {
                    w *= wmax / spin;
                }
                self.command.position_error = position_error;
                self.command.orientation_error = err.norm();
                Ok(Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z))
            }
            // `tick_after` hands joint models to `joint_model_tick`: they give q̇, not a twist.
            Coordinates::Joint { .. } => Err(ControlError::UnsupportedMode { frame: "joint" }),
            Coordinates::Pose(frame) => {
                let m: pose::Matrix3 =
                    std::array::from_fn(|i| std::array::from_fn(|j| rot[(i, j)]));
                let s = frame.to_state_from_matrix([p.x, p.y, p.z], &m)?;
                for (i, x) in self.x_model[..6].iter_mut().enumerate() {
                    *x = (s[i] - self.offset[i]) / self.scale;
                }
                self.ds.velocity_into(
                    &self.x_model[..6],
                    self.config.jacobian_mode,
                    &mut self.f_model[..6],
                    &mut self.ws.0,
                )?;
                let s_dot: [f64; 6] = std::array::from_fn(|i| self.scale * self.f_model[i]);
                let t = frame.twist(&s, &s_dot)?;
                let v = (t[0] * t[0] + t[1] * t[1] + t[2] * t[2]).sqrt();
                let w = (t[3] * t[3] + t[4] * t[4] + t[5] * t[5]).sqrt();
                // One factor for the whole rate: the direction of ṡ, hence V̇ < 0, is kept.
                let k = 1.0_f64
                    .min(if v > vmax { vmax / v } else { 1.0 })
                    .min(if w > wmax { wmax / w } else { 1.0 });
                self.command.position_error = position_error;
                self.command.orientation_error = (s[3] * s[3] + s[4] * s[4] + s[5] * s[5]).sqrt();
                Ok(Vector6::from_fn(|i, _| k * t[i]))
            }
        }
    }

    /// Sets the period of the coming tick.
    fn set_period(&mut self, period: f64) -> Result<(), ControlError> {
        if !(period.is_finite() && period > 0.0) {
            return Err(ControlError::InvalidConfig {
                name: "period",
                value: period,
                requirement: "must be finite and > 0",
            });
        }
        self.period = period;
        Ok(())
    }

    /// The joint limiter's step limits for this tick.
    fn step_limits(&self) -> StepLimits {
        let m = &self.config.margins;
        StepLimits {
            previous_dq: self.previous_dq,
            velocity_fraction: m.velocity_fraction,
            acceleration_fraction: m.acceleration_fraction,
            previous_ddq: Some(self.previous_ddq),
            jerk_fraction: m.jerk_fraction,
            position_margin: m.position_margin,
            position_based: (self.arm.model() == RobotModel::Fr3)
                .then_some(PositionBasedVelocityLimits::FR3),
            ..StepLimits::new(self.period)
        }
    }

    /// Turns a desired twist into the command of the mode in force, through its limiter.
    fn apply(
        &mut self,
        q: &JointVector,
        jacobian: &franka_kin::Jacobian,
        desired: Vector6<f64>,
    ) -> Result<&Command, ControlError> {
        if !desired.iter().all(|v| v.is_finite()) {
            return Err(ControlError::NonFiniteCommand { what: "twist" });
        }
        match self.config.mode {
            CommandMode::JointVelocity => {
                let limits = self.step_limits();
                let step = self.arm.velocity_ik_with_jacobian(
                    q,
                    jacobian,
                    &Task::Twist(desired),
                    &self.config.ik,
                    Some(&limits),
                )?;
                self.commit_joint(jacobian, step.dq)
            }
            CommandMode::CartesianVelocity => self.commit_cartesian(desired),
        }
    }

    /// Moves the Cartesian limiter toward `desired` and records the result as the command.
    fn commit_cartesian(&mut self, desired: Vector6<f64>) -> Result<&Command, ControlError> {
        let cart = self.arm.cartesian_limits();
        let (m, dt) = (&self.config.margins, self.period);
        let lin = self.linear.step(
            [desired[0], desired[1], desired[2]],
            &cart.translation,
            m,
            dt,
        );
        let ang = self
            .angular
            .step([desired[3], desired[4], desired[5]], &cart.rotation, m, dt);
        let twist = [lin[0], lin[1], lin[2], ang[0], ang[1], ang[2]];
        if !twist.iter().all(|v| v.is_finite()) {
            return Err(ControlError::NonFiniteCommand { what: "twist" });
        }
        self.command.twist = twist;
        self.command.joint_velocity = [0.0; 7];
        Ok(&self.command)
    }

    /// Records a limited joint velocity as the command.
    fn commit_joint(
        &mut self,
        jacobian: &franka_kin::Jacobian,
        dq: JointVector,
    ) -> Result<&Command, ControlError> {
        if !dq.iter().all(|v| v.is_finite()) {
            return Err(ControlError::NonFiniteCommand {
                what: "joint velocity",
            });
        }
        let prev = self.previous_dq.unwrap_or_else(JointVector::zeros);
        self.previous_ddq = (dq - prev) / self.period;
        self.previous_dq = Some(dq);
        let twist = jacobian * dq;
        self.command.joint_velocity = std::array::from_fn(|i| dq[i]);
        self.command.twist = std::array::from_fn(|i| twist[i]);
        Ok(&self.command)
    }

    /// One tick of the stop ramp: the command decelerates to zero as fast as the limiters allow
    /// (acceleration and jerk with their margins; the joint limiter also keeps the position
    /// limits). Call it every tick until [`Controller::is_stopped`]; the DS is not evaluated.
    ///
    /// # Errors
    /// [`ControlError::NonFiniteState`] for NaN/∞ in `q`.
    pub fn stop_tick(&mut self, q: &[f64; 7]) -> Result<&Command, ControlError> {
        self.stop_tick_after(q, self.config.dt)
    }

    /// [`Controller::stop_tick`] after `period` (s) instead of the configured `dt`.
    ///
    /// # Errors
    /// As [`Controller::stop_tick`]; a period that is not finite and positive.
    pub fn stop_tick_after(&mut self, q: &[f64; 7], period: f64) -> Result<&Command, ControlError> {
        self.set_period(period)?;
        let qv = measured(q, "joint angles")?;
        match self.config.mode {
            CommandMode::JointVelocity => {
                let limits = self.step_limits();
                let scaled =
                    self.arm
                        .limits()
                        .scale_velocity(&qv, &JointVector::zeros(), &limits)?;
                let jacobian = self.arm.jacobian(&qv)?;
                self.commit_joint(&jacobian, scaled.dq)
            }
            CommandMode::CartesianVelocity => self.commit_cartesian(Vector6::zeros()),
        }
    }
}

/// The controller works in metres and radians: a normalisation that names another unit is
/// refused (an empty unit, written by tools that do not record one, is accepted).
fn check_unit(frame: &Frame, unit: &str) -> Result<(), ControlError> {
    let (accepted, expected): (&[&str], &'static str) = match frame {
        Frame::Cartesian => (&["m"], "m"),
        Frame::Pose { .. } => (&["m, rad", "m"], "m, rad"),
        Frame::Joint => (&["rad"], "rad"),
        Frame::Task => (&[], "task units"),
    };
    if unit.is_empty() || accepted.contains(&unit) {
        Ok(())
    } else {
        Err(ControlError::UnitMismatch {
            frame: frame.name(),
            unit: unit.to_string(),
            expected,
        })
    }
}

/// A measured joint vector, refused when not finite.
fn measured(v: &[f64; 7], what: &'static str) -> Result<JointVector, ControlError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(JointVector::from(*v))
    } else {
        Err(ControlError::NonFiniteState { what })
    }
}
