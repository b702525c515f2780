//! DMP: reproduction of its own demonstration, goal reaching, re-targeting, errors.

use baselines::{BaselineError, Demonstration, Dmp, DmpConfig, DmpScaling, MotionModel, fit_dmps};
use eval_metrics::{TrajectoryRef, mse};
use lasa_data::Shape;

use crate::common::FlatShape;

#[test]
fn reproduces_its_lasa_demonstration_and_reaches_the_goal() {
    for shape in [Shape::Sshape, Shape::GShape, Shape::Angle] {
        let data = FlatShape::load(shape, None);
        let set = fit_dmps(&data.demonstrations(), 2, &DmpConfig::default()).unwrap();
        for (n, (pos, _, dt)) in data.demos.iter().enumerate() {
            let t = pos.len() / 2;
            let dmp = &set.dmps()[n];
            let roll = dmp.rollout(&pos[..2], *dt, t - 1).unwrap();
            assert_eq!(roll.len(), pos.len());
            let err = mse(
                TrajectoryRef::new(pos, 2).unwrap(),
                TrajectoryRef::new(&roll, 2).unwrap(),
            )
            .unwrap();
            // Normalised units (the data spans [−0.5, 0.5]); measured worst 7.6e-4 (GShape).
            assert!(err < 1.5e-3, "{shape:?} demo {n}: MSE {err:e}");
            let goal = &pos[pos.len() - 2..];
            let miss = |r: &[f64]| {
                let end = &r[r.len() - 2..];
                ((end[0] - goal[0]).powi(2) + (end[1] - goal[1]).powi(2)).sqrt()
            };
            // At the end of the demonstrated duration (s = 0.01, forcing not yet zero): measured
            // worst 3.0e-2.
            assert!(
                miss(&roll) < 5e-2,
                "{shape:?} demo {n}: end {:e} from the goal",
                miss(&roll)
            );
            // Run on to 3τ (s = 1e-6): the goal attractor takes over.
            let long = dmp.rollout(&pos[..2], *dt, 3 * (t - 1)).unwrap();
            assert!(
                miss(&long) < 1e-4,
                "{shape:?} demo {n}: after 3τ {:e} from the goal",
                miss(&long)
            );
        }
    }
}

#[test]
fn reproduction_mse_is_small_on_sshape_demo_1() {
    let data = FlatShape::load(Shape::Sshape, None);
    let (pos, vel, dt) = &data.demos[0];
    let dmp = Dmp::fit(&Demonstration::new(pos, vel, *dt), 2, &DmpConfig::default()).unwrap();
    let roll = dmp.rollout(&pos[..2], *dt, pos.len() / 2 - 1).unwrap();
    let err = mse(
        TrajectoryRef::new(pos, 2).unwrap(),
        TrajectoryRef::new(&roll, 2).unwrap(),
    )
    .unwrap();
    eprintln!("DMP Sshape demo 1 reproduction MSE = {err:e} (normalised units²)");
    assert!(err < 3e-4, "MSE {err:e}");
}

/// A minimum-jerk reach has a smooth forcing term, which 15 basis functions represent well.
#[test]
fn reproduces_a_minimum_jerk_reach_and_retargets() {
    let (t_len, dt) = (501, 0.01);
    let tf = (t_len - 1) as f64 * dt;
    let (y0, g) = ([0.3, -0.2], [1.0, 0.5]);
    let mut pos = Vec::new();
    let mut vel = Vec::new();
    for k in 0..t_len {
        let u = k as f64 * dt / tf;
        let p = 10.0 * u.powi(3) - 15.0 * u.powi(4) + 6.0 * u.powi(5);
        let dp = (30.0 * u.powi(2) - 60.0 * u.powi(3) + 30.0 * u.powi(4)) / tf;
        for i in 0..2 {
            pos.push(y0[i] + (g[i] - y0[i]) * p);
            vel.push((g[i] - y0[i]) * dp);
        }
    }
    let dmp = Dmp::fit(
        &Demonstration::new(&pos, &vel, dt),
        2,
        &DmpConfig::default(),
    )
    .unwrap();
    let roll = dmp.rollout(&y0, dt, t_len - 1).unwrap();
    let max_err = roll
        .iter()
        .zip(&pos)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    // Measured 5.8e-3 (the amplitude is 0.7).
    assert!(max_err < 1e-2, "max deviation {max_err:e}");
    // Re-targeted: new start and goal, the same shape scaled per axis, ending at the new goal.
    let (s2, g2) = ([0.0, 0.0], [2.0, -1.0]);
    let roll2 = dmp.rollout_to(&s2, &g2, dt, t_len - 1).unwrap();
    let end = &roll2[roll2.len() - 2..];
    assert!(
        (end[0] - g2[0]).abs() < 1e-2 && (end[1] - g2[1]).abs() < 1e-2,
        "end {end:?}"
    );
    // Halfway the scaled minimum-jerk profile is at the midpoint.
    let mid = &roll2[(t_len / 2) * 2..(t_len / 2) * 2 + 2];
    assert!(
        (mid[0] - 1.0).abs() < 2e-2 && (mid[1] + 0.5).abs() < 2e-2,
        "mid {mid:?}"
    );
}

