//! Per-tick latency inside a closed loop: the controller drives a kinematic simulation of an FR3
//! with the Franka Hand (q integrated with the commanded q̇ at 1 kHz) for 20 000 ticks per
//! configuration, and each `tick` call is timed with `Instant`. Prints p50, p99, p99.9 and max
//! in µs for a 6-D pose and a 3-D Cartesian model (MLP 3 × 64, RK4 × 10), in both command modes
//! and the `Tangent` and `BackwardJacobian` modes of f(x), and the same figures for f(x) alone.
//!
//! `cargo run --release -p odemorph-robot-control --example latency`

use std::time::Instant;

use robot_control::diffeo_ds::{Frame, JacobianMode};
use robot_control::franka_kin::{Arm, READY_POSE, Tool};
use robot_control::sim::SimulatedArm;
use robot_control::{CommandMode, ControllerConfig};

#[path = "../tests/common.rs"]
mod common;

const TICKS: usize = 20_000;

fn main() {
    let arm = Arm::fr3().with_tool(Tool::FrankaHand);
    let target: [f64; 7] = std::array::from_fn(|i| READY_POSE[i] + 0.2);
    println!("configuration,p50_us,p99_us,p99.9_us,max_us");
    for (mode, mode_name, jacobian_mode) in [
        (
            CommandMode::JointVelocity,
            "joint-velocity",
            JacobianMode::Tangent,
        ),
        (
            CommandMode::CartesianVelocity,
            "cartesian-velocity",
            JacobianMode::Tangent,
        ),
        (
            CommandMode::JointVelocity,
            "joint-velocity",
            JacobianMode::BackwardJacobian,
        ),
        (
            CommandMode::CartesianVelocity,
            "cartesian-velocity",
            JacobianMode::BackwardJacobian,
        ),
    ] {
        let config = ControllerConfig {
            mode,
            jacobian_mode,
            ..ControllerConfig::default()
        };
        let (pose, pose_frame) = common::pose_model(&arm, &target, 3, 64, 1);
        let cart = common::cartesian_model(&arm, &target, 3, 64, 2);
        for (model, frame) in [(pose, pose_frame), (cart, Frame::Cartesian)] {
            let name = format!("{}/{mode_name}/{jacobian_mode}", frame.name());
            let mut controller = common::controller(model, frame, arm.clone(), config);
            if mode == CommandMode::JointVelocity {
                // f(x) alone at the start's model coordinates, for the share of the tick it takes.
                let ds = controller.ds();
                let (d, mut ws) = (ds.dim(), ds.workspace());
                let x: Vec<f64> = (0..d).map(|i| 0.3 - 0.1 * i as f64).collect();
                let mut f = vec![0.0; d];
                let mut times: Vec<f64> = (0..TICKS)
                    .map(|_| {
                        let start = Instant::now();
                        ds.velocity_into(&x, jacobian_mode, &mut f, &mut ws)
                            .expect("f(x)");
                        start.elapsed().as_secs_f64() * 1e6
                    })
                    .collect();
                times.sort_by(f64::total_cmp);
                println!(
                    "{}-D f(x) only/{jacobian_mode},{:.1},{:.1},{:.1},{:.1}",
                    d,
                    times[TICKS / 2],
                    times[TICKS * 99 / 100],
                    times[TICKS * 999 / 1000],
                    times[TICKS - 1]
                );
            }
            let mut sim = SimulatedArm::new(*arm.limits(), READY_POSE);
            let mut times = Vec::with_capacity(TICKS);
            for _ in 0..TICKS {
                let start = Instant::now();
                let cmd = *controller.tick(sim.q(), None).expect("tick");
                times.push(start.elapsed().as_secs_f64() * 1e6);
                if mode == CommandMode::JointVelocity {
                    sim.apply(&cmd.joint_velocity, config.dt);
                }
            }
            times.sort_by(f64::total_cmp);
            let at = |p: f64| times[((TICKS as f64 * p) as usize).min(TICKS - 1)];
            println!(
                "{name},{:.1},{:.1},{:.1},{:.1}",
                at(0.5),
                at(0.99),
                at(0.999),
                times[TICKS - 1]
            );
        }
    }
}
