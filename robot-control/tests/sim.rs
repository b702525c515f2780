//! The kinematic simulation (`robot_control::sim`): a commanded joint velocity moves q by
//! q̇ dt per tick and reports its rate ratios by finite differences from rest; a reach from the
//! target converges at once, and a push delays the convergence past its end.

use robot_control::diffeo_ds::Frame;
use robot_control::franka_kin::{Arm, JointVector, READY_POSE, Tool};
use robot_control::sim::{
    PUSH_SECONDS, Push, ReachSim, Scenario, SimulatedArm, TrialDraws, mean_distance,
};
use robot_control::{ControlError, ControllerConfig};

use crate::common::{cartesian_model, controller};

const DT: f64 = 1e-3;

/// max over joints of |vᵢ| / limitᵢ.
fn ratio(v: &[f64; 7], limit: &[f64; 7]) -> f64 {
    (0..7).map(|i| v[i].abs() / limit[i]).fold(0.0, f64::max)
}

#[test]
fn a_constant_velocity_moves_q_by_n_dt_dq_and_reports_its_ratios() {
    let arm = Arm::panda();
    let lim = *arm.limits();
    let dq = [0.1, -0.2, 0.3, 0.05, -0.4, 0.25, 0.5];
    let mut sim = SimulatedArm::new(lim, READY_POSE);
    let n = 250;
    for _ in 0..n {
        sim.apply(&dq, DT);
    }
    for i in 0..7 {
        let moved = sim.q()[i] - READY_POSE[i];
        let expected = n as f64 * DT * dq[i];
        assert!(
            (moved - expected).abs() < 1e-12,
            "joint {i}: {moved} vs {expected}"
        );
    }
    let r = sim.report();
    assert_eq!(r.velocity.to_bits(), ratio(&dq, &lim.dq_max).to_bits());
    // From rest the first tick is a step to q̇: q̈ = q̇/dt, q⃛ = q̇/dt²; then both are zero (the
    // second tick's jerk is the same step back).
    let ddq = dq.map(|v| v / DT);
    let jerk = ddq.map(|a| a / DT);
    assert_eq!(
        r.acceleration.to_bits(),
        ratio(&ddq, &lim.ddq_max).to_bits()
    );
    assert_eq!(r.jerk.to_bits(), ratio(&jerk, &lim.dddq_max).to_bits());
    let margin = (0..7)
        .map(|i| (sim.q()[i] - lim.q_min[i]).min(lim.q_max[i] - sim.q()[i]))
        .fold(f64::INFINITY, f64::min);
    assert!(r.position_margin <= margin && r.position_margin > 0.0);
    assert!(sim.within_limits());
}

#[test]
fn a_step_in_velocity_reports_its_acceleration_and_jerk() {
    let lim = *Arm::fr3().limits();
    let slow = [0.001; 7];
    let fast = [0.001, 0.009, -0.004, 0.006, 0.002, -0.008, 0.005];
    let mut sim = SimulatedArm::new(lim, READY_POSE);
    // A slow start (its step from rest is smaller than the one to come), then the step.
    for _ in 0..10 {
        sim.apply(&slow, DT);
    }
    for _ in 0..10 {
        sim.apply(&fast, DT);
    }
    let step: [f64; 7] = std::array::from_fn(|i| (fast[i] - slow[i]) / DT);
    let r = sim.report();
    assert_eq!(
        r.acceleration.to_bits(),
        ratio(&step, &lim.ddq_max).to_bits()
    );
    assert_eq!(
        r.jerk.to_bits(),
        ratio(&step.map(|a| a / DT), &lim.dddq_max).to_bits()
    );
    assert_eq!(r.velocity.to_bits(), ratio(&fast, &lim.dq_max).to_bits());
}

#[test]
fn a_displacement_moves_q_without_counting_as_a_command() {
    let lim = *Arm::panda().limits();
    let mut sim = SimulatedArm::new(lim, READY_POSE);
    sim.displace(&[1.0; 7], DT);
    sim.record_position();
    let r = *sim.report();
    assert_eq!(r.velocity.to_bits(), 0.0_f64.to_bits());
    assert_eq!(r.acceleration.to_bits(), 0.0_f64.to_bits());
    assert!((sim.q()[0] - READY_POSE[0] - DT).abs() < 1e-15);
    // The margin is that of the displaced q.
    let expected = (0..7)
        .map(|i| (sim.q()[i] - lim.q_min[i]).min(lim.q_max[i] - sim.q()[i]))
        .fold(f64::INFINITY, f64::min);
    assert_eq!(r.position_margin.to_bits(), expected.to_bits());
}

