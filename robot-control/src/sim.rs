//! A kinematic simulation of the arm under the controller: q integrated with the commanded q̇
//! (no dynamics, no robot interface), the limit ratios of every command, and the reach trials
//! (reproduce a demonstration, converge from new starts, recover from a push) run on it.
//!
//! The rates of a command sequence are finite differences at the tick: q̈ₖ = (q̇ₖ − q̇ₖ₋₁)/dt and
//! q⃛ₖ = (q̈ₖ − q̈ₖ₋₁)/dt, the arm starting at rest (q̇ = q̈ = 0 before the first tick).

// Joint loops index several arrays at once.
#![allow(clippy::needless_range_loop)]

use franka_kin::{
    Arm, IkConfig, JointLimits, JointVector, Pose, READY_POSE, Task, VelocityIkConfig,
};
use nalgebra::{Rotation3, Translation3, Vector3};
use serde::Serialize;

use crate::{Command, ControlError, Controller};

/// The largest ratios of |q̇|, |q̈|, |q⃛| to the joint limits over the commands applied so far
/// (max over ticks and joints), and the smallest distance of q to a position limit (rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LimitReport {
    /// max |q̇ᵢ| / q̇_max,ᵢ.
    pub velocity: f64,
    /// max |q̈ᵢ| / q̈_max,ᵢ.
    pub acceleration: f64,
    /// max |q⃛ᵢ| / q⃛_max,ᵢ.
    pub jerk: f64,
    /// min over ticks and joints of min(qᵢ − q_min,ᵢ, q_max,ᵢ − qᵢ) (∞ before the first tick).
    pub position_margin: f64,
}

impl Default for LimitReport {
    fn default() -> Self {
        Self {
            velocity: 0.0,
            acceleration: 0.0,
            jerk: 0.0,
            position_margin: f64::INFINITY,
        }
    }
}

/// A kinematically simulated arm: each tick q += q̇ dt with the commanded q̇, and the command's
/// limit ratios recorded in a [`LimitReport`]. No allocation.
#[derive(Debug, Clone)]
pub struct SimulatedArm {
    limits: JointLimits,
    q: [f64; 7],
    dq: [f64; 7],
    ddq: [f64; 7],
    report: LimitReport,
}

impl SimulatedArm {
    /// An arm with `limits` at rest at `q`.
    pub fn new(limits: JointLimits, q: [f64; 7]) -> Self {
        Self {
            limits,
            q,
            dq: [0.0; 7],
            ddq: [0.0; 7],
            report: LimitReport::default(),
        }
    }

    /// The joint angles (rad).
    pub fn q(&self) -> &[f64; 7] {
        &self.q
    }

    /// The limit ratios and margin so far.
    pub fn report(&self) -> &LimitReport {
        &self.report
    }

    /// `true` while every joint is within its position limits.
    pub fn within_limits(&self) -> bool {
        self.limits.contains(&JointVector::from(self.q))
    }

    /// Applies the commanded joint velocity `dq` for `dt`: q += q̇ dt, recording its rate ratios
    /// and then the position margin of the new q.
    pub fn apply(&mut self, dq: &[f64; 7], dt: f64) {
        self.apply_command(dq, dt);
        self.record_position();
    }

    /// [`apply`](Self::apply) without recording the position margin: for a tick that also moves
    /// the arm from outside ([`displace`](Self::displace)) and then calls
    /// [`record_position`](Self::record_position).
    pub fn apply_command(&mut self, dq: &[f64; 7], dt: f64) {
        let lim = &self.limits;
        let r = &mut self.report;
        for i in 0..7 {
            let ddq = (dq[i] - self.dq[i]) / dt;
            let jerk = (ddq - self.ddq[i]) / dt;
            r.velocity = r.velocity.max(dq[i].abs() / lim.dq_max[i]);
            r.acceleration = r.acceleration.max(ddq.abs() / lim.ddq_max[i]);
            r.jerk = r.jerk.max(jerk.abs() / lim.dddq_max[i]);
            self.q[i] += dq[i] * dt;
            self.dq[i] = dq[i];
            self.ddq[i] = ddq;
        }
    }

    /// Moves the arm from outside (a push) at joint velocity `dq` for `dt`: q changes, the
    /// commanded rates do not (it is not a command).
    pub fn displace(&mut self, dq: &[f64; 7], dt: f64) {
        for i in 0..7 {
            self.q[i] += dq[i] * dt;
        }
    }

    /// Records the position margin of the current q.
    pub fn record_position(&mut self) {
        let lim = &self.limits;
        let r = &mut self.report;
        for i in 0..7 {
            r.position_margin = r
                .position_margin
                .min(self.q[i] - lim.q_min[i])
                .min(lim.q_max[i] - self.q[i]);
        }
    }

    /// Runs `ticks` ticks of `controller` (joint-velocity mode) on this arm, from its current
    /// q, and returns the last command.
    ///
    /// # Errors
    /// The first error of [`Controller::tick`].
    pub fn drive(
        &mut self,
        controller: &mut Controller,
        ticks: usize,
    ) -> Result<Command, ControlError> {
        let dt = controller.config().dt;
        let mut last = Command::default();
        for _ in 0..ticks {
            last = *controller.tick(&self.q, None)?;
            self.apply(&last.joint_velocity, dt);
        }
        Ok(last)
    }
}

