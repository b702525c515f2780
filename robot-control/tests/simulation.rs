//! The controller closes the loop on a kinematic simulation of the arm (q integrated with the
//! commanded q̇ at 1 kHz): a pose model ends within 1 mm and 0.01 rad of its target, a
//! Cartesian model within 1 mm while holding its orientation, and every command keeps the
//! limits with the configured margins.

use nalgebra::{Matrix6, Vector6};
use robot_control::diffeo_ds::Frame;
use robot_control::franka_kin::{Arm, JointVector, READY_POSE, RobotModel, Tool, pose_distance};
use robot_control::sim::{LimitReport, SimulatedArm};
use robot_control::{CommandMode, ControllerConfig};

use crate::common::{cartesian_model, controller, joint_model, pose_model};

/// Targets: the ready pose moved joint by joint (all inside both arms' limits).
const OFFSETS: [[f64; 7]; 3] = [
    [0.3, 0.2, -0.2, 0.3, 0.1, -0.3, 0.4],
    [-0.4, -0.1, 0.3, -0.2, -0.3, 0.2, -0.5],
    [0.1, 0.3, 0.1, 0.4, 0.4, 0.1, 0.2],
];

fn offset(k: usize) -> [f64; 7] {
    std::array::from_fn(|i| READY_POSE[i] + OFFSETS[k][i])
}

/// Tolerance on a limit ratio (the limiter's arithmetic).
const EPS: f64 = 1e-9;

fn assert_limits(report: &LimitReport, config: &ControllerConfig, what: &str) {
    let m = &config.margins;
    assert!(
        report.velocity <= m.velocity_fraction + EPS,
        "{what}: {report:?}"
    );
    assert!(
        report.acceleration <= m.acceleration_fraction + EPS,
        "{what}: {report:?}"
    );
    assert!(report.jerk <= m.jerk_fraction + 1e-6, "{what}: {report:?}");
    assert!(
        report.position_margin >= m.position_margin - EPS,
        "{what}: {report:?}"
    );
}

#[test]
fn a_pose_model_converges_in_joint_mode_within_the_limits() {
    for model_kind in [RobotModel::Panda, RobotModel::Fr3] {
        let arm = Arm::new(model_kind, Tool::FrankaHand);
        for k in 0..OFFSETS.len() {
            let q_target = offset(k);
            let (model, frame) = pose_model(&arm, &q_target, 2, 16, k as u64);
            let config = ControllerConfig::default();
            let mut c = controller(model, frame, arm.clone(), config);
            let mut sim = SimulatedArm::new(*arm.limits(), READY_POSE);
            let last = sim.drive(&mut c, 10_000).unwrap();
            let target = arm
                .forward_kinematics(&JointVector::from(q_target))
                .unwrap();
            let reached = arm
                .forward_kinematics(&JointVector::from(*sim.q()))
                .unwrap();
            let (dp, dr) = pose_distance(&reached, &target);
            let what = format!("{model_kind:?} target {k}");
            assert!(
                dp <= 1e-3 && dr <= 0.01,
                "{what}: ended {dp} m, {dr} rad away"
            );
            // The controller's own errors agree with the independent FK check.
            assert!((last.position_error - dp).abs() < 1e-4, "{what}");
            assert!((last.orientation_error - dr).abs() < 1e-3, "{what}");
            assert_limits(sim.report(), &config, &what);
        }
    }
}

#[test]
fn a_cartesian_model_converges_and_holds_the_start_orientation() {
    let arm = Arm::panda().with_tool(Tool::FrankaHand);
    let start = arm
        .forward_kinematics(&JointVector::from(READY_POSE))
        .unwrap();
    for k in 0..OFFSETS.len() {
        let q_target = offset(k);
        let model = cartesian_model(&arm, &q_target, 2, 16, 10 + k as u64);
        let config = ControllerConfig::default();
        let mut c = controller(model, Frame::Cartesian, arm.clone(), config);
        let mut sim = SimulatedArm::new(*arm.limits(), READY_POSE);
        sim.drive(&mut c, 8_000).unwrap();
        let reached = arm
            .forward_kinematics(&JointVector::from(*sim.q()))
            .unwrap();
        let target = arm
            .forward_kinematics(&JointVector::from(q_target))
            .unwrap();
        let dp = (reached.translation.vector - target.translation.vector).norm();
        let (_, held) = pose_distance(&reached, &start);
        assert!(dp <= 1e-3, "target {k}: ended {dp} m away");
        assert!(held <= 0.01, "target {k}: orientation drifted {held} rad");
        assert_limits(sim.report(), &config, &format!("target {k}"));
    }
}

