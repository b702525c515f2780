//! Position IK: success rate on reachable targets, typed failure on unreachable ones.

use franka_kin::{Arm, IkConfig, JointVector, KinError, Pose, Tool, pose_distance};
use nalgebra::Translation3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::common::uniform_config;

/// 1 000 targets from FK of uniform random configurations within the limits, solved from
/// the default initial guess: at least 99.5 % converge, each with an FK-verified pose error
/// ≤ 1e-6 m / 1e-6 rad and a configuration inside the limits. (Timings: see the
/// `ik_stats` example and docs/speed.md; none are asserted here.)
#[test]
fn solves_random_reachable_targets() {
    for tool in [Tool::Flange, Tool::FrankaHand] {
        let arm = Arm::panda().with_tool(tool);
        let mut rng = ChaCha8Rng::seed_from_u64(2026);
        let cfg = IkConfig::default();
        let n = 1000;
        let mut ok = 0;
        for _ in 0..n {
            let q_true = uniform_config(arm.limits(), &mut rng);
            let target = arm.forward_kinematics(&q_true).unwrap();
            if let Ok(sol) = arm.inverse_kinematics(&target, None, &cfg) {
                assert!(arm.limits().contains(&sol.q));
                let (dp, dr) = pose_distance(&arm.forward_kinematics(&sol.q).unwrap(), &target);
                assert!(
                    dp <= 1e-6 && dr <= 1e-6,
                    "reported success with error {dp:e} m, {dr:e} rad"
                );
                assert!((dp - sol.position_error).abs() < 1e-12);
                ok += 1;
            }
        }
        assert!(ok * 1000 >= 995 * n, "{tool:?}: only {ok}/{n} solved");
    }
}

/// A target 2 m from the base is beyond the Panda's ~0.855 m reach: a typed error carrying
/// the best residual, not a panic or a wrong answer.
#[test]
fn unreachable_target_is_a_typed_error() {
    let arm = Arm::panda();
    let target = Pose::from_parts(
        Translation3::new(2.0, 0.0, 0.5),
        nalgebra::Rotation3::identity(),
    );
    let cfg = IkConfig {
        max_attempts: 5,
        ..IkConfig::default()
    };
    match arm.inverse_kinematics(&target, None, &cfg) {
        Err(KinError::Unreachable {
            attempts,
            position_error,
            ..
        }) => {
            assert_eq!(attempts, 5);
            assert!(position_error > 1.0, "best residual {position_error}");
        }
        other => panic!("expected Unreachable, got {other:?}"),
    }
}

/// Same seed, same answer, bit for bit; the initial guess is honoured.
#[test]
fn deterministic_and_uses_initial_guess() {
    let arm = Arm::panda();
    let q_true = JointVector::from([1.0, 0.5, -0.7, -1.2, 0.9, 2.2, -1.0]);
    let target = arm.forward_kinematics(&q_true).unwrap();
    let cfg = IkConfig::default();
    let a = arm.inverse_kinematics(&target, None, &cfg).unwrap();
    let b = arm.inverse_kinematics(&target, None, &cfg).unwrap();
    assert_eq!(a.q.map(f64::to_bits), b.q.map(f64::to_bits));
    // Starting at the answer converges immediately.
    let c = arm
        .inverse_kinematics(&target, Some(&q_true), &cfg)
        .unwrap();
    assert_eq!(c.iterations, 0);
    assert_eq!(c.attempts, 1);
    // A nearby start converges without restarting and stays near it (the arm is redundant,
    // so it lands on the self-motion manifold through q_true, not necessarily on q_true).
    let d = arm
        .inverse_kinematics(&target, Some(&(q_true + JointVector::repeat(0.02))), &cfg)
        .unwrap();
    assert_eq!(d.attempts, 1);
    assert!(
        (d.q - q_true).norm() < 0.1,
        "moved {}",
        (d.q - q_true).norm()
    );
}

/// Position-only IK on 1 000 reachable points (FK positions of random configurations).
#[test]
fn solves_random_reachable_positions() {
    let arm = Arm::panda().with_tool(Tool::FrankaHand);
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let cfg = IkConfig::default();
    let n = 1000;
    let mut ok = 0;
    for _ in 0..n {
        let q_true = uniform_config(arm.limits(), &mut rng);
        let p = arm.forward_kinematics(&q_true).unwrap().translation.vector;
        if let Ok(sol) = arm.inverse_kinematics_position(&p, None, &cfg) {
            assert!(arm.limits().contains(&sol.q));
            let got = arm.forward_kinematics(&sol.q).unwrap().translation.vector;
            assert!((got - p).norm() <= 1e-6);
            assert_eq!(sol.orientation_error.to_bits(), 0.0f64.to_bits());
            ok += 1;
        }
    }
    assert!(ok * 1000 >= 995 * n, "only {ok}/{n} solved");
}
