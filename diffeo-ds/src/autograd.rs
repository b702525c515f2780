//! The `Autograd` Jacobian mode: reverse-mode autodiff through the backward solve.
//!
//! The paper's baseline for its variational-equation speed-up: record ψ_1(x) = φ_1⁻¹(x) on the
//! tape with x as a leaf, then one reverse sweep per output component gives the rows of
//! ∂ψ_1/∂x. With the same discrete steps this is the exact Jacobian of the numerical inverse
//! map, so it agrees with `BackwardJacobian` to rounding and with `Variational` to solver
//! accuracy.

use std::cell::RefCell;
use std::rc::Rc;

use neural_field::{Matrix, Tape};
use ode_solvers::rk_step;

use crate::flow::Flow;
use crate::integration::Direction;
use crate::tape_flow::{TapeState, tape_rhs};
use crate::{DsError, Integration};

/// ψ_1(x) and ∂ψ_1/∂x (d × d row-major) by reverse mode through the fixed-step backward solve.
///
/// # Errors
/// [`DsError::InvalidConfig`] for adaptive integration (reverse mode runs through fixed
/// steps); [`DsError::NonFinite`] if the solve blows up.
pub fn inverse_flow_with_jacobian(flow: &Flow, x: &[f64]) -> Result<(Vec<f64>, Vec<f64>), DsError> {
    let d = flow.dim();
    flow.check_point(x, "query point")?;
    let Integration::Fixed { method, steps } = flow.integration() else {
        return Err(DsError::InvalidConfig(
            "the autograd Jacobian mode needs fixed-step integration".into(),
        ));
    };
    let tableau = method.tableau();
    let tape = Rc::new(RefCell::new(Tape::new()));
    let (x_leaf, params) = {
        let mut tp = tape.borrow_mut();
        let x_leaf = tp.leaf(Matrix::from_slice(1, d, x));
        (x_leaf, flow.field().params_on_tape(&mut tp))
    };
    let mut state = TapeState {
        tape: Rc::clone(&tape),
        parts: vec![x_leaf],
    };
    let mut rhs = tape_rhs(flow.field(), flow.pin(), &params);
    for (t, h) in Direction::Backward.grid(steps).steps() {
        state = rk_step(&tableau, &mut rhs, t, &state, h);
    }
    let tape = tape.borrow();
    let y_var = state.parts[0];
    let y = tape.value(y_var).as_slice().to_vec();
    if !y.iter().all(|v| v.is_finite()) {
        return Err(DsError::NonFinite { what: "flow state" });
    }
    let mut jac = vec![0.0; d * d];
    for i in 0..d {
        let mut seed = Matrix::zeros(1, d);
        seed.set(0, i, 1.0);
        let grads = tape.backward_seeded(&[(y_var, seed)]);
        jac[i * d..(i + 1) * d].copy_from_slice(grads.get_or_zeros(x_leaf).as_slice());
    }
    Ok((y, jac))
}
