//! Refusals: a model whose dimension or frame does not fit, a missing frame, bad settings, and
//! non-finite measurements (never a non-finite command).

use robot_control::diffeo_ds::{DataRecord, DataSource, Frame, SavedModel};
use robot_control::franka_kin::{Arm, READY_POSE};
use robot_control::{ControlError, Controller, ControllerConfig, LimitMargins};

use crate::common::{cartesian_model, controller, joint_model, pose_model};

fn record(model: &SavedModel, frame: Frame) -> DataRecord {
    DataRecord {
        source: DataSource::Files {
            names: vec!["demo.csv".into()],
        },
        sha256: "0".repeat(64),
        dim: model.ds.dim(),
        frame,
    }
}

#[test]
fn a_model_that_does_not_fit_is_refused() {
    let arm = Arm::panda();
    let cart = cartesian_model(&arm, &READY_POSE, 1, 8, 0);
    let pose_frame = Frame::Pose {
        target_orientation: [1.0, 0.0, 0.0, 0.0],
    };
    let cfg = ControllerConfig::default();
    let err =
        Controller::with_frame(cart.clone(), pose_frame.clone(), arm.clone(), cfg).unwrap_err();
    assert!(
        matches!(
            err,
            ControlError::DimensionMismatch {
                expected: 6,
                got: 3,
                ..
            }
        ),
        "{err:?}"
    );
    let err = Controller::with_frame(cart.clone(), Frame::Task, arm.clone(), cfg).unwrap_err();
    assert!(
        matches!(err, ControlError::UnsupportedFrame { .. }),
        "{err:?}"
    );
    let err = Controller::with_frame(cart.clone(), Frame::Joint, arm.clone(), cfg).unwrap_err();
    assert!(
        matches!(
            err,
            ControlError::DimensionMismatch {
                expected: 7,
                got: 3,
                ..
            }
        ),
        "{err:?}"
    );
    // A joint-space model gives joint velocities only, and its target must be reachable.
    let joint = joint_model(&READY_POSE, 1, 8, 0);
    let cartesian_mode = ControllerConfig {
        mode: robot_control::CommandMode::CartesianVelocity,
        ..cfg
    };
    let err = Controller::with_frame(joint.clone(), Frame::Joint, arm.clone(), cartesian_mode)
        .unwrap_err();
    assert!(
        matches!(err, ControlError::UnsupportedMode { .. }),
        "{err:?}"
    );
    let mut outside = READY_POSE;
    outside[3] = 0.0;
    let err = Controller::with_frame(
        joint_model(&outside, 1, 8, 0),
        Frame::Joint,
        arm.clone(),
        cfg,
    )
    .unwrap_err();
    assert!(matches!(err, ControlError::Kinematics(_)), "{err:?}");
    let (pose, frame) = pose_model(&arm, &READY_POSE, 1, 8, 0);
    let err = Controller::with_frame(pose.clone(), Frame::Cartesian, arm.clone(), cfg).unwrap_err();
    assert!(
        matches!(
            err,
            ControlError::DimensionMismatch {
                expected: 3,
                got: 6,
                ..
            }
        ),
        "{err:?}"
    );
    // Without a record the frame must be named; with one, it is read and must agree.
    let err = Controller::new(pose.clone(), arm.clone(), cfg).unwrap_err();
    assert!(matches!(err, ControlError::NoFrame), "{err:?}");
    let mut recorded = pose.clone();
    recorded.data = Some(record(&pose, frame.clone()));
    assert!(Controller::new(recorded.clone(), arm.clone(), cfg).is_ok());
    let other = Frame::Pose {
        target_orientation: [0.0, 1.0, 0.0, 0.0],
    };
    let err = Controller::with_frame(recorded, other, arm.clone(), cfg).unwrap_err();
    assert!(
        matches!(err, ControlError::FrameDisagrees { .. }),
        "{err:?}"
    );
    // The message says what fits.
    let msg = Controller::with_frame(cart, Frame::Task, arm, cfg)
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("cartesian") && msg.contains("pose") && msg.contains("joint"),
        "{msg}"
    );
}

#[test]
fn a_model_in_other_units_is_refused() {
    let arm = Arm::panda();
    let mut model = cartesian_model(&arm, &READY_POSE, 1, 8, 0);
    if let Some(n) = &mut model.normalization {
        n.unit = "mm".into();
    }
    let err = Controller::with_frame(
        model.clone(),
        Frame::Cartesian,
        arm.clone(),
        ControllerConfig::default(),
    )
    .unwrap_err();
    assert!(matches!(err, ControlError::UnitMismatch { .. }), "{err:?}");
    assert!(err.to_string().contains("mm"), "{err}");
    // No unit recorded: accepted.
    if let Some(n) = &mut model.normalization {
        n.unit.clear();
    }
    assert!(
        Controller::with_frame(model, Frame::Cartesian, arm, ControllerConfig::default()).is_ok()
    );
}

