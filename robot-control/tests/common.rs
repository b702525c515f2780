//! Shared builders: random (untrained) models with pinned flows, and controllers of them.

#![allow(dead_code)]

use robot_control::diffeo_ds::neural_field::{Activation, Network, NetworkSpec};
use robot_control::diffeo_ds::ode_solvers::Method;
use robot_control::diffeo_ds::pose;
use robot_control::diffeo_ds::{
    DiffeoDs, Flow, Frame, Integration, LatentDynamics, Normalization, SavedModel,
};
use robot_control::franka_kin::{Arm, JointVector};
use robot_control::{Controller, ControllerConfig};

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
