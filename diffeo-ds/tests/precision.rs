//! f32 on the tape: the loss and gradient against the f64 ones and against finite
//! differences, a short f32 training run, the f32 batch of f against f64, and what f32 refuses.

use std::ops::ControlFlow;

use diffeo_ds::neural_field::Activation;
use diffeo_ds::ode_solvers::Method;
use diffeo_ds::{
    BATCH_CHUNK, DiffeoDs, DsError, Flow, Integration, JacobianMode, LatentDynamics, Precision,
    TrainConfig, TrainingData, loss_and_gradient_sharded, loss_and_gradient_sharded_in,
    speed_network, train, trajectory_loss_and_gradient, trajectory_loss_and_gradient_in,
};
use lasa_data::Shape;

use crate::common::{mlp, random_ds, rk4};

const BUDGET: usize = 64 << 20;

/// A pinned 2 × 16 tanh field with RK4 × 4 and a non-diagonal gain, and eight pairs.
fn problem() -> (DiffeoDs, Vec<f64>, Vec<f64>) {
    let target = vec![0.1, -0.1];
    let flow = Flow::pinned(mlp(2, 2, 16, 5), rk4(4), target.clone()).unwrap();
    let latent = LatentDynamics::new(2, vec![1.5, 0.2, 0.2, 0.8]).unwrap();
    let ds = DiffeoDs::new(flow, latent, target).unwrap();
    let xs = vec![
        0.5, 0.2, -0.3, 0.4, 0.1, -0.6, -0.2, -0.1, 0.7, -0.4, -0.5, -0.5, 0.3, 0.6, 0.0, 0.9,
    ];
    let vs = vec![
        -1.0, 0.3, 0.2, -0.5, 0.0, 0.9, 0.4, 0.1, -0.6, 0.2, 0.5, 0.4, -0.2, -0.7, 0.1, -0.8,
    ];
    (ds, xs, vs)
}

/// The largest entry difference of `a` from `b`, relative to the largest entry of `b`.
fn gap(a: &[f64], b: &[f64]) -> f64 {
    let scale = b.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
    let diff = a
        .iter()
        .zip(b)
        .fold(0.0_f64, |m, (x, y)| m.max((x - y).abs()));
    diff / scale
}

#[test]
fn the_f32_loss_and_gradient_match_f64_at_f32_accuracy() {
    let (ds, xs, vs) = problem();
    for shards in [1, 3] {
        let (l64, g64) = loss_and_gradient_sharded(&ds, &xs, &vs, shards).unwrap();
        let (l32, g32) = loss_and_gradient_sharded_in::<f32>(&ds, &xs, &vs, shards).unwrap();
        let (loss_gap, grad_gap) = ((l32 - l64).abs() / l64, gap(&g32, &g64));
        println!("{shards} shard(s): loss gap {loss_gap:.1e}, gradient gap {grad_gap:.1e}");
        // f32 rounding (ε ≈ 1.2e-7) through two 4-step solves: a few ε, not f64's 1e-16
        // (measured 1.1e-7 and 6.4e-7; the bounds leave 20–30× room).
        assert!(loss_gap < 2e-6, "loss {l32} vs {l64}");
        assert!(grad_gap < 2e-5, "gradient gap {grad_gap:e}");
        assert!(grad_gap > 1e-12, "the f32 path ran in f64");
        // The f64 instantiation is the f64 function, bit for bit.
        let (l, g) = loss_and_gradient_sharded_in::<f64>(&ds, &xs, &vs, shards).unwrap();
        assert_eq!(l.to_bits(), l64.to_bits());
        assert_eq!(g, g64);
    }
}

#[test]
fn the_f32_gradient_matches_finite_differences() {
    let (ds, xs, vs) = problem();
    let (_, g32) = loss_and_gradient_sharded_in::<f32>(&ds, &xs, &vs, 1).unwrap();
    let params = ds.params();
    // Central differences of the f64 loss (f32 losses would drown them in rounding).
    let loss_at = |p: &[f64]| {
        let mut ds = ds.clone();
        ds.set_params(p);
        loss_and_gradient_sharded(&ds, &xs, &vs, 1).unwrap().0
    };
    let h = 1e-6;
    let fd: Vec<f64> = (0..params.len())
        .map(|i| {
            let (mut p, mut m) = (params.clone(), params.clone());
            p[i] += h;
            m[i] -= h;
            (loss_at(&p) - loss_at(&m)) / (2.0 * h)
        })
        .collect();
    let g = gap(&g32, &fd);
    println!("f32 gradient vs finite differences: {g:.1e} of the largest entry");
    // Measured 6.5e-7 (the f64 gradient is within 1e-8 of these differences).
    assert!(g < 2e-5, "f32 gradient vs finite differences: {g:e}");
}

