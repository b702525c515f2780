//! Shared builders for the tests.

use diffeo_ds::neural_field::{Activation, Network, NetworkSpec};
use diffeo_ds::ode_solvers::Method;
use diffeo_ds::{DiffeoDs, Flow, Integration, LatentDynamics};

/// A seeded random MLP field of dimension `d`.
pub fn mlp(d: usize, layers: usize, width: usize, seed: u64) -> Network {
    Network::new(NetworkSpec {
        seed,
        ..NetworkSpec::mlp(d, layers, width, Activation::Tanh)
    })
    .unwrap()
}

/// RK4 (3/8 rule) with `steps` fixed steps.
pub fn rk4(steps: usize) -> Integration {
    Integration::Fixed {
        method: Method::Rk4,
        steps,
    }
}

/// A system with a random MLP field, K = I and target `target`.
pub fn random_ds(d: usize, seed: u64, steps: usize, target: Vec<f64>) -> DiffeoDs {
    let flow = Flow::new(mlp(d, 2, 16, seed), rk4(steps)).unwrap();
    DiffeoDs::new(flow, LatentDynamics::identity(d), target).unwrap()
}

/// Euclidean distance.
pub fn dist(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}