/// The position error (m) below which a reach counts as converged.
pub const CONVERGED_M: f64 = 5e-3;

/// How long a [`Push`] lasts (s).
pub const PUSH_SECONDS: f64 = 0.1;

/// The path is sampled every this many ticks.
const PATH_EVERY: usize = 10;

/// The three reach scenarios (the paper's).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Scenario {
    /// From the demonstration's start (within 1 mm).
    Reproduce,
    /// From a new start up to 10 cm from the demonstration's.
    NewStart,
    /// From the demonstration's start, pushed 3–5 cm 1 s into the motion.
    Perturbed,
}

impl Scenario {
    /// All three, in the order a trial runs them.
    pub const ALL: [Self; 3] = [Self::Reproduce, Self::NewStart, Self::Perturbed];

    /// The name in results (`reproduce`, `new-start`, `perturbed`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Reproduce => "reproduce",
            Self::NewStart => "new-start",
            Self::Perturbed => "perturbed",
        }
    }
}

/// An external push: from time `at` (s) for [`PUSH_SECONDS`], the hand is moved by
/// `displacement` (m, base frame) on top of the commands, as a hand pushing it would.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Push {
    /// Start time (s).
    pub at: f64,
    /// Total displacement of the hand (m).
    pub displacement: [f64; 3],
}

impl Push {
    fn active_at(&self, t: f64) -> bool {
        t >= self.at && t < self.at + PUSH_SECONDS
    }

    fn is_over_at(&self, t: f64) -> bool {
        t >= self.at + PUSH_SECONDS
    }

    /// One tick of the push on `sim`: the hand's velocity mapped to joints by velocity IK at
    /// the current q.
    fn apply(&self, arm: &Arm, sim: &mut SimulatedArm, dt: f64) -> Result<(), ControlError> {
        let d = self.displacement;
        let v = Vector3::new(d[0], d[1], d[2]) / PUSH_SECONDS;
        let q = JointVector::from(*sim.q());
        let moved = arm.velocity_ik(&q, &Task::Position(v), &VelocityIkConfig::default(), None)?;
        sim.displace(&moved.dq.into(), dt);
        Ok(())
    }
}

/// One reach run's result.
#[derive(Debug, Clone, Serialize)]
pub struct TrialResult {
    /// Which scenario.
    pub scenario: Scenario,
    /// The hand's start position (m).
    pub start: [f64; 3],
    /// The controller's position error at the last tick (m).
    pub final_error_m: f64,
    /// The first time after which the error stays below [`CONVERGED_M`] to the end (and the
    /// push, if any, is over) (s); `None` if it never does.
    pub time_to_converge_s: Option<f64>,
    /// max over ticks and joints of |q̇| / q̇_max.
    pub max_joint_speed_ratio: f64,
    /// max over ticks and joints of |q̈| / q̈_max, q̈ = (q̇ₖ − q̇ₖ₋₁)/dt.
    pub max_joint_acceleration_ratio: f64,
    /// max over ticks and joints of |q⃛| / q⃛_max, q⃛ = (q̈ₖ − q̈ₖ₋₁)/dt.
    pub max_joint_jerk_ratio: f64,
    /// The smallest distance of a joint to its position limit (rad).
    pub min_joint_limit_margin_rad: f64,
    /// Whether q left the position limits (the run stops there).
    pub limits_violated: bool,
    /// Mean over the executed path of the distance to the nearest demonstration sample (m).
    pub mean_distance_to_demo_m: f64,
    /// The hand's path (m), every 10th tick.
    #[serde(skip)]
    pub path: Vec<[f64; 3]>,
}

/// The random numbers of one trial, each uniform in [−1, 1].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrialDraws {
    /// Offset of the reproduce start, × 1 mm per axis.
    pub reproduce: [f64; 3],
    /// Offset of the new start, × 10 cm per axis.
    pub new_start: [f64; 3],
    /// Direction of the push (normalised here).
    pub push_direction: [f64; 3],
    /// Size of the push: 4 cm + 1 cm × this.
    pub push_magnitude: f64,
}

/// Reach trials of a Cartesian controller on a [`SimulatedArm`] at the controller's tick:
/// each run places the hand at a start (IK seeded at [`READY_POSE`], the hand at the ready
/// pose's orientation, which the controller then holds) and runs the controller from rest.
#[derive(Debug)]
pub struct ReachSim {
    controller: Controller,
    rotation: Rotation3<f64>,
    duration: f64,
    demo: Vec<[f64; 3]>,
}

