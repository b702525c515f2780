//! The ndarray boundary equals the slice APIs, and array training data equals slice data.

use diffeo_ds::ndarray::{Array2, Axis, ShapeBuilder, Slice};
use diffeo_ds::{JacobianMode, RolloutConfig, TrainingData};

use crate::common::random_ds;

fn grid(n: usize) -> Array2<f64> {
    Array2::from_shape_fn((n, 2), |(i, j)| 0.6 * ((i * 2 + j) as f64 * 0.41).sin())
}

#[test]
fn array_velocities_equal_the_slice_batch_in_any_layout() {
    let ds = random_ds(2, 3, 10, vec![0.0, 0.0]);
    let xs = grid(37);
    let flat: Vec<f64> = xs.iter().copied().collect();
    let expected = ds.velocities(&flat, JacobianMode::Tangent).unwrap();
    let got = ds
        .velocities_array(xs.view(), JacobianMode::Tangent)
        .unwrap();
    assert_eq!(got.shape(), &[37, 2]);
    assert_eq!(got.as_slice().unwrap(), expected.as_slice());
    // A column-major copy and a strided view give the same numbers.
    let mut fortran = Array2::zeros((37, 2).f());
    fortran.assign(&xs);
    let got_f = ds
        .velocities_array(fortran.view(), JacobianMode::Tangent)
        .unwrap();
    assert_eq!(got_f, got);
    let stride = Slice::new(0, None, 2); // every other row: a strided view
    let every_other = ds
        .velocities_array(xs.slice_axis(Axis(0), stride), JacobianMode::Tangent)
        .unwrap();
    assert_eq!(every_other, got.slice_axis(Axis(0), stride));
    // The wrong column count is an error, not a panic.
    assert!(
        ds.velocities_array(Array2::zeros((3, 3)).view(), JacobianMode::Tangent)
            .is_err()
    );
}

#[test]
fn array_rollouts_jacobians_and_lyapunov_equal_the_point_apis() {
    let ds = random_ds(2, 4, 10, vec![0.0, 0.0]);
    let starts = grid(5);
    let config = RolloutConfig::euler(0.01, 20);
    let paths = ds.rollouts_array(starts.view(), &config).unwrap();
    for (row, path) in starts.rows().into_iter().zip(&paths) {
        let single = ds.rollout(row.as_slice().unwrap(), &config).unwrap();
        assert_eq!(path.shape(), &[21, 2]);
        let diff = path
            .iter()
            .zip(&single.states)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(diff <= 1e-12, "{diff}");
    }
    // f(x) = J_1(y) f0(y) with y = φ⁻¹(x): the Jacobians push the latent velocity forward.
    let jac = ds.jacobians_array(starts.view()).unwrap();
    let (v, v_dot) = ds.lyapunov_array(starts.view()).unwrap();
    for (i, row) in starts.rows().into_iter().enumerate() {
        let x = row.as_slice().unwrap();
        let y = ds.flow().inverse_flow(x).unwrap();
        let ys = ds.latent_target();
        let f0 = [-(y[0] - ys[0]), -(y[1] - ys[1])];
        let f = ds.velocity(x, JacobianMode::Variational).unwrap();
        for r in 0..2 {
            let pushed = jac[[i, r, 0]] * f0[0] + jac[[i, r, 1]] * f0[1];
            assert!((pushed - f[r]).abs() <= 1e-10, "{pushed} vs {}", f[r]);
        }
        assert_eq!((v[i], v_dot[i]), ds.lyapunov(x).unwrap());
    }
}

#[test]
fn training_data_from_arrays_equals_from_demos() {
    let a = grid(8);
    let b = grid(6) * 0.5;
    let flat = |m: &Array2<f64>| m.iter().copied().collect::<Vec<f64>>();
    let (fa, fb) = (flat(&a), flat(&b));
    let from_slices = TrainingData::from_demos(2, &[(&fa, &fa, 0.1), (&fb, &fb, 0.2)]).unwrap();
    let from_arrays = TrainingData::from_arrays(&[
        (a.view(), a.view(), Some(0.1)),
        (b.view(), b.view(), Some(0.2)),
    ])
    .unwrap();
    assert_eq!(from_arrays, from_slices);
    assert_eq!(from_arrays.positions_array().shape(), &[14, 2]);
    assert_eq!(
        from_arrays.velocities_array().row(8).to_vec(),
        fb[..2].to_vec()
    );
    // Mismatched shapes are errors.
    let short = grid(7);
    assert!(TrainingData::from_arrays(&[(a.view(), short.view(), None)]).is_err());
    let wide = Array2::<f64>::zeros((6, 3));
    assert!(
        TrainingData::from_arrays(&[(a.view(), a.view(), None), (wide.view(), wide.view(), None)])
            .is_err()
    );
}

#[test]
fn subsampled_training_data_equals_the_lasa_subsampling() {
    let raw = lasa_data::load(lasa_data::Shape::Sshape).unwrap();
    let as_data = |shape: &lasa_data::ShapeData| {
        let flat: Vec<(Vec<f64>, Vec<f64>, f64)> = shape
            .demos
            .iter()
            .map(|d| (d.pos_flat(), d.vel_flat(), d.dt))
            .collect();
        let refs: Vec<(&[f64], &[f64], f64)> = flat
            .iter()
            .map(|(p, v, dt)| (p.as_slice(), v.as_slice(), *dt))
            .collect();
        TrainingData::from_demos(2, &refs).unwrap()
    };
    for n in [2, 30, 101, 1000] {
        let ours = as_data(&raw).subsample_to(n).unwrap();
        assert_eq!(ours, as_data(&raw.subsample_to(n).unwrap()), "n = {n}");
    }
    assert!(as_data(&raw).subsample_to(1001).is_err());
    assert!(as_data(&raw).subsample_to(1).is_err());
    // The mean endpoint of LASA's raw demonstrations is the shape's target.
    let target = raw.target().unwrap();
    assert_eq!(as_data(&raw).mean_endpoint(), target.to_vec());
}
