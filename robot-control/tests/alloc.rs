//! The per-tick path does not allocate: dhat's counting global allocator sees no allocation in
//! 2 000 ticks of each frame (cartesian, pose, joint) and mode (MLP 3 × 64, RK4 × 10; also with a
//! learned speed network),
//! nor in the stop ramp, after the controller is built.

#[path = "common.rs"]
mod common;

use robot_control::diffeo_ds::neural_field::Activation;
use robot_control::diffeo_ds::{Frame, speed_network};
use robot_control::franka_kin::{Arm, READY_POSE, Tool};
use robot_control::sim::SimulatedArm;
use robot_control::{CommandMode, ControllerConfig};

#[global_allocator]
static GLOBAL: dhat::Alloc = dhat::Alloc;

/// Blocks allocated so far (this binary has no test harness: its one thread is the ticks').
fn allocations() -> u64 {
    dhat::HeapStats::get().total_blocks
}

fn main() {
    ticks_do_not_allocate();
    println!("ticks_do_not_allocate: ok");
}

fn ticks_do_not_allocate() {
    let _profiler = dhat::Profiler::builder().testing().build();
    let arm = Arm::panda().with_tool(Tool::FrankaHand);
    let target: [f64; 7] = std::array::from_fn(|i| READY_POSE[i] + 0.2);
    for mode in [CommandMode::JointVelocity, CommandMode::CartesianVelocity] {
        let config = ControllerConfig {
            mode,
            ..ControllerConfig::default()
        };
        let (pose, frame) = common::pose_model(&arm, &target, 3, 64, 1);
        let cart = common::cartesian_model(&arm, &target, 3, 64, 2);
        // A model with a learned speed s(x) = exp(σ(x)) evaluates a second network per tick.
        let (mut fast, fast_frame) = common::pose_model(&arm, &target, 3, 64, 3);
        let sigma = speed_network(6, 2, 16, Activation::Tanh, 4).unwrap();
        fast.ds = fast.ds.with_speed(sigma).unwrap();
        let mut models = vec![(pose, frame), (cart, Frame::Cartesian), (fast, fast_frame)];
        if mode == CommandMode::JointVelocity {
            models.push((common::joint_model(&target, 3, 64, 5), Frame::Joint));
        }
        for (model, frame) in models {
            let name = format!(
                "{} (speed network: {})",
                frame.name(),
                model.ds.speed_network().is_some()
            );
            let mut c = common::controller(model, frame, arm.clone(), config);
            let mut sim = SimulatedArm::new(*arm.limits(), READY_POSE);
            let before = allocations();
            for _ in 0..2_000 {
                let cmd = *c.tick(sim.q(), None).unwrap();
                if mode == CommandMode::JointVelocity {
                    sim.apply(&cmd.joint_velocity, config.dt);
                }
            }
            while !c.is_stopped() {
                c.stop_tick(sim.q()).unwrap();
            }
            let during = allocations() - before;
            assert_eq!(
                during, 0,
                "{mode:?}, {name} model: {during} allocations in the ticks"
            );
        }
    }
}
