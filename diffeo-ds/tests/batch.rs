//! The batched paths (one solve for many points) equal the point-by-point ones.

use diffeo_ds::{BATCH_CHUNK, JacobianMode, RolloutConfig};

use crate::common::random_ds;

fn points(n: usize, d: usize) -> Vec<f64> {
    (0..n * d)
        .map(|i| 0.7 * ((i as f64) * 0.377).sin())
        .collect()
}

#[test]
fn batched_velocities_equal_point_by_point_in_every_mode() {
    for d in [2, 3] {
        let ds = random_ds(d, 5, 10, vec![0.1; d]);
        // More than one chunk, and a ragged last one.
        let xs = points(2 * BATCH_CHUNK + 7, d);
        for mode in JacobianMode::ALL {
            let batch = ds.velocities(&xs, mode).unwrap();
            for (x, f) in xs.chunks_exact(d).zip(batch.chunks_exact(d)) {
                let single = ds.velocity(x, mode).unwrap();
                for (a, b) in f.iter().zip(&single) {
                    assert!((a - b).abs() <= 1e-12, "{mode:?}, d = {d}: {a} vs {b}");
                }
            }
        }
    }
}

#[test]
fn a_bad_point_in_a_batch_is_named() {
    let ds = random_ds(2, 1, 10, vec![0.0, 0.0]);
    let mut xs = points(40, 2);
    xs[31] = f64::NAN;
    let err = ds.velocities(&xs, JacobianMode::Tangent).unwrap_err();
    assert!(err.to_string().contains("query point"), "{err}");
}

#[test]
fn lockstep_rollouts_equal_single_rollouts() {
    let ds = random_ds(2, 3, 10, vec![0.0, 0.0]);
    let starts = points(9, 2);
    let config = RolloutConfig {
        stop_radius: Some(0.2),
        ..RolloutConfig::euler(0.05, 120)
    };
    let many = ds.rollouts(&starts, &config).unwrap();
    for (x0, r) in starts.chunks_exact(2).zip(&many) {
        let one = ds.rollout(x0, &config).unwrap();
        assert_eq!(one.len(), r.len());
        assert_eq!(one.reached_target, r.reached_target);
        for (a, b) in one.states.iter().zip(&r.states) {
            assert!((a - b).abs() <= 1e-12, "{a} vs {b}");
        }
    }
}
