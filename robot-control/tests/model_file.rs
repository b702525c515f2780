//! A pose model written to a model file with its data record loads into a controller that
//! reads its frame from the record and drives the simulated arm to the recorded target.

use robot_control::diffeo_ds::{DataRecord, DataSource, SavedModel};
use robot_control::franka_kin::{Arm, JointVector, READY_POSE, Tool, pose_distance};
use robot_control::sim::SimulatedArm;
use robot_control::{Controller, ControllerConfig};

use crate::common::pose_model;

#[test]
fn a_saved_pose_model_drives_the_arm_from_its_file() {
    let arm = Arm::fr3().with_tool(Tool::FrankaHand);
    let q_target: [f64; 7] = std::array::from_fn(|i| READY_POSE[i] - 0.15);
    let (mut model, frame) = pose_model(&arm, &q_target, 2, 16, 21);
    model.data = Some(DataRecord {
        source: DataSource::Files {
            names: vec!["recorded.csv".into()],
        },
        sha256: "ab".repeat(32),
        dim: 6,
        frame,
    });
    let dir = std::env::temp_dir().join(format!("robot-control-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("pose.json");
    model.save(&path).unwrap();
    let loaded = SavedModel::load(&path).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    let mut c = Controller::new(loaded, arm.clone(), ControllerConfig::default()).unwrap();
    let mut sim = SimulatedArm::new(*arm.limits(), READY_POSE);
    sim.drive(&mut c, 8_000).unwrap();
    let target = arm
        .forward_kinematics(&JointVector::from(q_target))
        .unwrap();
    let reached = arm
        .forward_kinematics(&JointVector::from(*sim.q()))
        .unwrap();
    let (dp, dr) = pose_distance(&reached, &target);
    assert!(dp <= 1e-3 && dr <= 0.01, "ended {dp} m, {dr} rad away");
}
