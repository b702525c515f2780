//! Every tape op's gradient equals central finite differences (relative error ≤ 1e-6).

use crate::common::{check_op_gradient, random_matrix, rng};
use neural_field::{Activation, Matrix, Tape, TapeError, Var};
use proptest::prelude::*;

const TOL: f64 = 1e-6;

/// (name, inputs, graph builder).
type Case = (
    &'static str,
    Vec<Matrix>,
    Box<dyn Fn(&mut Tape, &[Var]) -> Var>,
);
const ACTS: [Activation; 6] = [
    Activation::Tanh,
    Activation::Softplus,
    Activation::Sigmoid,
    Activation::Elu,
    Activation::Sin,
    Activation::Swish,
];

/// A well-conditioned batch of d×d matrices: 2.5·I + U(−0.5, 0.5) per row.
fn well_conditioned(seed: u64, b: usize, d: usize) -> Matrix {
    let mut m = random_matrix(&mut rng(seed), b, d * d, -0.5, 0.5);
    for r in 0..b {
        for i in 0..d {
            m.row_mut(r)[i * d + i] += 2.5;
        }
    }
    m
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 32, ..ProptestConfig::default() })]

    #[test]
    fn binary_and_linear_ops(r in 1usize..5, c in 1usize..5, k in 1usize..4, seed in any::<u64>()) {
        let mut g = rng(seed);
        let a = random_matrix(&mut g, r, c, -2.0, 2.0);
        let b = random_matrix(&mut g, r, c, -2.0, 2.0);
        let w = random_matrix(&mut g, c, k, -2.0, 2.0);
        let bias = random_matrix(&mut g, 1, c, -2.0, 2.0);
        let bias_k = random_matrix(&mut g, 1, k, -2.0, 2.0);
        let two = [a.clone(), b.clone()];
        let cases: Vec<Case> = vec![
            ("matmul", vec![a.clone(), w.clone()], Box::new(|t, v| t.matmul(v[0], v[1]))),
            ("linear", vec![a.clone(), w.clone(), bias_k.clone()], Box::new(move |t, v| t.linear(v[0], v[1], v[2], r.div_ceil(2)))),
            ("add", two.to_vec(), Box::new(|t, v| t.add(v[0], v[1]))),
            ("sub", two.to_vec(), Box::new(|t, v| t.sub(v[0], v[1]))),
            ("mul", two.to_vec(), Box::new(|t, v| t.mul(v[0], v[1]))),
            ("scale", vec![a.clone()], Box::new(|t, v| t.scale(v[0], -1.7))),
            ("affine", vec![a.clone()], Box::new(|t, v| t.affine(v[0], 0.3, 2.0))),
            ("lincomb", two.to_vec(), Box::new(|t, v| t.lincomb(Some(v[0]), &[(0.5, v[1]), (-2.0, v[0])]))),
            ("lincomb_nobase", two.to_vec(), Box::new(|t, v| t.lincomb(None, &[(0.25, v[1]), (3.0, v[0])]))),
            ("add_bias", vec![a.clone(), bias.clone()], Box::new(|t, v| t.add_bias(v[0], v[1]))),
            ("add_bias_rows", vec![a.clone(), bias.clone()], Box::new(move |t, v| t.add_bias_rows(v[0], v[1], 0..r.div_ceil(2)))),
            ("square", vec![a.clone()], Box::new(|t, v| t.square(v[0]))),
            ("cos", vec![a.clone()], Box::new(|t, v| t.cos(v[0]))),
            ("exp", vec![a.clone()], Box::new(|t, v| t.exp(v[0]))),
            ("sum", vec![a.clone()], Box::new(|t, v| t.sum(v[0]))),
            ("mean", vec![a.clone()], Box::new(|t, v| t.mean(v[0]))),
            ("row_sum", vec![a.clone()], Box::new(|t, v| t.row_sum(v[0]))),
            ("row_mean", vec![a.clone()], Box::new(|t, v| t.row_mean(v[0]))),
            ("slice_cols", vec![a.clone()], Box::new(move |t, v| t.slice_cols(v[0], c / 2, c - c / 2))),
            ("slice_rows", vec![a.clone()], Box::new(move |t, v| t.slice_rows(v[0], r / 2, r - r / 2))),
            ("stack_cols", two.to_vec(), Box::new(|t, v| t.stack_cols(&[v[0], v[1], v[0]]))),
            ("stack_rows", two.to_vec(), Box::new(|t, v| t.stack_rows(&[v[1], v[0]]))),
            ("layer_norm", vec![a.clone()], Box::new(|t, v| t.layer_norm(v[0], 1e-3))),
        ];
        for (name, inputs, build) in &cases {
            let e = check_op_gradient(inputs, seed, build.as_ref());
            prop_assert!(e <= TOL, "{name}: relative error {e:e}");
        }
    }

    #[test]
    fn broadcast_ops(r in 1usize..5, c in 1usize..5, seed in any::<u64>()) {
        let mut g = rng(seed);
        let a = random_matrix(&mut g, r, c, -2.0, 2.0);
        let col = random_matrix(&mut g, r, 1, -2.0, 2.0);
        let row = random_matrix(&mut g, 1, c, -2.0, 2.0);
        let s = random_matrix(&mut g, 1, 1, -2.0, 2.0);
        let pos = random_matrix(&mut g, r, c, 0.2, 3.0);
        let cases: Vec<Case> = vec![
            ("scale_rows", vec![a.clone(), col.clone()], Box::new(|t, v| t.scale_rows(v[0], v[1]))),
            ("add_col", vec![a.clone(), col.clone()], Box::new(|t, v| t.add_col(v[0], v[1]))),
            ("mul_row", vec![a.clone(), row.clone()], Box::new(|t, v| t.mul_row(v[0], v[1]))),
            ("scale_by", vec![a.clone(), s.clone()], Box::new(|t, v| t.scale_by(v[0], v[1]))),
            ("log", vec![pos.clone()], Box::new(|t, v| t.log(v[0]).unwrap())),
            ("powf", vec![pos.clone()], Box::new(|t, v| t.powf(v[0], -0.5).unwrap())),
        ];
        for (name, inputs, build) in &cases {
            let e = check_op_gradient(inputs, seed, build.as_ref());
            prop_assert!(e <= TOL, "{name}: relative error {e:e}");
        }
    }

    #[test]
    fn activations_derivatives_and_fused_jvp(r in 1usize..4, c in 1usize..4, blocks in 1usize..4, seed in any::<u64>()) {
        let a = random_matrix(&mut rng(seed), r, c, -2.0, 2.0);
        let stacked = random_matrix(&mut rng(seed ^ 1), r * blocks, c, -2.0, 2.0);
        for act in ACTS {
            let e = check_op_gradient(std::slice::from_ref(&a), seed, &move |t, v| t.activation(v[0], act));
            prop_assert!(e <= TOL, "{act:?}: relative error {e:e}");
            let e = check_op_gradient(std::slice::from_ref(&a), seed, &move |t, v| t.activation_derivative(v[0], act));
            prop_assert!(e <= TOL, "{act:?}′: relative error {e:e}");
            let e = check_op_gradient(std::slice::from_ref(&stacked), seed, &move |t, v| t.activation_jvp(v[0], act, r));
            prop_assert!(e <= TOL, "{act:?} jvp: relative error {e:e}");
        }
    }

    #[test]
    fn fused_hidden_layer_matches_the_unfused_chain(r in 1usize..4, m in 1usize..4, h in 1usize..20, p in 1usize..4, blocks in 1usize..4, seed in any::<u64>()) {
        let mut g = rng(seed);
        let u = random_matrix(&mut g, r * blocks, m, -2.0, 2.0);
        let a = random_matrix(&mut g, m, h, -2.0, 2.0);
        let b = random_matrix(&mut g, 1, h, -2.0, 2.0);
        let w = random_matrix(&mut g, h, p, -2.0, 2.0);
        let inputs = [u, a, b, w];
        for act in ACTS {
            let e = check_op_gradient(&inputs, seed, &move |t, v| t.hidden_layer_jvp(v[0], v[1], v[2], act, v[3], r));
            prop_assert!(e <= TOL, "{act:?}: relative error {e:e}");
            // Value and every input's gradient equal those of linear → activation_jvp → matmul.
            let run = |fused: bool| {
                let mut t = Tape::new();
                let v: Vec<Var> = inputs.iter().map(|x| t.leaf(x.clone())).collect();
                let out = if fused {
                    t.hidden_layer_jvp(v[0], v[1], v[2], act, v[3], r)
                } else {
                    let z = t.linear(v[0], v[1], v[2], r);
                    let s = t.activation_jvp(z, act, r);
                    t.matmul(s, v[3])
                };
                let sq = t.square(out);
                let loss = t.sum(sq);
                let grads = t.backward(loss);
                let mut all = t.value(out).as_slice().to_vec();
                for x in &v {
                    all.extend_from_slice(grads.get_or_zeros(*x).as_slice());
                }
                all
            };
            for (x, y) in run(true).iter().zip(run(false)) {
                prop_assert!((x - y).abs() <= 1e-12 * (1.0 + y.abs()), "{act:?}: {x} against {y}");
            }
        }
    }

    #[test]
    fn per_row_small_matrix_ops(b in 1usize..4, d in 1usize..8, seed in any::<u64>()) {
        let a = well_conditioned(seed, b, d);
        let x = random_matrix(&mut rng(seed ^ 7), b, d, -2.0, 2.0);
        let ax = [a.clone(), x.clone()];
        let cases: Vec<Case> = vec![
            ("rows_matvec", ax.to_vec(), Box::new(|t, v| t.rows_matvec(v[0], v[1]))),
            ("rows_solve", ax.to_vec(), Box::new(|t, v| t.rows_solve(v[0], v[1]).unwrap())),
            ("rows_transpose", vec![a.clone()], Box::new(|t, v| t.rows_transpose(v[0]))),
            ("rows_inverse", vec![a.clone()], Box::new(|t, v| t.rows_inverse(v[0]).unwrap())),
            ("rows_det", vec![a.clone()], Box::new(|t, v| t.rows_det(v[0]))),
            ("rows_logdet", vec![a.clone()], Box::new(|t, v| t.rows_logdet(v[0]).unwrap())),
        ];
        for (name, inputs, build) in &cases {
            let e = check_op_gradient(inputs, seed, build.as_ref());
            prop_assert!(e <= TOL, "{name} (d = {d}): relative error {e:e}");
        }
    }
}

