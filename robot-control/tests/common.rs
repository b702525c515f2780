//! Shared builders: random (untrained) models with pinned flows, and a kinematic simulation.

#![allow(dead_code)]
// Joint loops index several arrays at once.
#![allow(clippy::needless_range_loop)]

use robot_control::diffeo_ds::neural_field::{Activation, Network, NetworkSpec};
use robot_control::diffeo_ds::ode_solvers::Method;
use robot_control::diffeo_ds::pose;
use robot_control::diffeo_ds::{
    DiffeoDs, Flow, Frame, Integration, LatentDynamics, Normalization, SavedModel,
};
use robot_control::franka_kin::{Arm, JointVector};
use robot_control::{Command, ControlError, Controller, ControllerConfig};

/// A seeded random MLP field of dimension `d` (`layers` × `width`).
pub fn mlp(d: usize, layers: usize, width: usize, seed: u64) -> Network {
    Network::new(NetworkSpec {
        seed,
        ..NetworkSpec::mlp(d, layers, width, Activation::Tanh)
    })
    .unwrap()
}

/// RK4 × 10, the default.
pub fn rk4() -> Integration {
    Integration::Fixed {
        method: Method::Rk4,
        steps: 10,
    }
}

/// A model of dimension `d` in normalised coordinates (x_task = scale x + offset) whose target
/// is `target_task`; the flow is pinned at the (normalised) target, the latent gain is `gain`.
pub fn model(
    d: usize,
    target_task: &[f64],
    scale: f64,
    gain: f64,
    layers: usize,
    width: usize,
    seed: u64,
) -> SavedModel {
    let flow = Flow::pinned(mlp(d, layers, width, seed), rk4(), vec![0.0; d]).unwrap();
    let ds = DiffeoDs::new(
        flow,
        LatentDynamics::isotropic(d, gain).unwrap(),
        vec![0.0; d],
    )
    .unwrap();
    SavedModel {
        ds,
        normalization: Some(Normalization {
            scale,
            offset: target_task.to_vec(),
            unit: match d {
                3 => "m",
                6 => "m, rad",
                _ => "rad",
            }
            .into(),
        }),
        data: None,
    }
}

/// A 6-D pose model whose target is the tool pose of `arm` at `q_target`, and its frame.
pub fn pose_model(
    arm: &Arm,
    q_target: &[f64; 7],
    layers: usize,
    width: usize,
    seed: u64,
) -> (SavedModel, Frame) {
    let t = arm
        .forward_kinematics(&JointVector::from(*q_target))
        .unwrap();
    let p = t.translation.vector;
    let m = t.rotation.matrix();
    let r: pose::Matrix3 = std::array::from_fn(|i| std::array::from_fn(|j| m[(i, j)]));
    let q_star = pose::quaternion_from_matrix(&r);
    let target = [p.x, p.y, p.z, 0.0, 0.0, 0.0];
    (
        model(6, &target, 0.5, 2.0, layers, width, seed),
        Frame::Pose {
            target_orientation: q_star,
        },
    )
}

/// A 3-D Cartesian model whose target is the tool position of `arm` at `q_target`.
pub fn cartesian_model(
    arm: &Arm,
    q_target: &[f64; 7],
    layers: usize,
    width: usize,
    seed: u64,
) -> SavedModel {
    let p = arm
        .forward_kinematics(&JointVector::from(*q_target))
        .unwrap()
        .translation
        .vector;
    model(3, &[p.x, p.y, p.z], 0.5, 2.0, layers, width, seed)
}

/// Largest ratios of |q̇|, |q̈|, |q⃛| to the limits, and the smallest distance to a position
/// limit, over a commanded sequence.
#[derive(Debug, Default, Clone, Copy)]
pub struct LimitReport {
    pub velocity: f64,
    pub acceleration: f64,
    pub jerk: f64,
    pub position_margin: f64,
}

/// A kinematic simulation at 1 kHz: q += q̇ dt with the commanded q̇ (joint mode), checking the
/// limits of every command.
pub struct Sim {
    pub q: [f64; 7],
    dq: [f64; 7],
    ddq: [f64; 7],
    pub report: LimitReport,
}

impl Sim {
    pub fn new(q: [f64; 7]) -> Self {
        Self {
            q,
            dq: [0.0; 7],
            ddq: [0.0; 7],
            report: LimitReport {
                position_margin: f64::INFINITY,
                ..LimitReport::default()
            },
        }
    }

    /// Applies one commanded joint velocity for `dt`.
    pub fn apply(&mut self, arm: &Arm, dq: &[f64; 7], dt: f64) {
        let lim = arm.limits();
        for i in 0..7 {
            let ddq = (dq[i] - self.dq[i]) / dt;
            let jerk = (ddq - self.ddq[i]) / dt;
            let r = &mut self.report;
            r.velocity = r.velocity.max(dq[i].abs() / lim.dq_max[i]);
            r.acceleration = r.acceleration.max(ddq.abs() / lim.ddq_max[i]);
            r.jerk = r.jerk.max(jerk.abs() / lim.dddq_max[i]);
            self.q[i] += dq[i] * dt;
            r.position_margin = r
                .position_margin
                .min(self.q[i] - lim.q_min[i])
                .min(lim.q_max[i] - self.q[i]);
            self.dq[i] = dq[i];
            self.ddq[i] = ddq;
        }
    }

    /// Runs `ticks` ticks of `controller` in joint mode.
    pub fn run(
        &mut self,
        controller: &mut Controller,
        ticks: usize,
    ) -> Result<Command, ControlError> {
        let arm = controller.arm().clone();
        let dt = controller.config().dt;
        let mut last = Command::default();
        for _ in 0..ticks {
            last = *controller.tick(&self.q, None)?;
            self.apply(&arm, &last.joint_velocity, dt);
        }
        Ok(last)
    }
}

/// A controller of `model` in `frame` with `config`.
pub fn controller(
    model: SavedModel,
    frame: Frame,
    arm: Arm,
    config: ControllerConfig,
) -> Controller {
    Controller::with_frame(model, frame, arm, config).unwrap()
}

/// A 7-D joint-space model whose target is `q_target` (normalised with scale 1 about it).
pub fn joint_model(q_target: &[f64; 7], layers: usize, width: usize, seed: u64) -> SavedModel {
    model(7, q_target, 1.0, 2.0, layers, width, seed)
}
