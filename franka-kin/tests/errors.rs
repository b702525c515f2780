//! Bad input gives typed errors, never panics or NaN.

use franka_kin::{
    Arm, DampingSchedule, IkConfig, JointLimits, JointVector, KinError, Pose, READY_POSE,
    StepLimits, Task, VelocityIkConfig, pose_from_row_major,
};
use nalgebra::{Matrix3, Rotation3, Translation3, Vector3, Vector6};

fn ready() -> JointVector {
    JointVector::from(READY_POSE)
}

#[test]
fn non_finite_joint_values() {
    let arm = Arm::panda();
    let mut q = ready();
    q[4] = f64::NAN;
    assert_eq!(
        arm.forward_kinematics(&q),
        Err(KinError::NonFinite {
            what: "q",
            index: 4
        })
    );
    q[4] = f64::INFINITY;
    assert!(matches!(
        arm.jacobian(&q),
        Err(KinError::NonFinite { index: 4, .. })
    ));
    assert!(matches!(
        arm.kinematics(&q),
        Err(KinError::NonFinite { .. })
    ));
    assert!(matches!(
        arm.manipulability(&q),
        Err(KinError::NonFinite { .. })
    ));
}

#[test]
fn joints_outside_limits() {
    let arm = Arm::panda();
    let mut q = ready();
    q[3] = 0.0; // q4_max = −0.0698
    // FK and the Jacobian evaluate the configuration and name the violating joint.
    let kin = arm.kinematics(&q).unwrap();
    assert!(!kin.within_limits());
    assert_eq!(kin.violations.joints().collect::<Vec<_>>(), vec![3]);
    assert!(!kin.to_arrays().within_limits);
    assert!(arm.forward_kinematics(&q).is_ok() && arm.jacobian(&q).is_ok());
    assert!(arm.kinematics(&ready()).unwrap().within_limits());
    // Commanding motion from there is refused, with the joint and its limits.
    let v = Task::Position(Vector3::new(0.1, 0.0, 0.0));
    match arm.velocity_ik(&q, &v, &VelocityIkConfig::default(), None) {
        Err(KinError::OutsideLimits {
            joint,
            value,
            min,
            max,
        }) => {
            assert_eq!(joint, 3);
            assert_eq!(value.to_bits(), 0.0f64.to_bits());
            assert!((min + 3.0718).abs() < 1e-15 && (max + 0.0698).abs() < 1e-15);
        }
        other => panic!("{other:?}"),
    }
    // The FR3's q6 range starts at 0.4398: the Panda's q6 = 0.1 is outside it.
    let mut q = ready();
    q[5] = 0.1;
    assert!(Arm::panda().kinematics(&q).unwrap().within_limits());
    let fr3 = Arm::fr3().kinematics(&q).unwrap();
    assert_eq!(fr3.violations.joints().collect::<Vec<_>>(), vec![5]);
    assert!(matches!(
        Arm::fr3().velocity_ik(&q, &v, &VelocityIkConfig::default(), None),
        Err(KinError::OutsideLimits { joint: 5, .. })
    ));
}

#[test]
fn bad_poses() {
    let id = [
        1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0,
    ];
    assert!(pose_from_row_major(&id).is_ok());
    assert_eq!(
        pose_from_row_major(&id[..12]),
        Err(KinError::WrongLength {
            what: "pose (row-major 4×4)",
            expected: 16,
            got: 12
        })
    );
    assert!(matches!(
        franka_kin::joints_from_slice(&[0.0; 8]),
        Err(KinError::WrongLength {
            what: "q",
            expected: 7,
            got: 8
        })
    ));
    let mut p = id;
    p[0] = 2.0; // not orthonormal
    assert!(matches!(
        pose_from_row_major(&p),
        Err(KinError::InvalidPose { .. })
    ));
    let mut p = id;
    p[0] = -1.0; // reflection
    assert!(matches!(
        pose_from_row_major(&p),
        Err(KinError::InvalidPose { .. })
    ));
    let mut p = id;
    p[12] = 0.5; // last row
    assert!(matches!(
        pose_from_row_major(&p),
        Err(KinError::InvalidPose { .. })
    ));
    let mut p = id;
    p[7] = f64::NAN;
    assert!(matches!(
        pose_from_row_major(&p),
        Err(KinError::NonFinite {
            what: "pose",
            index: 7
        })
    ));
}