/// A reach simulation of a Cartesian model whose target is the hand at the ready pose, its
/// demonstration's start and the target.
fn reach_at_ready(duration: f64) -> (ReachSim, [f64; 3], [f64; 3]) {
    let arm = Arm::panda().with_tool(Tool::FrankaHand);
    let p = arm
        .forward_kinematics(&JointVector::from(READY_POSE))
        .unwrap()
        .translation
        .vector;
    let target = [p.x, p.y, p.z];
    let model = cartesian_model(&arm, &READY_POSE, 2, 16, 11);
    let c = controller(model, Frame::Cartesian, arm, ControllerConfig::default());
    let start = [target[0] - 0.1, target[1], target[2] + 0.05];
    let sim = ReachSim::new(c, duration, vec![start, target]).unwrap();
    (sim, start, target)
}

#[test]
fn a_reach_from_the_target_converges_at_once_and_a_push_delays_it() {
    let (mut sim, _, target) = reach_at_ready(3.0);
    let still = sim.run(Scenario::Reproduce, target, None).unwrap();
    assert_eq!(still.time_to_converge_s, Some(0.0), "{still:?}");
    assert!(still.final_error_m < 1e-6, "{still:?}");
    assert!(!still.limits_violated);
    assert_eq!(still.path.len(), 300);
    // The path stays at the target, itself a demonstration sample.
    assert!(mean_distance(&still.path, &[target]) < 1e-6);

    let push = Push {
        at: 1.0,
        displacement: [0.0, 0.04, 0.0],
    };
    let pushed = sim.run(Scenario::Perturbed, target, Some(push)).unwrap();
    let t = pushed.time_to_converge_s.expect("converges after the push");
    assert!(t >= push.at + PUSH_SECONDS, "{t}");
    assert!(pushed.final_error_m < 5e-3, "{pushed:?}");
    // The push moved the hand: the path left the target by about its size.
    let farthest = pushed
        .path
        .iter()
        .map(|p| mean_distance(&[*p], &[target]))
        .fold(0.0, f64::max);
    assert!(farthest > 0.02, "{farthest}");
    assert!(pushed.max_joint_speed_ratio > 0.0);
}

#[test]
fn a_trial_runs_the_three_scenarios_from_its_draws() {
    let (mut sim, start, _) = reach_at_ready(2.0);
    let draws = TrialDraws {
        reproduce: [0.0; 3],
        new_start: [1.0, 0.0, 0.0],
        push_direction: [0.0, 0.0, 2.0],
        push_magnitude: -1.0,
    };
    let results = sim.trial(&draws).unwrap();
    let scenarios = results.each_ref().map(|r| r.scenario);
    assert_eq!(scenarios, Scenario::ALL);
    let close = |a: [f64; 3], b: [f64; 3]| (0..3).all(|k| (a[k] - b[k]).abs() < 1e-12);
    assert!(close(results[0].start, start));
    assert!(close(
        results[1].start,
        [start[0] + 0.1, start[1], start[2]]
    ));
    assert!(close(results[2].start, start));
    for r in &results {
        assert!(!r.limits_violated, "{r:?}");
        assert!(r.max_joint_jerk_ratio <= 0.9 + 1e-6, "{r:?}");
    }
}

#[test]
fn an_unreachable_start_is_a_typed_error() {
    let (mut sim, _, _) = reach_at_ready(1.0);
    let err = sim
        .run(Scenario::NewStart, [3.0, 0.0, 0.5], None)
        .unwrap_err();
    assert!(
        matches!(err, ControlError::UnreachableStart { start, .. } if start[0] > 2.9),
        "{err}"
    );
    let arm = Arm::panda();
    let model = cartesian_model(&arm, &READY_POSE, 2, 16, 1);
    let c = controller(model, Frame::Cartesian, arm, ControllerConfig::default());
    assert!(matches!(
        ReachSim::new(c, 1.0, Vec::new()),
        Err(ControlError::EmptyDemonstration)
    ));
}
