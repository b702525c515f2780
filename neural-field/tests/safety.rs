//! Misuse of the autodiff API is caught: Vars of another tape, malformed matrices, unknown
//! activation names, per-row operations beyond the old d ≤ 7 limit.

use neural_field::{Activation, Matrix, Tape};

#[test]
#[should_panic(expected = "belongs to another tape")]
fn a_var_of_another_tape_is_refused_by_an_op() {
    let mut a = Tape::new();
    let mut b = Tape::new();
    let x = a.leaf(Matrix::from_rows(&[&[1.0, 2.0]]));
    let _y = b.leaf(Matrix::from_rows(&[&[3.0, 4.0]]));
    // Index 0 exists on both tapes: without the tag this would square b's node silently.
    let _ = b.square(x);
}

#[test]
#[should_panic(expected = "belongs to another tape")]
fn a_var_of_another_tape_is_refused_by_gradients() {
    let mut a = Tape::new();
    let mut b = Tape::new();
    let x = a.leaf(Matrix::from_rows(&[&[1.0]]));
    let y = b.leaf(Matrix::from_rows(&[&[2.0]]));
    let sq = b.square(y);
    let loss = b.sum(sq);
    let grads = b.backward(loss);
    let _ = grads.get(x);
}

#[test]
#[should_panic(expected = "belongs to another tape")]
fn a_var_of_another_tape_is_refused_by_value() {
    let mut a = Tape::new();
    let b = Tape::new();
    let x = a.leaf(Matrix::from_rows(&[&[1.0]]));
    let _ = b.value(x);
}

#[test]
fn malformed_matrices_do_not_deserialise() {
    let bad = serde_json::from_str::<Matrix>(r#"{"rows":2,"cols":2,"data":[1]}"#);
    assert!(
        bad.unwrap_err()
            .to_string()
            .contains("2 × 2 with 1 entries")
    );
    let overflow =
        serde_json::from_str::<Matrix>(r#"{"rows":18446744073709551615,"cols":2,"data":[]}"#);
    assert!(overflow.is_err());
    let good: Matrix = serde_json::from_str(r#"{"rows":1,"cols":2,"data":[1.0,2.0]}"#).unwrap();
    assert_eq!(good.shape(), (1, 2));
}

#[test]
fn activation_names_round_trip_and_unknown_ones_are_errors() {
    for act in Activation::ALL {
        assert_eq!(act.name().parse::<Activation>().unwrap(), act);
        assert_eq!(
            act.to_string()
                .to_uppercase()
                .parse::<Activation>()
                .unwrap(),
            act
        );
    }
    let err = "relu".parse::<Activation>().unwrap_err();
    assert!(err.to_string().contains("unknown activation `relu`"));
}

/// d = 8 (beyond the former limit of 7): per-row solve, inverse and log-det agree with each
/// other and the gradient of ln |det| is A⁻ᵀ.
#[test]
fn per_row_ops_work_beyond_dimension_seven() {
    let d = 8;
    let mut a = vec![0.0; d * d];
    for i in 0..d {
        for j in 0..d {
            a[i * d + j] = if i == j {
                3.0
            } else {
                0.1 * ((i * d + j) as f64).sin()
            };
        }
    }
    let mut tape = Tape::new();
    let av = tape.leaf(Matrix::from_vec(1, d * d, a.clone()));
    let b = tape.constant(Matrix::from_vec(1, d, (0..d).map(|i| i as f64).collect()));
    let x = tape.rows_solve(av, b).unwrap();
    let ax = tape.rows_matvec(av, x);
    for (i, v) in tape.value(ax).as_slice().iter().enumerate() {
        assert!((v - i as f64).abs() < 1e-12, "A A⁻¹ b ≠ b at {i}: {v}");
    }
    let inv = tape.rows_inverse(av).unwrap();
    let logdet = tape.rows_logdet(av).unwrap();
    let loss = tape.sum(logdet);
    let g = tape.backward(loss);
    let (ga, inv) = (g.get(av).unwrap().as_slice(), tape.value(inv).as_slice());
    for i in 0..d {
        for j in 0..d {
            assert!((ga[i * d + j] - inv[j * d + i]).abs() < 1e-12);
        }
    }
}
