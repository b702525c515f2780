//! `odemorph fk` and `odemorph ik`: Franka Panda / FR3 kinematics for scripting, JSON on stdout.

use anyhow::Result;
use clap::{Args, ValueEnum};
use franka_kin::{Arm, IkConfig, RobotModel, Tool, joints_from_slice, pose_from_row_major};
use serde::Serialize;

/// Which Franka arm (`--robot`): the two share the DH table, not the limits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ValueEnum)]
pub enum Robot {
    /// Franka Emika Panda (FER).
    #[default]
    Panda,
    /// Franka Research 3.
    Fr3,
}

impl From<Robot> for RobotModel {
    fn from(r: Robot) -> Self {
        match r {
            Robot::Panda => RobotModel::Panda,
            Robot::Fr3 => RobotModel::Fr3,
        }
    }
}

/// Arguments of `odemorph fk`.
#[derive(Debug, Args)]
pub struct FkArgs {
    /// Seven joint angles (rad), comma-separated.
    #[arg(
        long,
        allow_hyphen_values = true,
        value_delimiter = ',',
        required = true
    )]
    q: Vec<f64>,
    /// Report the Franka Hand TCP instead of the flange.
    #[arg(long)]
    tcp: bool,
    /// The arm: its limits decide `within_limits`.
    #[arg(long, value_enum, default_value_t = Robot::Panda)]
    robot: Robot,
}

/// Arguments of `odemorph ik`.
#[derive(Debug, Args)]
pub struct IkArgs {
    /// Target pose: 16 numbers of the 4×4 transform, row-major, comma-separated.
    #[arg(
        long,
        allow_hyphen_values = true,
        value_delimiter = ',',
        required_unless_present = "position"
    )]
    pose: Vec<f64>,
    /// Position-only target x,y,z (m) instead of a full pose.
    #[arg(
        long,
        allow_hyphen_values = true,
        value_delimiter = ',',
        conflicts_with = "pose"
    )]
    position: Option<Vec<f64>>,
    /// Initial guess (seven joint angles, rad; default: Franka's ready pose).
    #[arg(long, allow_hyphen_values = true, value_delimiter = ',')]
    initial: Option<Vec<f64>>,
    /// The target is the Franka Hand TCP instead of the flange.
    #[arg(long)]
    tcp: bool,
    /// The arm: the solution lies within its joint limits.
    #[arg(long, value_enum, default_value_t = Robot::Panda)]
    robot: Robot,
}

/// The arm of `robot`, reporting the Franka Hand TCP when `tcp`, else the flange.
pub fn arm(robot: Robot, tcp: bool) -> Arm {
    let tool = if tcp { Tool::FrankaHand } else { Tool::Flange };
    Arm::new(robot.into(), tool)
}

#[derive(Serialize)]
struct FkOut {
    #[serde(rename = "T")]
    t: Vec<f64>,
    #[serde(rename = "J")]
    j: Vec<Vec<f64>>,
    /// Every joint within the arm's position limits.
    within_limits: bool,
    /// The joints outside their limits, 1-based as in Franka's documentation.
    violating_joints: Vec<usize>,
}

/// Runs `odemorph fk`.
pub fn run_fk(args: &FkArgs) -> Result<()> {
    let q = joints_from_slice(&args.q)?;
    let a = arm(args.robot, args.tcp).fk_arrays(&q)?;
    let out = FkOut {
        t: a.t.to_vec(),
        j: a.j.iter().map(|r| r.to_vec()).collect(),
        within_limits: a.within_limits,
        violating_joints: a.violations.joints().map(|i| i + 1).collect(),
    };
    outln!("{}", serde_json::to_string(&out)?)?;
    Ok(())
}

#[derive(Serialize)]
struct IkOut {
    q: Vec<f64>,
    position_error: f64,
    orientation_error: f64,
    attempts: usize,
    iterations: usize,
}

/// Runs `odemorph ik`.
pub fn run_ik(args: &IkArgs) -> Result<()> {
    let arm = arm(args.robot, args.tcp);
    let initial = args.initial.as_deref().map(joints_from_slice).transpose()?;
    let config = IkConfig::default();
    let sol = match &args.position {
        Some(p) => {
            if p.len() != 3 {
                anyhow::bail!("--position needs 3 numbers x,y,z, got {}", p.len());
            }
            let target = nalgebra::Vector3::new(p[0], p[1], p[2]);
            arm.inverse_kinematics_position(&target, initial.as_ref(), &config)?
        }
        None => {
            let pose = pose_from_row_major(&args.pose)?;
            arm.inverse_kinematics(&pose, initial.as_ref(), &config)?
        }
    };
    let out = IkOut {
        q: sol.q.iter().copied().collect(),
        position_error: sol.position_error,
        orientation_error: sol.orientation_error,
        attempts: sol.attempts,
        iterations: sol.iterations,
    };
    outln!("{}", serde_json::to_string(&out)?)?;
    Ok(())
}