#[test]
fn velocity_ik_bad_inputs() {
    let arm = Arm::panda();
    let q = ready();
    let cfg = VelocityIkConfig::default();
    let bad = Task::Twist(Vector6::new(0.0, f64::NAN, 0.0, 0.0, 0.0, 0.0));
    assert!(matches!(
        arm.velocity_ik(&q, &bad, &cfg, None),
        Err(KinError::NonFinite {
            what: "task",
            index: 1
        })
    ));
    let ok = Task::Position(Vector3::new(0.1, 0.0, 0.0));
    let step = StepLimits::new(0.0);
    assert!(matches!(
        arm.velocity_ik(&q, &ok, &cfg, Some(&step)),
        Err(KinError::InvalidParameter { name: "dt", .. })
    ));
    let cfg = VelocityIkConfig {
        damping: DampingSchedule {
            sigma_threshold: -1.0,
            max_damping: 0.1,
        },
        ..VelocityIkConfig::default()
    };
    assert!(matches!(
        arm.velocity_ik(&q, &ok, &cfg, None),
        Err(KinError::InvalidParameter {
            name: "sigma_threshold",
            ..
        })
    ));
}

#[test]
fn position_ik_bad_inputs() {
    let arm = Arm::panda();
    let cfg = IkConfig::default();
    let nan = Pose::from_parts(Translation3::new(f64::NAN, 0.0, 0.5), Rotation3::identity());
    assert!(matches!(
        arm.inverse_kinematics(&nan, None, &cfg),
        Err(KinError::NonFinite { .. })
    ));
    let skew = Pose::from_parts(
        Translation3::new(0.3, 0.0, 0.5),
        Rotation3::from_matrix_unchecked(Matrix3::from_diagonal_element(2.0)),
    );
    assert!(matches!(
        arm.inverse_kinematics(&skew, None, &cfg),
        Err(KinError::InvalidPose { .. })
    ));
    let target = arm.forward_kinematics(&ready()).unwrap();
    let mut q0 = ready();
    q0[0] = 3.0;
    assert!(matches!(
        arm.inverse_kinematics(&target, Some(&q0), &cfg),
        Err(KinError::OutsideLimits { joint: 0, .. })
    ));
    let cfg = IkConfig {
        max_attempts: 0,
        ..IkConfig::default()
    };
    assert!(matches!(
        arm.inverse_kinematics(&target, None, &cfg),
        Err(KinError::InvalidParameter { .. })
    ));
}

#[test]
fn malformed_limit_tables_and_jacobians() {
    for lim in [
        JointLimits::PANDA,
        JointLimits::FR3,
        JointLimits::FR3_RECTANGULAR,
    ] {
        assert!(lim.validate().is_ok());
    }
    let mut bad = JointLimits::PANDA;
    bad.q_min[2] = 3.0; // above q_max
    assert!(matches!(
        bad.validate(),
        Err(KinError::InvalidParameter { name: "q_min", .. })
    ));
    let mut bad = JointLimits::PANDA;
    bad.ddq_max[0] = f64::NAN;
    assert!(matches!(
        bad.validate(),
        Err(KinError::InvalidParameter {
            name: "ddq_max",
            ..
        })
    ));
    assert!(std::panic::catch_unwind(|| Arm::panda().with_limits(bad)).is_err());

    // A finite but overflowing Jacobian handed in by the caller: an error, not a hang or NaN.
    let arm = Arm::panda();
    let huge = franka_kin::Jacobian::from_element(1e200);
    let task = Task::Twist(Vector6::repeat(0.1));
    let r =
        arm.velocity_ik_with_jacobian(&ready(), &huge, &task, &VelocityIkConfig::default(), None);
    assert!(matches!(
        r,
        Err(KinError::InvalidParameter {
            name: "jacobian",
            ..
        })
    ));
}
