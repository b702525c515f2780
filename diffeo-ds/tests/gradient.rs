//! The training gradient through every solver stage and through Dv equals finite differences.

use diffeo_ds::neural_field::{Activation, Architecture, Network, NetworkSpec};
use diffeo_ds::{DiffeoDs, Flow, LatentDynamics, loss_and_gradient};

use crate::common::rk4;

fn loss_at(ds: &DiffeoDs, params: &[f64], xs: &[f64], vs: &[f64]) -> f64 {
    let mut ds = ds.clone();
    ds.set_params(params);
    loss_and_gradient(&ds, xs, vs).unwrap().0
}

fn check(architecture: Architecture, seed: u64) {
    check_flow(architecture, seed, false, false);
}

/// The system of the gradient checks; with `speed`, a learned speed with random (non-zero)
/// parameters.
fn check_flow(architecture: Architecture, seed: u64, pinned: bool, speed: bool) {
    let net = Network::new(NetworkSpec {
        architecture,
        seed,
        ..NetworkSpec::mlp(2, 1, 1, Activation::Tanh)
    })
    .unwrap();
    let target = vec![0.1, -0.1];
    let flow = if pinned {
        Flow::pinned(net, rk4(3), target.clone()).unwrap()
    } else {
        Flow::new(net, rk4(3)).unwrap()
    };
    let latent = LatentDynamics::new(2, vec![1.5, 0.2, 0.2, 0.8]).unwrap();
    let mut ds = DiffeoDs::new(flow, latent, target).unwrap();
    if speed {
        ds = ds.with_speed(random_speed(seed)).unwrap();
    }
    let xs = [0.5, 0.2, -0.3, 0.4, 0.1, -0.6, -0.2, -0.1];
    let vs = [-1.0, 0.3, 0.2, -0.5, 0.0, 0.9, 0.4, 0.1];
    let (value, grad) = loss_and_gradient(&ds, &xs, &vs).unwrap();
    assert!(value > 0.0);
    let params = ds.params();
    assert_eq!(grad.len(), params.len());
    let h = 1e-6;
    let mut worst: f64 = 0.0;
    for i in 0..params.len() {
        let (mut p, mut m) = (params.clone(), params.clone());
        p[i] += h;
        m[i] -= h;
        let fd = (loss_at(&ds, &p, &xs, &vs) - loss_at(&ds, &m, &xs, &vs)) / (2.0 * h);
        let err = (fd - grad[i]).abs() / (1e-6 + fd.abs().max(grad[i].abs()));
        worst = worst.max(err);
        assert!(
            err < 1e-5,
            "{architecture:?} param {i}: gradient {} vs finite difference {fd}",
            grad[i]
        );
    }
    println!(
        "{architecture:?}: {} parameters, worst relative error {worst:.2e}",
        params.len()
    );
}

#[test]
fn gradient_through_the_solver_matches_finite_differences_mlp() {
    check(
        Architecture::Mlp {
            hidden_layers: 2,
            width: 5,
        },
        3,
    );
}

#[test]
fn gradient_of_a_pinned_flow_matches_finite_differences() {
    check_flow(
        Architecture::Mlp {
            hidden_layers: 2,
            width: 5,
        },
        6,
        true,
        false,
    );
}

/// A speed network σ: ℝ² → ℝ (2 × 6 tanh) with every parameter drawn from `seed`, so that
/// s = exp(σ) varies over the plane.
pub fn random_speed(seed: u64) -> diffeo_ds::neural_field::Network {
    let mut sigma = diffeo_ds::speed_network(2, 2, 6, Activation::Tanh, seed).unwrap();
    let params: Vec<f64> = (0..sigma.num_params())
        .map(|i| ((i as f64 + 1.0) * 0.73 + seed as f64).sin() * 0.8)
        .collect();
    sigma.set_params(&params);
    sigma
}

#[test]
fn gradient_with_a_learned_speed_matches_finite_differences() {
    for pinned in [false, true] {
        check_flow(
            Architecture::Mlp {
                hidden_layers: 2,
                width: 5,
            },
            7,
            pinned,
            true,
        );
    }
}

#[test]
fn gradient_through_the_solver_matches_finite_differences_resnet_ln() {
    check(
        Architecture::ResNetLn {
            blocks: 1,
            width: 4,
        },
        4,
    );
}

#[test]
fn loss_of_the_tape_path_equals_the_f64_path() {
    let flow = Flow::new(crate::common::mlp(2, 2, 8, 9), rk4(5)).unwrap();
    let ds = DiffeoDs::new(flow, LatentDynamics::identity(2), vec![0.0, 0.0]).unwrap();
    let xs = vec![0.5, 0.2, -0.3, 0.4];
    let vs = vec![-1.0, 0.3, 0.2, -0.5];
    let (tape_loss, _) = loss_and_gradient(&ds, &xs, &vs).unwrap();
    let data = diffeo_ds::TrainingData::new(2, xs, vs).unwrap();
    let f64_loss = diffeo_ds::loss(&ds, &data, diffeo_ds::JacobianMode::Tangent).unwrap();
    assert!(
        (tape_loss - f64_loss).abs() <= 1e-12 * f64_loss.abs(),
        "{tape_loss} vs {f64_loss}"
    );
}

#[test]
fn sharded_gradient_equals_the_single_shard_gradient() {
    let flow = Flow::new(crate::common::mlp(2, 2, 8, 12), rk4(4)).unwrap();
    let ds = DiffeoDs::new(flow, LatentDynamics::identity(2), vec![0.05, 0.0]).unwrap();
    let xs: Vec<f64> = (0..14).map(|i| (i as f64 * 0.37).sin() * 0.6).collect();
    let vs: Vec<f64> = (0..14).map(|i| (i as f64 * 0.91).cos()).collect();
    let (l1, g1) = loss_and_gradient(&ds, &xs, &vs).unwrap();
    for shards in [2, 3, 7, 50] {
        let (l, g) = diffeo_ds::loss_and_gradient_sharded(&ds, &xs, &vs, shards).unwrap();
        assert!(
            (l - l1).abs() <= 1e-14 * l1,
            "{shards} shards: loss {l} vs {l1}"
        );
        for (a, b) in g.iter().zip(&g1) {
            assert!(
                (a - b).abs() <= 1e-12 * (1.0 + b.abs()),
                "{shards} shards: {a} vs {b}"
            );
        }
        // Same shard count, same bits.
        let (l2, g2) = diffeo_ds::loss_and_gradient_sharded(&ds, &xs, &vs, shards).unwrap();
        assert_eq!(l.to_bits(), l2.to_bits());
        assert!(g.iter().zip(&g2).all(|(a, b)| a.to_bits() == b.to_bits()));
    }
}