/// Two demonstrations of 30 samples along smooth curves, dt = 0.05.
fn curves() -> TrainingData {
    let demo = |a: f64, b: f64| -> Vec<f64> {
        (0..30)
            .flat_map(|k| {
                let s = f64::from(k) / 29.0;
                [a * (1.0 - s) + 0.1 * s, b * (1.0 - s) * (1.0 - s) - 0.1 * s]
            })
            .collect()
    };
    let (p1, p2) = (demo(0.5, 0.4), demo(-0.4, 0.3));
    let v = vec![0.0; 60];
    TrainingData::from_demos(2, &[(&p1, &v, 0.05), (&p2, &v, 0.05)]).unwrap()
}

#[test]
fn the_f32_trajectory_term_matches_f64_at_f32_accuracy() {
    let target = vec![0.1, -0.1];
    let flow = Flow::new(mlp(2, 2, 8, 3), rk4(4)).unwrap();
    let latent = LatentDynamics::new(2, vec![1.3, 0.0, 0.0, 0.7]).unwrap();
    let ds = DiffeoDs::new(flow, latent, target).unwrap();
    let data = curves();
    let rows: Vec<usize> = (0..data.len()).step_by(5).collect();
    let (l64, g64) = trajectory_loss_and_gradient(&ds, &data, &rows, 2, 0.5, BUDGET).unwrap();
    let (l32, g32) =
        trajectory_loss_and_gradient_in::<f32>(&ds, &data, &rows, 2, 0.5, BUDGET).unwrap();
    let (loss_gap, grad_gap) = ((l32 - l64).abs() / l64, gap(&g32, &g64));
    println!("trajectory: loss gap {loss_gap:.1e}, gradient gap {grad_gap:.1e}");
    // Measured 5.5e-7 and 2.3e-6.
    assert!(loss_gap < 1e-5 && grad_gap < 5e-5 && grad_gap > 1e-12);
}

#[test]
fn a_short_f32_training_lowers_the_loss() {
    let shape = lasa_data::load(Shape::CShape)
        .unwrap()
        .normalize()
        .unwrap()
        .data;
    let (xs, vs) = shape.subsample_to(10).unwrap().training_pairs_flat();
    let data = TrainingData::new(2, xs, vs).unwrap();
    let flow = Flow::new(mlp(2, 2, 16, 1), rk4(6)).unwrap();
    let mut ds = DiffeoDs::new(flow, LatentDynamics::identity(2), vec![0.0, 0.0]).unwrap();
    let config = TrainConfig {
        iterations: 120,
        learning_rate: 1e-2,
        threads: 1,
        precision: Precision::F32,
        ..TrainConfig::default()
    };
    let report = train(&mut ds, &data, None, &config, |_| ControlFlow::Continue(())).unwrap();
    println!(
        "f32 CShape: loss {:.3e} -> {:.3e}",
        report.initial_loss, report.final_loss
    );
    // The reported losses are f64 evaluations of the f64 parameters.
    assert!(report.final_loss * 3.0 <= report.initial_loss, "{report:?}");
}

