//! The learned speed keeps the guarantees for any parameter values: f(x*) = 0, f = s(x) times
//! the system without the speed, s > 0, and V̇ < 0 away from x*, with V̇ the derivative of V
//! along f.

use diffeo_ds::neural_field::Activation;
use diffeo_ds::{DiffeoDs, Flow, JacobianMode, LatentDynamics, speed_network};
use proptest::prelude::*;

use crate::common::{dist, mlp, rk4};

/// A system with a random field (pinned or not), K = diag(1.3, 0.7), and a speed network whose
/// parameters are `sigma_params` (67 of them: 2 × 6 tanh).
fn system(seed: u64, pinned: bool, target: &[f64], sigma_params: &[f64]) -> (DiffeoDs, DiffeoDs) {
    let net = mlp(2, 2, 12, seed);
    let flow = if pinned {
        Flow::pinned(net, rk4(8), target.to_vec()).unwrap()
    } else {
        Flow::new(net, rk4(8)).unwrap()
    };
    let latent = LatentDynamics::new(2, vec![1.3, 0.0, 0.0, 0.7]).unwrap();
    let plain = DiffeoDs::new(flow, latent, target.to_vec()).unwrap();
    let mut sigma = speed_network(2, 2, 6, Activation::Tanh, seed).unwrap();
    sigma.set_params(sigma_params);
    (plain.clone(), plain.with_speed(sigma).unwrap())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    #[test]
    fn a_learned_speed_keeps_the_equilibrium_and_the_lyapunov_decrease(
        seed in 0u64..10_000,
        pinned in any::<bool>(),
        target in proptest::collection::vec(-0.5f64..0.5, 2),
        sigma_params in proptest::collection::vec(-1.5f64..1.5, 67),
        x in proptest::collection::vec(-0.9f64..0.9, 2),
    ) {
        prop_assume!(dist(&x, &target) > 0.05);
        let (plain, ds) = system(seed, pinned, &target, &sigma_params);
        for mode in JacobianMode::ALL {
            let f = ds.velocity(&target, mode).unwrap();
            prop_assert!(f.iter().all(|v| v.abs() <= 1e-12), "{mode}: f(x*) = {f:?}");
        }
        let s = ds.speed(&x).unwrap();
        prop_assert!(s > 0.0 && s.is_finite());
        for mode in [JacobianMode::Tangent, JacobianMode::BackwardJacobian] {
            let (f, f_plain) = (ds.velocity(&x, mode).unwrap(), plain.velocity(&x, mode).unwrap());
            for (a, b) in f.iter().zip(&f_plain) {
                prop_assert!((a - s * b).abs() <= 1e-12 * (1.0 + a.abs()), "{mode}: {a} vs {s} × {b}");
            }
        }
        let (v, v_dot) = ds.lyapunov(&x).unwrap();
        prop_assert!(v > 0.0 && v_dot < 0.0, "V = {v}, V̇ = {v_dot}");
        // V̇ is dV/dt along f: a central difference of V along the BackwardJacobian f (which
        // is exact for the numerical map).
        let f = ds.velocity(&x, JacobianMode::BackwardJacobian).unwrap();
        let h = 1e-5;
        let at = |sign: f64| {
            let p: Vec<f64> = x.iter().zip(&f).map(|(a, b)| a + sign * h * b).collect();
            ds.lyapunov(&p).unwrap().0
        };
        let fd = (at(1.0) - at(-1.0)) / (2.0 * h);
        prop_assert!((fd - v_dot).abs() <= 1e-5 * v_dot.abs() + 1e-9, "V̇ {v_dot} vs finite difference {fd}");
    }
}

#[test]
fn a_speed_network_of_the_wrong_shape_is_refused() {
    let plain = crate::common::random_ds(2, 1, 4, vec![0.0, 0.0]);
    let wrong = speed_network(3, 1, 4, Activation::Tanh, 0).unwrap();
    assert!(plain.clone().with_speed(wrong).is_err());
    let field = mlp(2, 1, 4, 0);
    assert!(plain.with_speed(field).is_err());
}

#[test]
fn with_a_learned_speed_the_trajectory_term_is_a_path_term_only() {
    let ds = crate::common::random_ds(2, 1, 4, vec![0.0, 0.0])
        .with_speed(speed_network(2, 1, 4, Activation::Tanh, 0).unwrap())
        .unwrap();
    let (xs, vs) = (
        [0.5, 0.5, 0.2, 0.2, 0.0, 0.0],
        [-1.0, -1.0, -0.5, -0.5, 0.0, 0.0],
    );
    let data = diffeo_ds::TrainingData::from_demos(2, &[(&xs[..], &vs[..], 0.1)]).unwrap();
    let err = diffeo_ds::trajectory_loss(&ds, &data, &[1, 2], 0, 0.0).unwrap_err();
    assert!(err.to_string().contains("learned speed"), "{err}");
    // A window spanning the record matches anywhere along the path, which a speed leaves as
    // it is: that term is defined, and equals the same system's without the speed.
    let path = diffeo_ds::trajectory_loss(&ds, &data, &[1, 2], 3, 0.0).unwrap();
    let without =
        DiffeoDs::new(ds.flow().clone(), ds.latent().clone(), ds.target().to_vec()).unwrap();
    assert_eq!(
        path.to_bits(),
        diffeo_ds::trajectory_loss(&without, &data, &[1, 2], 3, 0.0)
            .unwrap()
            .to_bits()
    );
}
