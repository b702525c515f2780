//! Stability by construction: x* is an exact equilibrium, every rollout converges, and the
//! Lyapunov function decreases along every step.

use diffeo_ds::neural_field::{Activation, Init, Network, NetworkSpec};
use diffeo_ds::{DiffeoDs, Flow, JacobianMode, LatentDynamics, RolloutConfig};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::common::{dist, random_ds, rk4};

#[test]
fn target_is_an_exact_equilibrium_in_every_mode() {
    for seed in 0..8 {
        let target = vec![0.3 - 0.1 * seed as f64, 0.05 * seed as f64];
        let ds = random_ds(2, seed, 10, target.clone());
        for mode in JacobianMode::ALL {
            let f = ds.velocity(&target, mode).unwrap();
            assert!(
                f.iter().all(|v| v.abs() <= 1e-12),
                "seed {seed} {mode}: f(x*) = {f:?}"
            );
        }
    }
}

#[test]
fn zero_field_gives_the_latent_system_itself() {
    let mut spec = NetworkSpec::mlp(2, 2, 8, Activation::Tanh);
    spec.init = Init::ZeroField;
    let flow = Flow::new(Network::new(spec).unwrap(), rk4(10)).unwrap();
    let ds = DiffeoDs::new(
        flow,
        LatentDynamics::new(2, vec![2.0, 0.5, 0.5, 1.0]).unwrap(),
        vec![0.1, 0.2],
    )
    .unwrap();
    let f = ds
        .velocity(&[0.5, -0.3], JacobianMode::Variational)
        .unwrap();
    // f = −K (x − x*) = −[[2, .5], [.5, 1]] (0.4, −0.5)
    assert!(
        (f[0] + 0.55).abs() < 1e-15 && (f[1] - 0.3).abs() < 1e-15,
        "{f:?}"
    );
}

#[test]
fn latent_gain_must_be_symmetric_positive_definite() {
    assert!(LatentDynamics::new(2, vec![1.0, 2.0, 2.0, 1.0]).is_err()); // indefinite
    assert!(LatentDynamics::new(2, vec![1.0, 0.5, 0.0, 1.0]).is_err()); // not symmetric
    assert!(LatentDynamics::new(2, vec![1.0, 0.0, 0.0]).is_err()); // wrong size
    assert!(LatentDynamics::new(2, vec![2.0, 0.5, 0.5, 1.0]).is_ok());
}

/// 1 000 random starts in [−1, 1]² (twice the extent of normalised LASA data): every Euler
/// rollout reaches x*, and V(x) = ‖φ⁻¹(x) − y*‖² falls at every step.
#[test]
fn thousand_rollouts_converge_with_decreasing_lyapunov_function() {
    let target = vec![0.0, 0.0];
    let ds = random_ds(2, 11, 10, target.clone());
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let cfg = RolloutConfig {
        stop_radius: Some(1e-2),
        ..RolloutConfig::euler(0.05, 400)
    };
    for k in 0..1000 {
        let x0 = [rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)];
        let path = ds.rollout(&x0, &cfg).unwrap();
        assert!(
            path.reached_target,
            "start {k} {x0:?} ended at {:?}",
            path.last()
        );
        let mut v_prev = f64::INFINITY;
        for i in 0..path.len() {
            let (v, v_dot) = ds.lyapunov(path.state(i)).unwrap();
            assert!(
                v < v_prev,
                "start {k}: V rose at step {i}: {v} after {v_prev}"
            );
            assert!(v_dot < 0.0);
            v_prev = v;
        }
        assert!(dist(path.last(), &target) < 1e-2);
    }
}

#[test]
fn bad_input_is_a_typed_error() {
    let ds = random_ds(2, 1, 10, vec![0.0, 0.0]);
    assert!(matches!(
        ds.velocity(&[f64::NAN, 0.0], JacobianMode::Tangent),
        Err(diffeo_ds::DsError::NonFinite { .. })
    ));
    assert!(matches!(
        ds.velocity(&[0.0; 3], JacobianMode::Tangent),
        Err(diffeo_ds::DsError::DimensionMismatch { .. })
    ));
    assert!(
        ds.rollout(&[0.0, 0.0], &RolloutConfig::euler(-1.0, 10))
            .is_err()
    );
    assert!(ds.velocities(&[0.0; 3], JacobianMode::Tangent).is_err());
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(24))]

    /// A pinned flow fixes its point for any parameters: φ_1(x*) = x*, y* = x*, and x* is an
    /// equilibrium in every mode.
    #[test]
    fn a_pinned_flow_fixes_the_target(
        seed in 0u64..10_000,
        target in proptest::collection::vec(-0.8f64..0.8, 2),
    ) {
        let flow = Flow::pinned(crate::common::mlp(2, 2, 16, seed), rk4(10), target.clone())
            .unwrap();
        let image = flow.flow(&target).unwrap();
        proptest::prop_assert!(dist(&image, &target) <= 1e-15, "{image:?} vs {target:?}");
        let ds = DiffeoDs::new(flow, LatentDynamics::identity(2), target.clone()).unwrap();
        proptest::prop_assert!(dist(ds.latent_target(), &target) <= 1e-15);
        for mode in JacobianMode::ALL {
            let f = ds.velocity(&target, mode).unwrap();
            proptest::prop_assert!(f.iter().all(|v| v.abs() <= 1e-12), "{mode}: {f:?}");
        }
    }
}