/// Cartesian mode: the twist itself is the command. The simulation turns it into q̇ by the
/// pseudo-inverse of J (the robot's own Cartesian controller stands in for it); the twist keeps
/// the Cartesian velocity, acceleration and jerk limits with the margins, and the pose converges.
#[test]
fn cartesian_velocity_mode_converges_within_the_cartesian_limits() {
    let arm = Arm::fr3().with_tool(Tool::FrankaHand);
    let q_target = offset(0);
    let (model, frame) = pose_model(&arm, &q_target, 2, 16, 3);
    let config = ControllerConfig {
        mode: CommandMode::CartesianVelocity,
        ..ControllerConfig::default()
    };
    let mut c = controller(model, frame, arm.clone(), config);
    let mut q = JointVector::from(READY_POSE);
    let dt = config.dt;
    let (mut prev_v, mut prev_a) = ([0.0; 6], [0.0; 6]);
    let mut worst = [0.0_f64; 6]; // linear v, a, j; angular v, a, j (ratios)
    let lim = arm.cartesian_limits();
    for _ in 0..10_000 {
        let qa: [f64; 7] = std::array::from_fn(|i| q[i]);
        let cmd = *c.tick(&qa, None).unwrap();
        let a: [f64; 6] = std::array::from_fn(|i| (cmd.twist[i] - prev_v[i]) / dt);
        let j: [f64; 6] = std::array::from_fn(|i| (a[i] - prev_a[i]) / dt);
        let n =
            |v: &[f64], o: usize| (v[o] * v[o] + v[o + 1] * v[o + 1] + v[o + 2] * v[o + 2]).sqrt();
        for (part, bound, o) in [(0, lim.translation, 0), (3, lim.rotation, 3)] {
            worst[part] = worst[part].max(n(&cmd.twist, o) / bound.velocity);
            worst[part + 1] = worst[part + 1].max(n(&a, o) / bound.acceleration);
            worst[part + 2] = worst[part + 2].max(n(&j, o) / bound.jerk);
        }
        prev_v = cmd.twist;
        prev_a = a;
        let jac = arm.jacobian(&q).unwrap();
        let jjt: Matrix6<f64> = jac * jac.transpose();
        let x = jjt.cholesky().unwrap().solve(&Vector6::from(cmd.twist));
        q += jac.transpose() * x * dt;
    }
    let target = arm
        .forward_kinematics(&JointVector::from(q_target))
        .unwrap();
    let reached = arm.forward_kinematics(&q).unwrap();
    let (dp, dr) = pose_distance(&reached, &target);
    assert!(dp <= 1e-3 && dr <= 0.01, "ended {dp} m, {dr} rad away");
    for (i, w) in worst.iter().enumerate() {
        assert!(
            *w <= 0.9 + 1e-9,
            "Cartesian limit ratio {i}: {w} ({worst:?})"
        );
    }
    assert!(arm.limits().contains(&q));
}

#[test]
fn the_stop_ramp_decelerates_to_rest_within_the_limits() {
    let arm = Arm::panda().with_tool(Tool::FrankaHand);
    let (model, frame) = pose_model(&arm, &offset(1), 2, 16, 7);
    let config = ControllerConfig::default();
    let mut c = controller(model, frame, arm.clone(), config);
    let mut sim = SimulatedArm::new(*arm.limits(), READY_POSE);
    let moving = sim.drive(&mut c, 300).unwrap();
    let speed = moving
        .joint_velocity
        .iter()
        .map(|v| v.abs())
        .fold(0.0, f64::max);
    assert!(speed > 0.05, "the arm should be moving: {moving:?}");
    let mut ticks = 0;
    while !c.is_stopped() {
        let cmd = *c.stop_tick(sim.q()).unwrap();
        sim.apply(&cmd.joint_velocity, config.dt);
        ticks += 1;
        assert!(ticks < 2_000, "no stop after {ticks} ticks");
    }
    assert!(c.command().joint_velocity.iter().all(|v| v.abs() < 1e-12));
    // From ≈ 0.1–1 rad/s at ≥ 0.9 × 7.5 rad/s² at most a few hundred ticks.
    assert!(ticks <= 400, "{ticks} ticks to stop from {speed} rad/s");
    assert_limits(sim.report(), &config, "stop");
}

