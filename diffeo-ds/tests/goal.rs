//! A moved goal (design notes §7): f'(x) = f((x − x*') + x*) has its equilibrium at x*', every
//! rollout from random starts converges to x*' and V' falls along it.

use diffeo_ds::{DiffeoDs, DsError, Flow, JacobianMode, LatentDynamics, MovedGoal, RolloutConfig};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::common::{dist, mlp, random_ds, rk4};

/// A system with a random field pinned at its target.
fn pinned_ds(d: usize, seed: u64, target: Vec<f64>) -> DiffeoDs {
    let flow = Flow::pinned(mlp(d, 2, 16, seed), rk4(10), target.clone()).unwrap();
    DiffeoDs::new(flow, LatentDynamics::identity(d), target).unwrap()
}

#[test]
fn the_moved_goal_is_an_exact_equilibrium_of_a_pinned_flow() {
    for seed in 0..6 {
        let d = 2 + seed as usize % 3;
        let target: Vec<f64> = (0..d)
            .map(|i| 0.1 * i as f64 - 0.07 * seed as f64)
            .collect();
        let ds = pinned_ds(d, seed, target.clone());
        let goal: Vec<f64> = (0..d)
            .map(|i| 0.3 + 0.11 * i as f64 + 0.013 * seed as f64)
            .collect();
        let moved = MovedGoal::new(&ds, goal.clone()).unwrap();
        assert_eq!(moved.to_original(&goal), target, "seed {seed}");
        for mode in JacobianMode::ALL {
            let f = moved.velocity(&goal, mode).unwrap();
            // f'(x*') is f(x*) bit for bit, in every mode ...
            assert_eq!(f, ds.velocity(&target, mode).unwrap(), "seed {seed} {mode}");
            // ... which a pinned flow makes exactly zero (backward-jacobian: to rounding, its
            // d × d solve of the transported unit blocks can leave 1e-17).
            if mode == JacobianMode::BackwardJacobian {
                assert!(
                    f.iter().all(|v| v.abs() < 1e-15),
                    "seed {seed} {mode}: {f:?}"
                );
            } else {
                assert!(
                    f.iter().all(|v| *v == 0.0),
                    "seed {seed} {mode}: f'(x*') = {f:?}"
                );
            }
        }
        let (v, v_dot) = moved.lyapunov(&goal).unwrap();
        assert_eq!((v, v_dot), (0.0, 0.0));
        // Away from the goal f' is not zero and equals f at the shifted point.
        let x: Vec<f64> = goal.iter().map(|g| g + 0.2).collect();
        let f_moved = moved.velocity(&x, JacobianMode::Tangent).unwrap();
        let f = ds
            .velocity(&moved.to_original(&x), JacobianMode::Tangent)
            .unwrap();
        assert_eq!(f_moved, f);
        assert!(f.iter().any(|v| v.abs() > 1e-3), "{f:?}");
    }
}

/// 300 random starts in the box [−1, 1]^d around the new goal (a goal 0.8 away from the trained
/// target, further than the box's half width): every Euler rollout reaches x*', the trained
/// target is not where they end, and V'(x) falls at every step.
#[test]
fn rollouts_from_random_starts_converge_to_the_moved_goal_with_falling_lyapunov_function() {
    for (d, seed, pinned) in [(2, 3, true), (3, 4, true), (2, 5, false)] {
        let target = vec![0.05; d];
        let ds = if pinned {
            pinned_ds(d, seed, target.clone())
        } else {
            random_ds(d, seed, 10, target.clone())
        };
        let goal: Vec<f64> = (0..d).map(|i| if i == 0 { 0.85 } else { -0.3 }).collect();
        let moved = MovedGoal::new(&ds, goal.clone()).unwrap();
        let cfg = RolloutConfig {
            stop_radius: Some(1e-2),
            ..RolloutConfig::euler(0.05, 600)
        };
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let starts: Vec<f64> = (0..300 * d)
            .map(|i| goal[i % d] + rng.random_range(-1.0..1.0))
            .collect();
        let paths = moved.rollouts(&starts, &cfg).unwrap();
        for (k, (path, x0)) in paths.iter().zip(starts.chunks_exact(d)).enumerate() {
            assert_eq!(path.state(0), x0, "the path starts at its own start");
            assert!(
                path.reached_target,
                "d {d} start {k} {x0:?} ended at {:?}",
                path.last()
            );
            assert!(dist(path.last(), &goal) < 1e-2);
            assert!(dist(path.last(), &target) > 0.5);
            let mut v_prev = f64::INFINITY;
            for i in 0..path.len() {
                let (v, v_dot) = moved.lyapunov(path.state(i)).unwrap();
                assert!(
                    v < v_prev,
                    "d {d} start {k}: V' rose at step {i}: {v} after {v_prev}"
                );
                assert!(v_dot < 0.0 || v == 0.0);
                v_prev = v;
            }
        }
        // The check of the same starts agrees: converged, V' falling, starts reported as given.
        let checks = moved.check_paths(&starts, &cfg, 100).unwrap();
        assert_eq!(checks.len(), 300);
        for (c, x0) in checks.iter().zip(starts.chunks_exact(d)) {
            assert_eq!(c.start, x0);
            assert_eq!(c.outcome, diffeo_ds::PathOutcome::Converged);
            assert!(c.lyapunov_decreasing && c.final_distance < 1e-2);
        }
        // One start alone gives the lockstep batch's path to rounding.
        let single = moved.rollout(&starts[..d], &cfg).unwrap();
        assert_eq!(single.len(), paths[0].len());
        assert!(dist(single.last(), paths[0].last()) < 1e-12);
    }
}

#[test]
fn a_goal_of_the_wrong_dimension_or_not_finite_is_a_typed_error() {
    let ds = pinned_ds(3, 1, vec![0.0; 3]);
    assert!(matches!(
        MovedGoal::new(&ds, vec![0.1, 0.2]),
        Err(DsError::DimensionMismatch {
            what: "moved goal",
            expected: 3,
            got: 2
        })
    ));
    assert!(matches!(
        MovedGoal::new(&ds, vec![0.1, f64::NAN, 0.0]),
        Err(DsError::NonFinite { what: "moved goal" })
    ));
    let moved = MovedGoal::new(&ds, vec![0.1, 0.2, 0.3]).unwrap();
    assert!(matches!(
        moved.velocity(&[0.0; 2], JacobianMode::Tangent),
        Err(DsError::DimensionMismatch { .. })
    ));
    assert!(matches!(
        moved.rollouts(&[0.0; 4], &RolloutConfig::euler(0.05, 10)),
        Err(DsError::DimensionMismatch { .. })
    ));
    assert!(matches!(
        moved.velocity(&[0.0, f64::INFINITY, 0.0], JacobianMode::Tangent),
        Err(DsError::NonFinite { .. })
    ));
}