impl ReachSim {
    /// Runs of `duration` seconds of `controller`, compared against the demonstration `demo`
    /// (hand positions, m; the first is its start).
    ///
    /// # Errors
    /// [`ControlError::InvalidConfig`] for a duration that is not finite and > 0,
    /// [`ControlError::EmptyDemonstration`], [`ControlError::Kinematics`] from the ready pose.
    pub fn new(
        controller: Controller,
        duration: f64,
        demo: Vec<[f64; 3]>,
    ) -> Result<Self, ControlError> {
        if !(duration.is_finite() && duration > 0.0) {
            return Err(ControlError::InvalidConfig {
                name: "duration",
                value: duration,
                requirement: "finite and > 0",
            });
        }
        if demo.is_empty() {
            return Err(ControlError::EmptyDemonstration);
        }
        let ready = controller
            .arm()
            .kinematics(&JointVector::from(READY_POSE))?;
        Ok(Self {
            controller,
            rotation: ready.pose.rotation,
            duration,
            demo,
        })
    }

    /// The controller.
    pub fn controller(&self) -> &Controller {
        &self.controller
    }

    /// The three scenarios of one trial, drawn from `draws`: reproduce (within 1 mm of the
    /// demonstration's start), a new start (up to 10 cm away), a 3–5 cm push 1 s in.
    ///
    /// # Errors
    /// As [`run`](Self::run).
    pub fn trial(&mut self, draws: &TrialDraws) -> Result<[TrialResult; 3], ControlError> {
        let s = self.demo[0];
        let reproduce = [0, 1, 2].map(|k| s[k] + 1e-3 * draws.reproduce[k]);
        let new_start = [0, 1, 2].map(|k| s[k] + 0.1 * draws.new_start[k]);
        let d = draws.push_direction;
        let norm = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt().max(1e-9);
        let magnitude = 0.04 + 0.01 * draws.push_magnitude;
        let push = Push {
            at: 1.0,
            displacement: d.map(|c| c / norm * magnitude),
        };
        Ok([
            self.run(Scenario::Reproduce, reproduce, None)?,
            self.run(Scenario::NewStart, new_start, None)?,
            self.run(Scenario::Perturbed, s, Some(push))?,
        ])
    }

    /// One run from the hand position `start` with an optional `push`, the controller's
    /// limiters reset first. It stops early if q leaves the position limits.
    ///
    /// # Errors
    /// [`ControlError::UnreachableStart`], and the errors of [`Controller::tick`], forward and
    /// velocity kinematics.
    pub fn run(
        &mut self,
        scenario: Scenario,
        start: [f64; 3],
        push: Option<Push>,
    ) -> Result<TrialResult, ControlError> {
        let dt = self.controller.config().dt;
        let arm = self.controller.arm().clone();
        let mut sim = SimulatedArm::new(*arm.limits(), self.place(&arm, start)?);
        self.controller.reset();
        let steps = (self.duration / dt).round() as usize;
        let mut path = Vec::with_capacity(steps / PATH_EVERY + 1);
        let (mut err, mut converged_at, mut violated) = (f64::INFINITY, None, false);
        for k in 0..steps {
            let t = k as f64 * dt;
            let command = *self.controller.tick(sim.q(), None)?;
            err = command.position_error;
            if k % PATH_EVERY == 0 {
                let x = arm.forward_kinematics(&JointVector::from(*sim.q()))?;
                let x = x.translation.vector;
                path.push([x[0], x[1], x[2]]);
            }
            if err < CONVERGED_M && push.is_none_or(|p| p.is_over_at(t)) {
                converged_at.get_or_insert(t);
            } else if err >= CONVERGED_M {
                converged_at = None;
            }
            sim.apply_command(&command.joint_velocity, dt);
            if let Some(p) = push.filter(|p| p.active_at(t)) {
                p.apply(&arm, &mut sim, dt)?;
            }
            sim.record_position();
            if !sim.within_limits() {
                violated = true;
                break;
            }
        }
        let report = sim.report();
        Ok(TrialResult {
            scenario,
            start,
            final_error_m: err,
            time_to_converge_s: converged_at,
            max_joint_speed_ratio: report.velocity,
            max_joint_acceleration_ratio: report.acceleration,
            max_joint_jerk_ratio: report.jerk,
            min_joint_limit_margin_rad: report.position_margin,
            limits_violated: violated,
            mean_distance_to_demo_m: mean_distance(&path, &self.demo),
            path,
        })
    }

    /// The joint angles that put the hand at `start` with the held orientation.
    fn place(&self, arm: &Arm, start: [f64; 3]) -> Result<[f64; 7], ControlError> {
        let pose = Pose::from_parts(
            Translation3::new(start[0], start[1], start[2]),
            self.rotation,
        );
        let seed = JointVector::from(READY_POSE);
        let solution = arm
            .inverse_kinematics(&pose, Some(&seed), &IkConfig::default())
            .map_err(|source| ControlError::UnreachableStart { start, source })?;
        Ok(solution.q.into())
    }
}

/// Mean over `path` of the distance to the nearest point of `demo` (0 for an empty path).
pub fn mean_distance(path: &[[f64; 3]], demo: &[[f64; 3]]) -> f64 {
    let total: f64 = path
        .iter()
        .map(|p| {
            demo.iter()
                .map(|q| {
                    ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
                })
                .fold(f64::INFINITY, f64::min)
        })
        .sum();
    total / path.len().max(1) as f64
}
