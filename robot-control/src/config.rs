//! The controller's settings, as types.

use franka_kin::{JointVector, NullSpaceObjective, READY_POSE, VelocityIkConfig};

use crate::ControlError;
use diffeo_ds::JacobianMode;

/// What the controller outputs each tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CommandMode {
    /// Joint velocities from the damped-least-squares velocity IK (with the null-space posture)
    /// through the joint limiter: position, velocity, acceleration and jerk, with the margins.
    #[default]
    JointVelocity,
    /// The Cartesian twist [v; ω] (base frame, of the arm's tool frame) through the Cartesian
    /// limiter: velocity, acceleration and jerk of both parts, with the margin.
    CartesianVelocity,
}

/// How far the commands keep from the arm's documented limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LimitMargins {
    /// Fraction of the velocity limits allowed, in (0, 1].
    pub velocity_fraction: f64,
    /// Fraction of the acceleration limits allowed, in (0, 1].
    pub acceleration_fraction: f64,
    /// Fraction of the jerk limits allowed, in (0, 1].
    pub jerk_fraction: f64,
    /// Distance kept from the joint position limits (rad).
    pub position_margin: f64,
}

impl Default for LimitMargins {
    /// 90 % of every velocity, acceleration and jerk limit, and 0.05 rad from every position
    /// limit: libfranka rejects a command that reaches a limit.
    fn default() -> Self {
        Self {
            velocity_fraction: 0.9,
            acceleration_fraction: 0.9,
            jerk_fraction: 0.9,
            position_margin: 0.05,
        }
    }
}

/// The controller's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerConfig {
    /// Joint or Cartesian velocity output.
    pub mode: CommandMode,
    /// Control period (s): 0.001 for libfranka's 1 kHz.
    pub dt: f64,
    /// The DS's linear velocity is clipped to this speed (m/s).
    pub max_linear_speed: f64,
    /// The angular velocity is clipped to this speed (rad/s).
    pub max_angular_speed: f64,
    /// For a Cartesian (position-only) model, the gain k (1/s) of ω = k Log(R_hold Rᵀ) that
    /// holds the orientation the arm had at the first tick.
    pub orientation_gain: f64,
    /// Margins from the arm's limits.
    pub margins: LimitMargins,
    /// Damping and null-space objective of the velocity IK (joint mode).
    pub ik: VelocityIkConfig,
    /// How f(x) is computed.
    pub jacobian_mode: JacobianMode,
}

impl Default for ControllerConfig {
    /// Joint-velocity output at 1 kHz, 0.5 m/s and 1 rad/s, orientation gain 5/s, the default
    /// margins, DLS damping with the null space pulling toward Franka's ready pose, `Tangent`.
    fn default() -> Self {
        Self {
            mode: CommandMode::JointVelocity,
            dt: 1e-3,
            max_linear_speed: 0.5,
            max_angular_speed: 1.0,
            orientation_gain: 5.0,
            margins: LimitMargins::default(),
            ik: VelocityIkConfig {
                null_space: Some(NullSpaceObjective::toward(JointVector::from(READY_POSE))),
                ..VelocityIkConfig::default()
            },
            jacobian_mode: JacobianMode::Tangent,
        }
    }
}

impl ControllerConfig {
    /// Checks every value.
    ///
    /// # Errors
    /// [`ControlError::InvalidConfig`] naming the first bad value.
    pub fn validate(&self) -> Result<(), ControlError> {
        let m = &self.margins;
        let positive = "must be finite and > 0";
        let fraction = "must lie in (0, 1]";
        let checks: [(&'static str, f64, bool, &'static str); 8] = [
            ("dt", self.dt, self.dt > 0.0, positive),
            (
                "max_linear_speed",
                self.max_linear_speed,
                self.max_linear_speed > 0.0,
                positive,
            ),
            (
                "max_angular_speed",
                self.max_angular_speed,
                self.max_angular_speed > 0.0,
                positive,
            ),
            (
                "orientation_gain",
                self.orientation_gain,
                self.orientation_gain >= 0.0,
                "must be finite and ≥ 0",
            ),
            (
                "velocity_fraction",
                m.velocity_fraction,
                m.velocity_fraction > 0.0 && m.velocity_fraction <= 1.0,
                fraction,
            ),
            (
                "acceleration_fraction",
                m.acceleration_fraction,
                m.acceleration_fraction > 0.0 && m.acceleration_fraction <= 1.0,
                fraction,
            ),
            (
                "jerk_fraction",
                m.jerk_fraction,
                m.jerk_fraction > 0.0 && m.jerk_fraction <= 1.0,
                fraction,
            ),
            (
                "position_margin",
                m.position_margin,
                m.position_margin >= 0.0,
                "must be finite and ≥ 0",
            ),
        ];
        for (name, value, ok, requirement) in checks {
            if !(value.is_finite() && ok) {
                return Err(ControlError::InvalidConfig {
                    name,
                    value,
                    requirement,
                });
            }
        }
        Ok(())
    }
}
