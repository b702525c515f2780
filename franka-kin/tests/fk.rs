//! Forward kinematics against published values.

use approx::assert_abs_diff_eq;
use franka_kin::{Arm, JointVector, READY_POSE, RobotModel, Tool};
use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};
use proptest::prelude::*;

use crate::common::config_within;

fn assert_vec_eq(a: &Vector3<f64>, b: &Vector3<f64>, tol: f64) {
    for k in 0..3 {
        assert_abs_diff_eq!(a[k], b[k], epsilon = tol);
    }
}

fn assert_mat_eq(a: &Matrix3<f64>, b: &Matrix3<f64>, tol: f64) {
    for (x, y) in a.iter().zip(b.iter()) {
        assert_abs_diff_eq!(*x, *y, epsilon = tol);
    }
}

/// Franka's DH table: at q = 0 the flange is at (0.088, 0, 0.926) m, z axis pointing down
/// (x = 0.0825 − 0.0825 + 0.088, z = 0.333 + 0.316 + 0.384 − 0.107). FK evaluates it with the
/// Panda's own limits, reporting joint 4 (index 3, q4_max = −0.0698) as the only violation.
#[test]
fn flange_at_zero_configuration_matches_documentation() {
    let arm = Arm::panda();
    let kin = arm.kinematics(&JointVector::zeros()).unwrap();
    assert_eq!(kin.violations.joints().collect::<Vec<_>>(), vec![3]);
    assert_eq!(
        kin.pose,
        arm.forward_kinematics(&JointVector::zeros()).unwrap()
    );
    let t = kin.pose;
    assert_vec_eq(
        &t.translation.vector,
        &Vector3::new(0.088, 0.0, 0.926),
        1e-12,
    );
    assert_mat_eq(
        t.rotation.matrix(),
        &Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0)),
        1e-12,
    );
}

/// Joint-axis positions at q = 0 as tabulated independently (screw-axis form) by the
/// Explicit robotics library's Franka page
/// (<https://explicit-robotics.github.io/exp_robot/franka.html>, "Point on Joint Twist Axis"):
/// J1/J2 (0, 0, 0.333), J3 (0, 0, 0.649), J4 (0.0825, 0, 0.649), J5/J6 (0, 0, 1.033),
/// J7 (0.088, 0, 1.033); axis lines along z, y, z, y, z, y, z. (That page orients the y axes
/// of joints 2, 4, 6 the opposite way, a sign convention; the lines are what must agree.)
#[test]
fn joint_axes_at_zero_match_screw_table() {
    let frames = Arm::panda().link_frames(&JointVector::zeros()).unwrap();
    let points = [
        [0.0, 0.0, 0.333],
        [0.0, 0.0, 0.333],
        [0.0, 0.0, 0.649],
        [0.0825, 0.0, 0.649],
        [0.0, 0.0, 1.033],
        [0.0, 0.0, 1.033],
        [0.088, 0.0, 1.033],
    ];
    let axes = [
        [0.0, 0.0, 1.0],
        [0.0, -1.0, 0.0],
        [0.0, 0.0, 1.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, -1.0],
    ];
    for i in 0..7 {
        let f = &frames.joints[i];
        let z = f.rotation.matrix().column(2).into_owned();
        assert!(
            z.cross(&Vector3::from(axes[i])).norm() < 1e-12,
            "joint {} axis",
            i + 1
        );
        // The frame origin lies on the joint axis: the tabulated point minus the origin is
        // parallel to the axis.
        let d = Vector3::from(points[i]) - f.translation.vector;
        assert!(
            d.cross(&z).norm() < 1e-12,
            "joint {} origin off its axis",
            i + 1
        );
    }
}

/// Ready pose q = (0, −π/4, 0, −3π/4, 0, π/2, π/4). Independent value: MoveIt's Panda model
/// (`moveit_resources_panda_description`, `panda_link8` = flange) at its `ready` state gives
/// position (0.306891, 0, 0.590282) m and orientation quaternion (x, y, z, w) =
/// (0.92388, −0.382683, 0, 0); see the crate README for the sources.
#[test]
fn flange_at_ready_pose_matches_moveit() {
    let t = Arm::panda()
        .forward_kinematics(&JointVector::from(READY_POSE))
        .unwrap();
    assert_vec_eq(
        &t.translation.vector,
        &Vector3::new(0.306891, 0.0, 0.590282),
        1e-6,
    );
    let q = UnitQuaternion::from_quaternion(Quaternion::new(0.0, 0.92388, -0.382683, 0.0));
    assert_mat_eq(t.rotation.matrix(), q.to_rotation_matrix().matrix(), 2e-6);
}

/// The Franka Hand TCP at the ready pose: 0.1034 m below the flange, hand x axis along the
/// base x axis (the flange is turned by q7 = π/4 and the hand back by −π/4).
#[test]
fn hand_tcp_at_ready_pose() {
    let t = Arm::panda()
        .with_tool(Tool::FrankaHand)
        .forward_kinematics(&JointVector::from(READY_POSE))
        .unwrap();
    assert_vec_eq(
        &t.translation.vector,
        &Vector3::new(0.306891, 0.0, 0.590282 - 0.1034),
        1e-6,
    );
    assert_mat_eq(
        t.rotation.matrix(),
        &Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0)),
        1e-12,
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Tool frames compose: ⁰T_hand = ⁰T_F · ᶠT_hand, and all reported rotations are proper.
    #[test]
    fn tool_frame_composes_with_flange(q in config_within(franka_kin::JointLimits::PANDA, 0.0)) {
        let arm = Arm::panda().with_tool(Tool::FrankaHand);
        let frames = arm.link_frames(&q).unwrap();
        let composed = frames.flange * arm.flange_to_tool();
        let tool = arm.forward_kinematics(&q).unwrap();
        prop_assert!((composed.to_homogeneous() - tool.to_homogeneous()).abs().max() < 1e-14);
        prop_assert!((frames.tool.to_homogeneous() - tool.to_homogeneous()).abs().max() < 1e-15);
        for f in frames.joints.iter().chain([&frames.flange, &frames.tool]) {
            let r = f.rotation.matrix();
            prop_assert!((r.transpose() * r - Matrix3::identity()).abs().max() < 1e-13);
            prop_assert!((r.determinant() - 1.0).abs() < 1e-13);
        }
    }

    /// The FR3 shares the Panda's DH table: same FK wherever both sets of limits allow.
    #[test]
    fn fr3_and_panda_share_kinematics(q in config_within(franka_kin::JointLimits::FR3_RECTANGULAR, 0.0)) {
        let p = Arm::panda();
        let f = Arm::new(RobotModel::Fr3, Tool::Flange);
        if p.limits().contains(&q) {
            let a = p.forward_kinematics(&q).unwrap().to_homogeneous();
            let b = f.forward_kinematics(&q).unwrap().to_homogeneous();
            prop_assert!((a - b).abs().max() < 1e-15);
        }
    }
}
