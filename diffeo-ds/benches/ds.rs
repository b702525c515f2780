//! Latency of f(x) in every Jacobian mode, and the cost of one training step.
//!
//! d = 2, MLP 3 × 64 (tanh), RK4 (3/8 rule) × 10 steps each way: the configuration of issue 12's
//! side-by-side comparison with PyTorch + torchdiffeq.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use diffeo_ds::neural_field::{Activation, Architecture, Network, NetworkSpec};
use diffeo_ds::ode_solvers::Method;
use diffeo_ds::{
    DiffeoDs, Flow, Integration, JacobianMode, LatentDynamics, loss_and_gradient_sharded,
};

const RK4_10: Integration = Integration::Fixed {
    method: Method::Rk4,
    steps: 10,
};

fn model() -> DiffeoDs {
    let net = Network::new(NetworkSpec::mlp(2, 3, 64, Activation::Tanh)).unwrap();
    let flow = Flow::new(net, RK4_10).unwrap();
    DiffeoDs::new(flow, LatentDynamics::identity(2), vec![0.0, 0.0]).unwrap()
}

/// The same network as a flow pinned at the target (the `train` default).
fn pinned_model() -> DiffeoDs {
    let net = Network::new(NetworkSpec::mlp(2, 3, 64, Activation::Tanh)).unwrap();
    let flow = Flow::pinned(net, RK4_10, vec![0.0, 0.0]).unwrap();
    DiffeoDs::new(flow, LatentDynamics::identity(2), vec![0.0, 0.0]).unwrap()
}

/// The paper's LASA network: ResNet, 10 blocks of width 512.
fn resnet_model() -> DiffeoDs {
    let spec = NetworkSpec {
        architecture: Architecture::ResNet {
            blocks: 10,
            width: 512,
        },
        ..NetworkSpec::mlp(2, 1, 1, Activation::Tanh)
    };
    let flow = Flow::pinned(Network::new(spec).unwrap(), RK4_10, vec![0.0, 0.0]).unwrap();
    DiffeoDs::new(flow, LatentDynamics::identity(2), vec![0.0, 0.0]).unwrap()
}

fn points(n: usize) -> Vec<f64> {
    (0..2 * n)
        .map(|i| 0.5 * ((i as f64) * 0.731).sin())
        .collect()
}

fn query(c: &mut Criterion) {
    let ds = model();
    let mut ws = ds.workspace();
    let mut out = [0.0; 2];
    let mut ws_pinned = pinned_model().workspace();
    let mut group = c.benchmark_group("f(x) single query");
    for mode in JacobianMode::ALL {
        group.bench_function(mode.name(), |b| {
            b.iter(|| {
                ds.velocity_into(black_box(&[0.3, -0.2]), mode, &mut out, &mut ws)
                    .unwrap()
            })
        });
    }
    group.finish();
    let pinned = pinned_model();
    let mut group = c.benchmark_group("f(x) single query, pinned flow");
    for mode in JacobianMode::ALL {
        group.bench_function(mode.name(), |b| {
            b.iter(|| {
                pinned
                    .velocity_into(black_box(&[0.3, -0.2]), mode, &mut out, &mut ws_pinned)
                    .unwrap()
            })
        });
    }
    group.finish();
    let xs = points(1000);
    let mut group = c.benchmark_group("f(x) batch of 1000");
    group.sample_size(10);
    for mode in JacobianMode::ALL {
        group.bench_function(mode.name(), |b| {
            b.iter(|| ds.velocities(black_box(&xs), mode).unwrap())
        });
    }
    group.finish();
}

fn training_step(c: &mut Criterion) {
    let ds = model();
    let xs = points(700);
    let vs: Vec<f64> = xs.iter().map(|x| -x).collect();
    let mut group = c.benchmark_group("loss and gradient, 700 points");
    group.sample_size(10);
    for threads in [1, 2] {
        group.bench_function(format!("{threads} thread(s)"), |b| {
            b.iter(|| loss_and_gradient_sharded(&ds, black_box(&xs), &vs, threads).unwrap())
        });
    }
    group.finish();
    let pinned = pinned_model();
    let mut group = c.benchmark_group("loss and gradient, 700 points, pinned flow");
    group.sample_size(10);
    group.bench_function("2 thread(s)", |b| {
        b.iter(|| loss_and_gradient_sharded(&pinned, black_box(&xs), &vs, 2).unwrap())
    });
    group.finish();
}

fn resnet(c: &mut Criterion) {
    let ds = resnet_model();
    let mut ws = ds.workspace();
    let mut out = [0.0; 2];
    let xs = points(100);
    let mut group = c.benchmark_group("ResNet 10 x 512");
    group.sample_size(10);
    for mode in [JacobianMode::BackwardJacobian, JacobianMode::Tangent] {
        group.bench_function(format!("single query/{}", mode.name()), |b| {
            b.iter(|| {
                ds.velocity_into(black_box(&[0.3, -0.2]), mode, &mut out, &mut ws)
                    .unwrap()
            })
        });
        group.bench_function(format!("batch of 100/{}", mode.name()), |b| {
            b.iter(|| ds.velocities(black_box(&xs), mode).unwrap())
        });
    }
    group.finish();
}

criterion_group!(benches, query, training_step, resnet);
criterion_main!(benches);