#[test]
fn the_cartesian_stop_ramp_ends_at_a_zero_twist() {
    let arm = Arm::panda();
    let (model, frame) = pose_model(&arm, &offset(2), 2, 16, 8);
    let config = ControllerConfig {
        mode: CommandMode::CartesianVelocity,
        ..ControllerConfig::default()
    };
    let mut c = controller(model, frame, arm, config);
    for _ in 0..200 {
        c.tick(&READY_POSE, None).unwrap();
    }
    assert!(!c.is_stopped());
    let mut ticks = 0;
    while !c.is_stopped() {
        c.stop_tick(&READY_POSE).unwrap();
        ticks += 1;
        assert!(ticks < 1_000);
    }
    assert!(c.command().twist.iter().all(|v| v.abs() < 1e-12));
}

/// A measured velocity on the first tick starts the limiter from the arm's motion: the first
/// command is within one tick's acceleration of it, not a jump from rest.
#[test]
fn the_first_tick_starts_from_the_measured_velocity() {
    let arm = Arm::panda();
    let (model, frame) = pose_model(&arm, &offset(0), 2, 16, 9);
    let config = ControllerConfig::default();
    let mut c = controller(model, frame, arm.clone(), config);
    let dq = [0.3, -0.2, 0.1, 0.2, -0.1, 0.3, -0.2];
    let cmd = *c.tick(&READY_POSE, Some(&dq)).unwrap();
    for (i, (cmd_i, dq_i)) in cmd.joint_velocity.iter().zip(dq).enumerate() {
        let step = (cmd_i - dq_i).abs();
        let allowed = arm.limits().ddq_max[i] * config.margins.acceleration_fraction * config.dt;
        assert!(step <= allowed + EPS, "joint {i}: {step} > {allowed}");
    }
}

/// A tick after a longer period (libfranka's 2 ms after a lost packet) lets the command move
/// by that period's acceleration, not more.
#[test]
fn the_limiter_uses_the_reported_period() {
    let arm = Arm::panda();
    let (model, frame) = pose_model(&arm, &offset(0), 2, 16, 4);
    let config = ControllerConfig::default();
    let mut c = controller(model, frame, arm.clone(), config);
    let first = *c.tick(&READY_POSE, None).unwrap();
    let second = *c.tick_after(&READY_POSE, None, 2e-3).unwrap();
    let mut largest = 0.0_f64;
    for i in 0..7 {
        let allowed = arm.limits().ddq_max[i] * config.margins.acceleration_fraction * 2e-3;
        let step = (second.joint_velocity[i] - first.joint_velocity[i]).abs();
        assert!(step <= allowed + EPS, "joint {i}: {step} > {allowed}");
        largest = largest.max(step / (allowed / 2.0));
    }
    // Starting from rest the ramp is acceleration-bound: some joint used more than 1 ms's worth.
    assert!(largest > 1.0 + 1e-6, "{largest}");
}

/// A joint-space model (frame `joint`) drives q itself: q ends within 1e-4 rad of q* on every
/// joint (so the tool at the target pose), with every limit kept.
#[test]
fn a_joint_space_model_converges_within_the_limits() {
    for model_kind in [RobotModel::Panda, RobotModel::Fr3] {
        let arm = Arm::new(model_kind, Tool::FrankaHand);
        for k in 0..OFFSETS.len() {
            let q_target = offset(k);
            let model = joint_model(&q_target, 2, 16, 30 + k as u64);
            let config = ControllerConfig::default();
            let mut c = controller(model, Frame::Joint, arm.clone(), config);
            let mut sim = SimulatedArm::new(*arm.limits(), READY_POSE);
            let last = sim.drive(&mut c, 8_000).unwrap();
            let worst = (0..7)
                .map(|i| (sim.q()[i] - q_target[i]).abs())
                .fold(0.0, f64::max);
            let what = format!("{model_kind:?} target {k}");
            assert!(worst <= 1e-4, "{what}: a joint ended {worst} rad away");
            assert!(
                last.position_error <= 1e-3 && last.orientation_error <= 0.01,
                "{what}"
            );
            assert_limits(sim.report(), &config, &what);
        }
    }
}
