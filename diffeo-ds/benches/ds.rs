//! Latency of f(x) in every Jacobian mode, and the cost of one training step.
//!
//! d = 2, MLP 3 × 64 (tanh), RK4 (3/8 rule) × 10 steps each way: the configuration of issue 12's
//! side-by-side comparison with PyTorch + torchdiffeq.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use diffeo_ds::neural_field::{Activation, Architecture, Network, NetworkSpec};
use diffeo_ds::ode_solvers::Method;
use diffeo_ds::{
    DiffeoDs, Flow, Integration, JacobianMode, LatentDynamics, Precision, TrainingData,
    loss_and_gradient_sharded, loss_and_gradient_sharded_in, rollout_error, solution_error,
    trajectory_loss_and_gradient, trajectory_loss_and_gradient_in,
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
    group.bench_function("tangent, f32", |b| {
        b.iter(|| ds.velocities_in(black_box(&xs), Precision::F32).unwrap())
    });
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
        // The twin on the f32 tape (`--precision f32`).
        group.bench_function(format!("{threads} thread(s), f32"), |b| {
            b.iter(|| {
                loss_and_gradient_sharded_in::<f32>(&ds, black_box(&xs), &vs, threads).unwrap()
            })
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

/// Seven LASA-sized demonstrations (1 000 samples, dt 0.004) of the pinned model's scale.
fn demos() -> TrainingData {
    let (n, dt) = (1000, 0.004);
    let demo = |a: f64| -> Vec<f64> {
        (0..n)
            .flat_map(|k| {
                let s = k as f64 / (n - 1) as f64;
                [
                    0.4 * (1.0 - s) * a.cos(),
                    0.4 * (1.0 - s) * (a + 3.0 * s).sin(),
                ]
            })
            .collect()
    };
    let ps: Vec<Vec<f64>> = (0..7).map(|i| demo(0.1 * i as f64)).collect();
    let vs = vec![0.0; 2 * n];
    let rows: Vec<(&[f64], &[f64], f64)> = ps.iter().map(|p| (&p[..], &vs[..], dt)).collect();
    TrainingData::from_demos(2, &rows).unwrap()
}

/// One Adam step's loss and gradient, velocity term and trajectory term, on one thread: at the
/// defaults (10 pairs and 10 times per demonstration) and at the former 20, each with its twin
/// on the f32 tape.
fn default_step(c: &mut Criterion) {
    let ds = pinned_model();
    let data = demos();
    let mut group = c.benchmark_group("training step, 7 demonstrations, 1 thread");
    group.sample_size(10);
    for per_demo in [10, 20] {
        let rows = data.stratified_rows(per_demo, |_| 0);
        let (xs, vs) = data.gather(&rows);
        group.bench_function(
            format!("velocity term, {per_demo} pairs per demonstration"),
            |b| b.iter(|| loss_and_gradient_sharded(&ds, black_box(&xs), &vs, 1).unwrap()),
        );
        group.bench_function(
            format!("trajectory term, {per_demo} times per demonstration"),
            |b| {
                b.iter(|| {
                    trajectory_loss_and_gradient(&ds, &data, black_box(&rows), 0, 1.0, 1 << 29)
                        .unwrap()
                })
            },
        );
        group.bench_function(
            format!("velocity term, {per_demo} pairs per demonstration, f32"),
            |b| {
                b.iter(|| loss_and_gradient_sharded_in::<f32>(&ds, black_box(&xs), &vs, 1).unwrap())
            },
        );
        group.bench_function(
            format!("trajectory term, {per_demo} times per demonstration, f32"),
            |b| {
                b.iter(|| {
                    let rows = black_box(&rows);
                    trajectory_loss_and_gradient_in::<f32>(&ds, &data, rows, 0, 1.0, 1 << 29)
                        .unwrap()
                })
            },
        );
    }
    group.finish();
    let mut group = c.benchmark_group("rollout monitor, 7 demonstrations x 1000 samples");
    group.sample_size(10);
    group.bench_function("rollout (Euler)", |b| {
        b.iter(|| rollout_error(black_box(&ds), &data).unwrap())
    });
    group.bench_function("solution (closed form)", |b| {
        b.iter(|| solution_error(black_box(&ds), &data).unwrap())
    });
    group.finish();
}

criterion_group!(benches, query, training_step, default_step, resnet);
criterion_main!(benches);