#[test]
fn bad_settings_are_refused() {
    let arm = Arm::panda();
    let model = cartesian_model(&arm, &READY_POSE, 1, 8, 0);
    for config in [
        ControllerConfig {
            dt: 0.0,
            ..ControllerConfig::default()
        },
        ControllerConfig {
            max_linear_speed: f64::NAN,
            ..ControllerConfig::default()
        },
        ControllerConfig {
            margins: LimitMargins {
                jerk_fraction: 1.5,
                ..LimitMargins::default()
            },
            ..ControllerConfig::default()
        },
    ] {
        let err = Controller::with_frame(model.clone(), Frame::Cartesian, arm.clone(), config)
            .unwrap_err();
        assert!(matches!(err, ControlError::InvalidConfig { .. }), "{err:?}");
    }
}

#[test]
fn non_finite_measurements_are_typed_errors_and_produce_no_command() {
    let arm = Arm::panda();
    let (model, frame) = pose_model(&arm, &READY_POSE, 1, 8, 0);
    let mut c = controller(model, frame, arm, ControllerConfig::default());
    let mut q = READY_POSE;
    q[2] = f64::NAN;
    assert!(matches!(
        c.tick(&q, None),
        Err(ControlError::NonFiniteState { .. })
    ));
    let dq = [0.0, 0.0, f64::INFINITY, 0.0, 0.0, 0.0, 0.0];
    assert!(matches!(
        c.tick(&READY_POSE, Some(&dq)),
        Err(ControlError::NonFiniteState { .. })
    ));
    assert!(matches!(
        c.stop_tick(&q),
        Err(ControlError::NonFiniteState { .. })
    ));
    // The last command is still the zero it started with.
    assert!(c.is_stopped());
}

#[test]
fn a_joint_outside_its_limits_is_a_typed_error_in_joint_mode() {
    let arm = Arm::panda();
    let (model, frame) = pose_model(&arm, &READY_POSE, 1, 8, 0);
    let mut c = controller(model, frame, arm, ControllerConfig::default());
    let mut q = READY_POSE;
    q[3] = 0.0; // joint 4's upper limit is −0.0698
    assert!(matches!(c.tick(&q, None), Err(ControlError::Kinematics(_))));
}

#[test]
fn a_bad_period_is_refused() {
    let arm = Arm::panda();
    let (model, frame) = pose_model(&arm, &READY_POSE, 1, 8, 0);
    let mut c = controller(model, frame, arm, ControllerConfig::default());
    for period in [0.0, -1e-3, f64::NAN] {
        assert!(matches!(
            c.tick_after(&READY_POSE, None, period),
            Err(ControlError::InvalidConfig { name: "period", .. })
        ));
        assert!(matches!(
            c.stop_tick_after(&READY_POSE, period),
            Err(ControlError::InvalidConfig { name: "period", .. })
        ));
    }
    assert!(c.tick_after(&READY_POSE, None, 2e-3).is_ok());
}

/// Random configurations across the whole joint range (near singularities and limits too), for
/// every frame and mode: each tick gives a finite command within the velocity limits, or a typed
/// error — never a non-finite command.
#[test]
fn every_command_is_finite_or_the_tick_is_an_error() {
    use rand::{Rng, SeedableRng};
    use robot_control::CommandMode;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(12);
    let arm = Arm::fr3();
    let lim = *arm.limits();
    let (pose, pose_frame) = pose_model(&arm, &READY_POSE, 2, 16, 40);
    let models = [
        (pose, pose_frame),
        (
            cartesian_model(&arm, &READY_POSE, 2, 16, 41),
            Frame::Cartesian,
        ),
        (joint_model(&READY_POSE, 2, 16, 42), Frame::Joint),
    ];
    let (mut ok, mut refused) = (0, 0);
    for mode in [CommandMode::JointVelocity, CommandMode::CartesianVelocity] {
        let config = ControllerConfig {
            mode,
            ..ControllerConfig::default()
        };
        for (model, frame) in &models {
            let Ok(mut c) =
                Controller::with_frame(model.clone(), frame.clone(), arm.clone(), config)
            else {
                continue; // a joint model in Cartesian mode
            };
            for _ in 0..300 {
                let q: [f64; 7] =
                    std::array::from_fn(|i| rng.random_range(lim.q_min[i]..lim.q_max[i]));
                c.reset();
                match c.tick(&q, None) {
                    Ok(cmd) => {
                        ok += 1;
                        assert!(
                            cmd.twist
                                .iter()
                                .chain(&cmd.joint_velocity)
                                .all(|v| v.is_finite())
                        );
                        for i in 0..7 {
                            assert!(cmd.joint_velocity[i].abs() <= lim.dq_max[i]);
                        }
                    }
                    Err(_) => refused += 1,
                }
            }
        }
    }
    assert!(ok >= 1000, "{ok} commands, {refused} refusals");
}