#[test]
fn lincomb_of_only_zero_coefficients_is_a_zero_constant() {
    let mut t = Tape::new();
    let k = t.leaf(Matrix::filled(2, 3, 4.0));
    let z = t.lincomb(None, &[(0.0, k)]);
    assert_eq!(t.value(z).shape(), (2, 3));
    assert!(t.value(z).max_abs() < 1e-300);
    assert!(!t.needs_grad(z));
}

#[test]
fn small_ops_match_hand_computed_values() {
    let mut t = Tape::new();
    let a = t.constant(Matrix::from_rows(&[&[2.0, 1.0, 1.0, 3.0]]));
    let x = t.constant(Matrix::from_rows(&[&[1.0, -1.0]]));
    let det = t.rows_det(a);
    assert!((t.value(det).as_slice()[0] - 5.0).abs() < 1e-14);
    let y = t.rows_solve(a, x).unwrap();
    // [2 1; 1 3] y = [1, −1]  ⇒  y = [4/5, −3/5].
    let ys = t.value(y).as_slice();
    assert!((ys[0] - 0.8).abs() < 1e-14 && (ys[1] + 0.6).abs() < 1e-14);
    let inv = t.rows_inverse(a).unwrap();
    let expected = [0.6, -0.2, -0.2, 0.4];
    for (u, v) in t.value(inv).as_slice().iter().zip(expected) {
        assert!((u - v).abs() < 1e-14);
    }
}

