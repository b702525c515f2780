//! Velocity IK: task reproduction, boundedness near singularities, null-space isolation,
//! direction-preserving limit scaling.

use franka_kin::{
    Arm, DampingSchedule, JointLimits, JointVector, NullSpaceObjective, READY_POSE, StepLimits,
    Task, Tool, VelocityIkConfig,
};
use nalgebra::{SVD, Vector3, Vector6};
use proptest::prelude::*;

use crate::common::{config_within, unlimited};

fn twist() -> impl Strategy<Value = Vector6<f64>> {
    proptest::array::uniform6(-1.0..1.0f64).prop_map(Vector6::from)
}

fn with_rest() -> VelocityIkConfig {
    VelocityIkConfig {
        null_space: Some(NullSpaceObjective::toward(JointVector::from(READY_POSE))),
        ..VelocityIkConfig::default()
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Away from singularities (σ_min ≥ ε, so λ = 0): J q̇ = ẋ, with or without the null-space
    /// term, for the full twist and for the position-only task.
    #[test]
    fn reproduces_commanded_twist(
        q in config_within(JointLimits::PANDA, 0.0),
        x in twist(),
        hand in any::<bool>(),
    ) {
        let arm = if hand { Arm::panda().with_tool(Tool::FrankaHand) } else { Arm::panda() };
        let j = arm.jacobian(&q).unwrap();
        for cfg in [VelocityIkConfig::default(), with_rest()] {
            let out = arm.velocity_ik(&q, &Task::Twist(x), &cfg, None).unwrap();
            prop_assume!(out.sigma_min >= cfg.damping.sigma_threshold);
            prop_assert_eq!(out.damping.to_bits(), 0.0f64.to_bits());
            let err = (j * out.dq - x).norm();
            prop_assert!(err <= 1e-10 * (1.0 + x.norm()), "twist error {:e}", err);

            let v = x.fixed_rows::<3>(0).into_owned();
            let out = arm.velocity_ik(&q, &Task::Position(v), &cfg, None).unwrap();
            if out.sigma_min >= cfg.damping.sigma_threshold {
                let err = ((j * out.dq).fixed_rows::<3>(0) - v).norm();
                prop_assert!(err <= 1e-10 * (1.0 + v.norm()), "position error {:e}", err);
            }
        }
    }

    /// The null-space part does not move the task: J q̇_null = 0 whenever λ = 0.
    #[test]
    fn null_space_motion_leaves_task_untouched(
        q in config_within(JointLimits::PANDA, 0.0),
        rest in config_within(JointLimits::PANDA, 0.0),
    ) {
        let arm = Arm::panda();
        let j = arm.jacobian(&q).unwrap();
        let cfg = VelocityIkConfig {
            null_space: Some(NullSpaceObjective::toward(rest)),
            ..VelocityIkConfig::default()
        };
        let out = arm.velocity_ik(&q, &Task::Twist(Vector6::zeros()), &cfg, None).unwrap();
        prop_assume!(out.damping == 0.0);
        prop_assert!(out.null_dq.norm() > 0.0 || (q - rest).norm() < 1e-12);
        prop_assert!((j * out.null_dq).norm() <= 1e-12 * (1.0 + out.null_dq.norm()));
        let out = arm.velocity_ik(&q, &Task::Position(Vector3::zeros()), &cfg, None).unwrap();
        if out.damping == 0.0 {
            prop_assert!((j * out.null_dq).fixed_rows::<3>(0).norm() <= 1e-12 * (1.0 + out.null_dq.norm()));
        }
    }

    /// Scaling keeps the task direction (J q̇ = s ẋ) and the velocity / acceleration /
    /// position limits of the step.
    #[test]
    fn scaling_preserves_direction_and_limits(
        q in config_within(JointLimits::PANDA, 0.0),
        x in twist(),
        gain in 1.0..20.0f64,
        prev in proptest::array::uniform7(-0.007..0.007f64),
    ) {
        let arm = Arm::panda();
        let lim = *arm.limits();
        let x = x * gain;
        let dt = 1e-3;
        let step = StepLimits { previous_dq: Some(JointVector::from(prev)), ..StepLimits::new(dt) };
        let cfg = VelocityIkConfig::default();
        let out = arm.velocity_ik(&q, &Task::Twist(x), &cfg, Some(&step)).unwrap();
        // |q̇_prev| < q̈_max dt for every joint, so s = 0 is admissible and a uniform scale exists.
        let s = out.scale.expect("a small previous velocity always admits a uniform scale");
        prop_assert!((0.0..=1.0).contains(&s));
        prop_assert!((out.dq - out.task_dq * s).norm() <= 1e-14 * (1.0 + out.task_dq.norm()));
        for i in 0..7 {
            prop_assert!(out.dq[i].abs() <= lim.dq_max[i] * (1.0 + 1e-12));
            prop_assert!((out.dq[i] - prev[i]).abs() <= lim.ddq_max[i] * dt * (1.0 + 1e-9) + 1e-15);
            let next = q[i] + out.dq[i] * dt;
            prop_assert!(next >= lim.q_min[i] - 1e-15 && next <= lim.q_max[i] + 1e-15);
        }
        if out.damping == 0.0 {
            let j = arm.jacobian(&q).unwrap();
            prop_assert!((j * out.dq - x * s).norm() <= 1e-9 * (1.0 + x.norm()));
        }
    }
}

/// Approaching the stretched-up singularity q → 0 (joints 1, 3, 5 on one line), the
/// undamped pseudo-inverse blows up while the scheduled DLS stays within ‖ẋ‖/ε.
#[test]
fn joint_velocity_stays_bounded_near_singularity() {
    let arm = unlimited(Arm::panda());
    let cfg = VelocityIkConfig::default();
    let eps = cfg.damping.sigma_threshold;
    let dir = JointVector::from([0.2, -0.3, 0.1, -0.5, 0.2, 0.4, 0.3]);
    let x = Vector6::new(0.3, -0.2, 0.1, 0.2, 0.1, -0.3);
    let mut worst_pinv: f64 = 0.0;
    let mut last_sigma = f64::INFINITY;
    for k in 0..=12 {
        let t = 10f64.powi(-k);
        let q = dir * t;
        let out = arm.velocity_ik(&q, &Task::Twist(x), &cfg, None).unwrap();
        assert!(out.dq.iter().all(|v| v.is_finite()));
        assert!(
            out.dq.norm() <= x.norm() / eps * (1.0 + 1e-9),
            "‖q̇‖ = {} at t = {t:e}",
            out.dq.norm()
        );
        last_sigma = last_sigma.min(out.sigma_min);
        let j = arm.jacobian(&q).unwrap();
        if let Ok(p) = SVD::new(j, true, true).pseudo_inverse(1e-300) {
            worst_pinv = worst_pinv.max((p * x).norm());
        }
    }
    assert!(
        last_sigma < 1e-9,
        "did not approach the singularity: σ_min = {last_sigma:e}"
    );
    assert!(
        worst_pinv > 1e6,
        "undamped pseudo-inverse stayed small ({worst_pinv:e}): test is vacuous"
    );
}

/// The schedule: λ(σ ≥ ε) = 0, λ(0) = λ_max, monotone in between.
#[test]
fn damping_schedule_shape() {
    let d = DampingSchedule {
        sigma_threshold: 0.1,
        max_damping: 0.2,
    };
    assert_eq!(d.damping(0.1).to_bits(), 0.0f64.to_bits());
    assert_eq!(d.damping(0.5).to_bits(), 0.0f64.to_bits());
    assert!((d.damping(0.0) - 0.2).abs() < 1e-15);
    let mut prev = f64::INFINITY;
    for k in 0..=100 {
        let l = d.damping(0.001 * f64::from(k));
        assert!(l <= prev);
        prev = l;
    }
}

/// A joint at its upper limit moving further out is stopped by the position bound, with the
/// whole step scaled (direction kept); a previous velocity far above the acceleration bound
/// cannot be kept in direction and is reported as clamped.
#[test]
fn scaling_at_limits() {
    let lim = JointLimits::PANDA;
    let mut q = lim.center();
    q[3] = lim.q_max[3];
    let dq = JointVector::from([0.1, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0]);
    let s = lim.scale_velocity(&q, &dq, &StepLimits::new(1e-3)).unwrap();
    assert_eq!(s.scale.map(f64::to_bits), Some(0.0f64.to_bits()));
    assert!(s.dq.iter().all(|v| v.abs() < 1e-300));

    let prev = JointVector::from([2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    let step = StepLimits {
        previous_dq: Some(prev),
        ..StepLimits::new(1e-3)
    };
    let dq = JointVector::from([-1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    let s = lim.scale_velocity(&lim.center(), &dq, &step).unwrap();
    assert!(s.scale.is_none());
    assert!((s.dq[0] - (2.0 - 15.0e-3)).abs() < 1e-12);
    assert!((s.dq[1] - 7.5e-3).abs() < 1e-12);
}

/// A 1 kHz kinematic loop of the kind the reaching pipeline runs: a linear Cartesian DS
/// `ẋ = −4 (x − x*)` clipped to 0.25 m/s, orientation held, null space toward the ready pose,
/// every step scaled to the limits. Over 4 s the tool reaches a point 0.3 m away to < 0.1 mm,
/// the orientation stays within 1 mrad, and no position, velocity, acceleration or jerk limit
/// is ever exceeded.
#[test]
fn closed_loop_reach_respects_limits() {
    let arm = Arm::panda().with_tool(Tool::FrankaHand);
    let lim = *arm.limits();
    let mut q = JointVector::from(READY_POSE);
    let start = arm.forward_kinematics(&q).unwrap();
    let goal = start.translation.vector + Vector3::new(0.15, 0.2, -0.15);
    let cfg = with_rest();
    let dt = 1e-3;
    let mut prev = JointVector::zeros();
    let mut prev_ddq = JointVector::zeros();
    let mut worst_orientation: f64 = 0.0;
    for _ in 0..4000 {
        let k = arm.kinematics(&q).unwrap();
        let x = k.pose.translation.vector;
        let mut v = (goal - x) * 4.0;
        if v.norm() > 0.25 {
            v *= 0.25 / v.norm();
        }
        let task = Task::hold_orientation(v, &k.pose, &start.rotation, 5.0);
        let step = StepLimits {
            previous_dq: Some(prev),
            previous_ddq: Some(prev_ddq),
            position_margin: 1e-3,
            ..StepLimits::new(dt)
        };
        let out = arm
            .velocity_ik_with_jacobian(&q, &k.jacobian, &task, &cfg, Some(&step))
            .unwrap();
        for i in 0..7 {
            assert!(out.dq[i].abs() <= lim.dq_max[i] * (1.0 + 1e-12));
            assert!((out.dq[i] - prev[i]).abs() <= lim.ddq_max[i] * dt * (1.0 + 1e-9) + 1e-15);
            let ddq = (out.dq[i] - prev[i]) / dt;
            assert!((ddq - prev_ddq[i]).abs() <= lim.dddq_max[i] * dt * (1.0 + 1e-6));
        }
        q += out.dq * dt;
        assert!(lim.contains(&q), "left the limits at {q:?}");
        prev_ddq = (out.dq - prev) / dt;
        prev = out.dq;
        let (_, dr) = franka_kin::pose_distance(&k.pose, &start);
        worst_orientation = worst_orientation.max(dr);
    }
    let end = arm.forward_kinematics(&q).unwrap();
    let err = (end.translation.vector - goal).norm();
    assert!(err < 1e-4, "final error {err:e} m");
    assert!(
        worst_orientation < 1e-3,
        "orientation drifted by {worst_orientation:e} rad"
    );
}

/// From rest, one tick may change the acceleration by at most q⃛_max dt, so the velocity by
/// q⃛_max dt²: joint 1 (q⃛_max = 7500 rad/s³) reaches 7.5e-3 rad/s after 1 ms, with the step's
/// direction kept; with the jerk constraint off only q̈_max dt = 15e-3 rad/s applies.
#[test]
fn jerk_limit_from_rest() {
    let lim = JointLimits::PANDA;
    let dq = JointVector::from([1.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0]);
    let step = StepLimits {
        previous_dq: Some(JointVector::zeros()),
        previous_ddq: Some(JointVector::zeros()),
        ..StepLimits::new(1e-3)
    };
    let s = lim.scale_velocity(&lim.center(), &dq, &step).unwrap();
    assert!((s.dq[0] - 7.5e-3).abs() < 1e-15, "{:?}", s.dq);
    assert!((s.scale.unwrap() - 7.5e-3).abs() < 1e-15);
    let s = lim
        .scale_velocity(
            &lim.center(),
            &dq,
            &StepLimits {
                previous_ddq: None,
                ..step
            },
        )
        .unwrap();
    assert!((s.dq[0] - 15e-3).abs() < 1e-15, "{:?}", s.dq);
    // An acceleration of 15 rad/s² cannot stop within a tick: the velocity keeps growing.
    let step = StepLimits {
        previous_dq: Some(JointVector::from([0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])),
        previous_ddq: Some(JointVector::from([15.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])),
        ..step
    };
    let hold = JointVector::from([0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    let s = lim.scale_velocity(&lim.center(), &hold, &step).unwrap();
    assert!(s.scale.is_none());
    assert!((s.dq[0] - (0.1 + 7.5e-3)).abs() < 1e-12, "{:?}", s.dq);
    let bad = StepLimits {
        jerk_fraction: 0.0,
        ..step
    };
    assert!(lim.scale_velocity(&lim.center(), &hold, &bad).is_err());
}

/// FR3 position-based velocity limits against a hand-computed value: joint 1 at 0.1 rad below
/// q_max may move up at most √(2·6·0.1) − 0.6599 = 0.43554 rad/s; the scaled step obeys it.
#[test]
fn fr3_position_based_velocity_limits() {
    use franka_kin::PositionBasedVelocityLimits as Pbv;
    let lim = JointLimits::FR3;
    let mut q = lim.center();
    q[0] = lim.q_max[0] - 0.1;
    let (lo, hi) = Pbv::FR3.bounds(&lim, &q).unwrap();
    let expected = (2.0f64 * 6.0 * 0.1).sqrt() - 0.6599;
    assert!((hi[0] - expected).abs() < 1e-12, "{} vs {expected}", hi[0]);
    assert!((lo[0] + 2.62).abs() < 1e-12); // far from q_min: the constant limit
    let dq = JointVector::from([2.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0]);
    let step = StepLimits {
        position_based: Some(Pbv::FR3),
        ..StepLimits::new(1e-3)
    };
    let s = lim.scale_velocity(&q, &dq, &step).unwrap();
    assert!((s.dq[0] - expected).abs() < 1e-12);
    assert!((s.scale.unwrap() - expected / 2.0).abs() < 1e-12);
}

/// The limit-repulsion term pushes a joint inside the band next to a limit away from it, and
/// is silent in mid-range.
#[test]
fn null_space_objective_pushes_away_from_limits() {
    let lim = JointLimits::PANDA;
    let ns = NullSpaceObjective {
        rest_gain: 0.0,
        ..NullSpaceObjective::toward(lim.center())
    };
    let mut q = lim.center();
    assert!(ns.joint_velocity(&q, &lim).norm() < 1e-15);
    q[1] = lim.q_max[1] - 0.01;
    q[5] = lim.q_min[5] + 0.01;
    let v = ns.joint_velocity(&q, &lim);
    assert!(v[1] < -0.4 && v[5] > 0.4, "{v:?}");
    assert!(v[0].abs() < 1e-15);
}
