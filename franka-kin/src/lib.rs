#![doc = include_str!("../README.md")]
#![deny(clippy::float_cmp)]

pub mod analytic_ik;
pub mod error;
pub mod fk;
pub mod model;
pub mod pose;
pub mod position_ik;
pub mod velocity_ik;

pub use analytic_ik::{AnalyticSolutions, MAX_ANALYTIC_SOLUTIONS};
pub use error::KinError;
pub use fk::{FkArrays, Jacobian, Kinematics, LinkFrames};
pub use model::{
    Arm, CartesianBound, CartesianLimits, DhRow, FLANGE_D, FRANKA_HAND_TCP_Z, JOINTS, JointLimits,
    JointVector, LimitViolations, PANDA_DH, READY_POSE, RobotModel, Tool, joints_from_slice,
};
pub use pose::{
    POSE_TOLERANCE, pose_distance, pose_error, pose_from_matrix, pose_from_row_major,
    pose_to_row_major, rotation_log,
};
pub use position_ik::{IkConfig, IkSolution};
pub use velocity_ik::{
    DampingSchedule, NullSpaceObjective, PositionBasedVelocityLimits, ScaledVelocity, StepLimits,
    Task, VelocityIkConfig, VelocityIkStep,
};

/// A rigid transform: rotation matrix plus translation (`⁰T_x` in Franka's notation).
pub type Pose = nalgebra::IsometryMatrix3<f64>;