#[test]
fn singular_matrices_are_typed_errors_and_det_gradient_is_the_cofactor() {
    let mut t = Tape::new();
    let a = t.leaf(Matrix::from_rows(&[&[1.0, 2.0, 2.0, 4.0]]));
    let x = t.constant(Matrix::from_rows(&[&[1.0, 1.0]]));
    assert!(matches!(
        t.rows_solve(a, x),
        Err(TapeError::SingularMatrix { row: 0, .. })
    ));
    assert!(matches!(
        t.rows_inverse(a),
        Err(TapeError::SingularMatrix { .. })
    ));
    assert!(matches!(
        t.rows_logdet(a),
        Err(TapeError::SingularMatrix { .. })
    ));
    let det = t.rows_det(a);
    assert!(t.value(det).as_slice()[0].abs() < 1e-15);
    let loss = t.sum(det);
    let g = t.backward(loss);
    // ∂det/∂A = cof(A) = [[4, −2], [−2, 1]].
    let expected = [4.0, -2.0, -2.0, 1.0];
    for (u, v) in g.get(a).unwrap().as_slice().iter().zip(expected) {
        assert!((u - v).abs() < 1e-12, "{u} vs {v}");
    }
    let neg = t.constant(Matrix::from_rows(&[&[1.0, -1.0]]));
    assert!(matches!(
        t.log(neg),
        Err(TapeError::Domain { index: 1, .. })
    ));
}

#[test]
fn seeded_backward_is_a_vector_jacobian_product_and_skips_unreached_nodes() {
    let mut g = rng(11);
    let mut t = Tape::new();
    let x = t.leaf(random_matrix(&mut g, 3, 2, -1.0, 1.0));
    let w = t.leaf(random_matrix(&mut g, 2, 2, -1.0, 1.0));
    let unrelated = t.leaf(random_matrix(&mut g, 3, 2, -1.0, 1.0));
    let _side = t.square(unrelated);
    let y = t.matmul(x, w);
    let y = t.tanh(y);
    let seed = random_matrix(&mut g, 3, 2, -1.0, 1.0);
    let grads = t.backward_seeded(&[(y, seed.clone())]);
    assert!(
        grads.get(unrelated).is_none(),
        "unreached leaf got a gradient"
    );
    // Same as the scalar loss Σ seed ⊙ y.
    let s = t.constant(seed);
    let p = t.mul(y, s);
    let l = t.sum(p);
    let g2 = t.backward(l);
    for v in [x, w] {
        let (a, b) = (grads.get(v).unwrap(), g2.get(v).unwrap());
        for (u, z) in a.as_slice().iter().zip(b.as_slice()) {
            assert!((u - z).abs() < 1e-15);
        }
    }
    // Intermediate nodes carry their adjoint too.
    assert!(grads.get(y).is_some());
}
