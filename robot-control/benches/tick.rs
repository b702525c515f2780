//! Tick latency of the controller: the default network (MLP 3 × 64, RK4 × 10 steps each way,
//! `Tangent` mode), a 6-D pose model and a 3-D Cartesian model, in joint-velocity and
//! Cartesian-velocity mode, at a configuration away from the target.

use criterion::{Criterion, criterion_group, criterion_main};
use robot_control::diffeo_ds::Frame;
use robot_control::franka_kin::{Arm, READY_POSE, Tool};
use robot_control::{CommandMode, ControllerConfig};

#[path = "../tests/common.rs"]
mod common;

fn tick(c: &mut Criterion) {
    let arm = Arm::fr3().with_tool(Tool::FrankaHand);
    let target: [f64; 7] = std::array::from_fn(|i| READY_POSE[i] + 0.2);
    let mut group = c.benchmark_group("tick");
    for (mode, mode_name) in [
        (CommandMode::JointVelocity, "joint-velocity"),
        (CommandMode::CartesianVelocity, "cartesian-velocity"),
    ] {
        let config = ControllerConfig {
            mode,
            ..ControllerConfig::default()
        };
        let (pose, pose_frame) = common::pose_model(&arm, &target, 3, 64, 1);
        let cart = common::cartesian_model(&arm, &target, 3, 64, 2);
        for (model, frame) in [(pose, pose_frame), (cart, Frame::Cartesian)] {
            let name = format!("{}/{mode_name}", frame.name());
            let mut controller = common::controller(model, frame, arm.clone(), config);
            group.bench_function(name, |b| {
                b.iter(|| {
                    // The limiters' memory is reset so every iteration computes the same tick.
                    controller.reset();
                    *controller.tick(&READY_POSE, None).unwrap()
                })
            });
        }
    }
    group.finish();
}

criterion_group!(benches, tick);
criterion_main!(benches);