/// A stroke whose second coordinate starts and ends at almost the same height: per-axis scaling
/// magnifies it when the start moves, the unscaled DMP keeps its size.
#[test]
fn per_axis_scaling_magnifies_a_small_amplitude_and_unscaled_does_not() {
    let (t_len, dt) = (301, 0.01);
    let (mut pos, mut vel) = (Vec::new(), Vec::new());
    for k in 0..t_len {
        let u = k as f64 / (t_len - 1) as f64;
        let tf = (t_len - 1) as f64 * dt;
        pos.extend([1.0 - u, 0.2 * (std::f64::consts::PI * u).sin() + 1e-3 * u]);
        vel.extend([
            -1.0 / tf,
            (0.2 * std::f64::consts::PI * (std::f64::consts::PI * u).cos() + 1e-3) / tf,
        ]);
    }
    let demo = Demonstration::new(&pos, &vel, dt);
    let start = [1.0, 0.1];
    let max_height = |scaling: DmpScaling| {
        let config = DmpConfig {
            scaling,
            ..DmpConfig::default()
        };
        let dmp = Dmp::fit(&demo, 2, &config).unwrap();
        let roll = dmp.rollout(&start, dt, t_len - 1).unwrap();
        roll.chunks(2).map(|p| p[1].abs()).fold(0.0, f64::max)
    };
    // k_y = (0.001 − 0.1) / 0.001 = −99: the 0.2 bump becomes a ~20 swing.
    let per_axis = max_height(DmpScaling::PerAxis);
    assert!(per_axis > 5.0, "per-axis max |y| {per_axis}");
    // k = 1: the bump keeps its size on top of the 0.1 offset.
    let unscaled = max_height(DmpScaling::Unscaled);
    assert!(unscaled < 0.4, "unscaled max |y| {unscaled}");
}

#[test]
fn dmp_set_picks_the_nearest_start() {
    let data = FlatShape::load(Shape::Angle, Some(200));
    let set = fit_dmps(&data.demonstrations(), 2, &DmpConfig::default()).unwrap();
    for (n, (pos, _, _)) in data.demos.iter().enumerate() {
        let near = set.nearest(&pos[..2]);
        // The nearest start to a demo's own start is itself (or a demo starting at the same point).
        let d = set.dmps()[near]
            .start()
            .iter()
            .zip(&pos[..2])
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(d < 1e-12, "demo {n}: nearest {near} at {d}");
    }
    let (pos, _, dt) = &data.demos[2];
    let via_set = set.rollout(&pos[..2], *dt, pos.len() / 2 - 1).unwrap();
    let direct = set.dmps()[set.nearest(&pos[..2])]
        .rollout(&pos[..2], *dt, pos.len() / 2 - 1)
        .unwrap();
    assert!(
        via_set
            .iter()
            .zip(&direct)
            .all(|(a, b)| a.to_bits() == b.to_bits())
    );
}

#[test]
fn bad_input_gives_typed_errors() {
    let pos = [0.0, 0.0, 1.0, 1.0];
    let vel = [0.0; 4];
    let short = Demonstration::new(&pos, &vel, 0.1);
    assert!(matches!(
        Dmp::fit(&short, 2, &DmpConfig::default()),
        Err(BaselineError::InvalidDemo { .. })
    ));
    let pos3 = [0.0, 0.0, 0.5, 0.5, 1.0, 1.0];
    let vel3 = [0.0; 6];
    let ok = Demonstration::new(&pos3, &vel3, 0.1);
    let bad_cfg = DmpConfig {
        n_basis: 1,
        ..DmpConfig::default()
    };
    assert!(matches!(
        Dmp::fit(&ok, 2, &bad_cfg),
        Err(BaselineError::InvalidConfig(_))
    ));
    assert!(matches!(
        Dmp::fit(
            &Demonstration::new(&pos3, &vel3, 0.0),
            2,
            &DmpConfig::default()
        ),
        Err(BaselineError::InvalidDemo { .. })
    ));
    let nan = [0.0, f64::NAN, 0.5, 0.5, 1.0, 1.0];
    assert!(matches!(
        Dmp::fit(
            &Demonstration::new(&nan, &vel3, 0.1),
            2,
            &DmpConfig::default()
        ),
        Err(BaselineError::InvalidDemo { .. })
    ));
    let dmp = Dmp::fit(&ok, 2, &DmpConfig::default()).unwrap();
    assert!(matches!(
        dmp.rollout(&[0.0], 0.1, 5),
        Err(BaselineError::InvalidArgument(_))
    ));
    assert!(matches!(
        dmp.rollout(&[0.0, 0.0], -0.1, 5),
        Err(BaselineError::InvalidArgument(_))
    ));
    assert!(matches!(
        fit_dmps(&[], 2, &DmpConfig::default()),
        Err(BaselineError::InvalidArgument(_))
    ));
    let err = fit_dmps(&[ok, short], 2, &DmpConfig::default()).unwrap_err();
    assert!(
        matches!(err, BaselineError::InvalidDemo { demo: 1, .. }),
        "{err:?}"
    );
}