#[test]
fn a_learned_speed_is_refused_in_f32() {
    let (ds, xs, vs) = problem();
    let sigma = speed_network(2, 1, 4, Activation::Tanh, 0).unwrap();
    let mut ds = ds.with_speed(sigma).unwrap();
    let refused = |e: DsError| {
        assert!(
            matches!(
                e,
                DsError::Unsupported {
                    precision: Precision::F32,
                    ..
                }
            ),
            "{e:?}"
        );
        assert!(e.to_string().contains("learned speed"), "{e}");
    };
    refused(loss_and_gradient_sharded_in::<f32>(&ds, &xs, &vs, 1).unwrap_err());
    let data = TrainingData::new(2, xs.clone(), vs.clone()).unwrap();
    let config = TrainConfig {
        iterations: 1,
        precision: Precision::F32,
        ..TrainConfig::default()
    };
    refused(train(&mut ds, &data, None, &config, |_| ControlFlow::Continue(())).unwrap_err());
    // In f64 the same system trains.
    let config = TrainConfig {
        precision: Precision::F64,
        ..config
    };
    assert!(train(&mut ds, &data, None, &config, |_| ControlFlow::Continue(())).is_ok());
}

#[test]
fn precision_reads_as_f64_or_f32_and_defaults_to_f64() {
    assert_eq!(TrainConfig::default().precision, Precision::F64);
    let p: Precision = serde_json::from_str("\"f32\"").unwrap();
    assert_eq!((p, p.to_string()), (Precision::F32, "f32".to_owned()));
    assert_eq!(Precision::of::<f64>(), Precision::F64);
    assert_eq!(Precision::of::<f32>(), Precision::F32);
    assert_eq!("f32".parse::<Precision>().unwrap(), Precision::F32);
    let err = "f16".parse::<Precision>().unwrap_err();
    assert!(err.to_string().contains("valid: f64, f32"), "{err}");
}

/// `n` points of dimension 2 spread over [−0.7, 0.7]².
fn grid_points(n: usize) -> Vec<f64> {
    (0..2 * n)
        .map(|i| 0.7 * ((i as f64) * 0.377).sin())
        .collect()
}

#[test]
fn the_f32_batch_of_f_matches_f64_at_f32_accuracy_on_any_thread_count() {
    // The pinned field with a non-diagonal gain, and an unpinned one; more than one chunk and
    // a ragged last one.
    let xs = grid_points(2 * BATCH_CHUNK + 7);
    for ds in [problem().0, random_ds(2, 4, 10, vec![0.1, 0.2])] {
        let f64s = ds.velocities(&xs, JacobianMode::Tangent).unwrap();
        let f32s = ds.velocities_in(&xs, Precision::F32).unwrap();
        let g = gap(&f32s, &f64s);
        println!("f32 batch of f: {g:.1e} of the largest entry");
        // Measured 3.9e-7 and 5.7e-7: a few f32 ε through two solves.
        assert!(g < 5e-6 && g > 1e-12, "f32 batch gap {g:e}");
        assert_eq!(ds.velocities_in(&xs, Precision::F64).unwrap(), f64s);
        let one_thread = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap()
            .install(|| ds.velocities_in(&xs, Precision::F32).unwrap());
        assert_eq!(one_thread, f32s, "the f32 batch depends on the threads");
    }
}

#[test]
fn the_f32_batch_refuses_what_its_tape_cannot_run() {
    let (ds, xs, _) = problem();
    let sigma = speed_network(2, 1, 4, Activation::Tanh, 0).unwrap();
    let err = ds
        .clone()
        .with_speed(sigma)
        .unwrap()
        .velocities_in(&xs, Precision::F32)
        .unwrap_err();
    assert!(matches!(err, DsError::Unsupported { .. }), "{err:?}");
    let adaptive = Integration::Adaptive {
        method: Method::Dopri5,
        rtol: 1e-6,
        atol: 1e-9,
    };
    let flow = Flow::new(mlp(2, 2, 8, 1), adaptive).unwrap();
    let ds_adaptive = DiffeoDs::new(flow, LatentDynamics::identity(2), vec![0.0; 2]).unwrap();
    let err = ds_adaptive.velocities_in(&xs, Precision::F32).unwrap_err();
    assert!(matches!(err, DsError::InvalidConfig(_)), "{err:?}");
    assert!(ds_adaptive.velocities_in(&xs, Precision::F64).is_ok());
    let mut bad = xs.clone();
    bad[5] = f64::NAN;
    let err = ds.velocities_in(&bad, Precision::F32).unwrap_err();
    assert!(err.to_string().contains("query point"), "{err}");
    let err = ds.velocities_in(&xs[..3], Precision::F32).unwrap_err();
    assert!(matches!(err, DsError::DimensionMismatch { .. }), "{err:?}");
}
