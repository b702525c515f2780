//! The flow on the autodiff tape, for training and for the `Autograd` Jacobian mode.
//!
//! A batch state [z, w₁, …, w_k] (each B × d) lives on a shared tape as [`TapeState`], which
//! implements [`ode_solvers::State`] with one `lincomb` node per Runge–Kutta combination, so the
//! very same `ode_solvers::rk_step` drives the f64 and the tape solves.
//!
//! Training memory stays bounded as the step count grows: [`Segment::run`] records the states at
//! step boundaries (checkpoints) and keeps the step tapes only while they fit a memory budget;
//! past it, [`Segment::backprop`] re-runs one step at a time on a fresh tape, seeds its output
//! with the incoming adjoint and hands back the adjoint of its input while accumulating the
//! parameter gradient (discretise-then-differentiate).

use std::cell::RefCell;
use std::rc::Rc;

use neural_field::{Matrix, NetParams, Network, Real, Tape, Var};
use ode_solvers::{State, Tableau, rk_step};

use crate::ds::DiffeoDs;
use crate::integration::Direction;
use crate::{DsError, Flow, Integration};

/// A batch state on a shared tape of scalar `T`: `parts = [z, w₁, …, w_k]`, each B × d.
#[derive(Clone)]
pub(crate) struct TapeState<T: Real = f64> {
    pub(crate) tape: Rc<RefCell<Tape<T>>>,
    pub(crate) parts: Vec<Var>,
}

impl<T: Real> State for TapeState<T> {
    /// One `lincomb` node per part, `partᵢ + Σ c·xᵢ`, which becomes the part (no node for an
    /// empty term list); the solver's f64 coefficients are rounded to `T`.
    fn add_scaled_assign(&mut self, terms: &[(f64, &Self)]) {
        if terms.is_empty() {
            return;
        }
        let mut tape = self.tape.borrow_mut();
        let mut ti: Vec<(T, Var)> = Vec::with_capacity(terms.len());
        for (i, part) in self.parts.iter_mut().enumerate() {
            ti.clear();
            ti.extend(terms.iter().map(|(c, s)| (T::from_f64(*c), s.parts[i])));
            *part = tape.lincomb(Some(*part), &ti);
        }
    }

    /// Reassigns the parts to `other`'s nodes (and its tape); records nothing.
    fn copy_from(&mut self, other: &Self) {
        if !Rc::ptr_eq(&self.tape, &other.tape) {
            self.tape = Rc::clone(&other.tape);
        }
        self.parts.clone_from(&other.parts);
    }

    fn is_finite(&self) -> bool {
        let tape = self.tape.borrow();
        self.parts.iter().all(|&v| tape.value(v).is_finite())
    }
}

/// The right-hand side on the tape: (z, w) ↦ (v(t, z), Dv(t, z)·wᵢ), with
/// v(t, z) = N(z, t) − N(pin, t) for a pinned flow (the pin rounded to `T`).
pub(crate) fn tape_rhs<'a, T: Real>(
    net: &'a Network,
    pin: Option<&'a [f64]>,
    params: &'a NetParams,
) -> impl FnMut(f64, &TapeState<T>) -> TapeState<T> + 'a {
    move |t, s| {
        let (v, dv) = {
            let mut tape = s.tape.borrow_mut();
            let (mut v, dv) = net.forward_tape(&mut tape, params, s.parts[0], t, &s.parts[1..]);
            if let Some(p) = pin {
                let rows = tape.value(v).rows();
                let p = tape.constant(Matrix::from_f64_slice(1, p.len(), p));
                let (np, _) = net.forward_tape(&mut tape, params, p, t, &[]);
                let neg = tape.scale(np, -T::ONE);
                v = tape.add_bias_rows(v, neg, 0..rows);
            }
            (v, dv)
        };
        let mut parts = Vec::with_capacity(1 + dv.len());
        parts.push(v);
        parts.extend(dv);
        TapeState {
            tape: Rc::clone(&s.tape),
            parts,
        }
    }
}

/// A fixed-step solve over [0, 1] in one direction.
pub(crate) struct Segment<'a> {
    pub(crate) net: &'a Network,
    pub(crate) pin: Option<&'a [f64]>,
    pub(crate) tableau: &'a Tableau,
    pub(crate) steps: usize,
    pub(crate) dir: Direction,
}

/// The tableau and step count of `flow`'s fixed-step scheme, the only one the tape runs through.
///
/// # Errors
/// [`DsError::InvalidConfig`] for adaptive integration.
pub(crate) fn fixed_scheme(flow: &Flow) -> Result<(Tableau, usize), DsError> {
    let Integration::Fixed { method, steps } = flow.integration() else {
        return Err(DsError::InvalidConfig(
            "training needs fixed-step integration".into(),
        ));
    };
    Ok((method.tableau(), steps))
}

impl<'a> Segment<'a> {
    /// The solve of `flow` in direction `dir` with the scheme of [`fixed_scheme`].
    pub(crate) fn of(flow: &'a Flow, tableau: &'a Tableau, steps: usize, dir: Direction) -> Self {
        Self {
            net: flow.field(),
            pin: flow.pin(),
            tableau,
            steps,
            dir,
        }
    }
}

/// One recorded step: its tape, input leaves, output state and parameter handles.
struct StepTape<T: Real> {
    tape: Rc<RefCell<Tape<T>>>,
    inputs: Vec<Var>,
    out: TapeState<T>,
    params: NetParams,
}

/// The states at every step boundary of a segment, and the step tapes when they fit the
/// memory budget (otherwise each step is recomputed during the reverse sweep).
pub(crate) struct Checkpoints<T: Real> {
    states: Vec<Vec<Matrix<T>>>,
    tapes: Vec<StepTape<T>>,
}

impl<T: Real> Checkpoints<T> {
    /// The state after the last step.
    pub(crate) fn last(&self) -> &[Matrix<T>] {
        self.states
            .last()
            .expect("a segment records at least its start")
    }
}

impl Segment<'_> {
    /// One step from `start` values on a fresh tape, with the inputs as gradient leaves.
    fn step_on_tape<T: Real>(&self, start: &[Matrix<T>], t: f64, h: f64) -> StepTape<T> {
        let tape = Rc::new(RefCell::new(Tape::<T>::default()));
        let (inputs, params) = {
            let mut tp = tape.borrow_mut();
            let inputs: Vec<Var> = start.iter().map(|m| tp.leaf(m.clone())).collect();
            (inputs, self.net.params_on_tape(&mut tp))
        };
        let state = TapeState {
            tape: Rc::clone(&tape),
            parts: inputs.clone(),
        };
        let out = rk_step(
            self.tableau,
            &mut tape_rhs(self.net, self.pin, &params),
            t,
            &state,
            h,
        );
        StepTape {
            tape,
            inputs,
            out,
            params,
        }
    }

    /// Runs the solve from `start`, recording the states at every step boundary. The step
    /// tapes are kept for the reverse sweep while all of them fit in `budget_bytes`;
    /// otherwise they are dropped and [`Segment::backprop`] recomputes one step at a time.
    pub(crate) fn run<T: Real>(
        &self,
        start: Vec<Matrix<T>>,
        budget_bytes: usize,
    ) -> Checkpoints<T> {
        let mut states = Vec::with_capacity(self.steps + 1);
        let mut tapes = Vec::new();
        states.push(start);
        let mut keep = true;
        for (t, h) in self.dir.grid(self.steps).steps() {
            let step = self.step_on_tape(states.last().expect("at least the start"), t, h);
            let next = {
                let tape = step.tape.borrow();
                if tapes.is_empty() {
                    keep = tape.memory_bytes().saturating_mul(self.steps) <= budget_bytes;
                }
                step.out
                    .parts
                    .iter()
                    .map(|&v| tape.value(v).clone())
                    .collect()
            };
            states.push(next);
            if keep {
                tapes.push(step);
            }
        }
        Checkpoints { states, tapes }
    }

    /// Reverse sweep through the steps: given the checkpoints of [`Segment::run`] and the
    /// adjoint of the final state, returns the adjoint of the start state and adds the
    /// parameter gradient into `grad`.
    /// The gradient comes off the tape in `T` and is accumulated in f64.
    pub(crate) fn backprop<T: Real>(
        &self,
        checkpoints: &Checkpoints<T>,
        mut adjoint: Vec<Matrix<T>>,
        grad: &mut [f64],
    ) -> Vec<Matrix<T>> {
        let steps: Vec<(f64, f64)> = self.dir.grid(self.steps).steps().collect();
        for (n, &(t, h)) in steps.iter().enumerate().rev() {
            let recomputed;
            let step = match checkpoints.tapes.get(n) {
                Some(kept) => kept,
                None => {
                    recomputed = self.step_on_tape(&checkpoints.states[n], t, h);
                    &recomputed
                }
            };
            let tape = step.tape.borrow();
            let seeds: Vec<(Var, Matrix<T>)> =
                step.out.parts.iter().copied().zip(adjoint).collect();
            let g = tape.backward_seeded(&seeds);
            step.params.accumulate_gradient(&g, grad);
            adjoint = step.inputs.iter().map(|&v| g.get_or_zeros(v)).collect();
        }
        adjoint
    }
}

/// The two solves of f(x) = J_1(y) f0(y) on a tape of `T` for the rows of `positions`, with
/// x* as an extra last row: [Y; y*] = φ_1⁻¹([X; x*]) backward, w₀ = f0(y) = −K (y − y*) in
/// f64, then forward [z, w] from (y, w₀), whose w₁ = J_1(y) f0(y) is f(x) without a speed.
/// The checkpoints are kept for the loss's reverse sweep (tapes within `tape_budget`).
pub(crate) struct TangentPass<'a, T: Real> {
    pub(crate) back: Segment<'a>,
    pub(crate) back_points: Checkpoints<T>,
    pub(crate) fwd: Segment<'a>,
    pub(crate) fwd_points: Checkpoints<T>,
    /// w₁ = J_1(y) f0(y), one row per position.
    pub(crate) w1: Matrix,
}

impl<'a, T: Real> TangentPass<'a, T> {
    /// Runs both solves of `ds` (fixed-step `tableau` × `steps`) for `positions` (m × d).
    pub(crate) fn run(
        ds: &'a DiffeoDs,
        tableau: &'a Tableau,
        steps: usize,
        positions: &[f64],
        tape_budget: usize,
    ) -> Self {
        let d = ds.dim();
        let m = positions.len() / d;
        let mut stacked = positions.to_vec();
        stacked.extend_from_slice(ds.target());
        let back = Segment::of(ds.flow(), tableau, steps, Direction::Backward);
        let back_points = back.run(
            vec![Matrix::<T>::from_f64_slice(m + 1, d, &stacked)],
            tape_budget,
        );
        let latent: Matrix = back_points.last()[0].cast();
        let y_star = latent.row(m).to_vec();
        let ys = Matrix::from_slice(m, d, &latent.as_slice()[..m * d]);
        let mut w0 = Matrix::zeros(m, d);
        for b in 0..m {
            ds.latent().velocity_into(ys.row(b), &y_star, w0.row_mut(b));
        }
        let fwd = Segment::of(ds.flow(), tableau, steps, Direction::Forward);
        let fwd_points = fwd.run(vec![ys.cast::<T>(), w0.cast::<T>()], tape_budget);
        let w1 = fwd_points.last()[1].cast();
        Self {
            back,
            back_points,
            fwd,
            fwd_points,
            w1,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(tape: &Rc<RefCell<Tape>>, parts: &[&[f64]]) -> TapeState {
        let mut tp = tape.borrow_mut();
        let parts = parts
            .iter()
            .map(|p| tp.leaf(Matrix::from_slice(1, p.len(), p)))
            .collect();
        TapeState {
            tape: Rc::clone(tape),
            parts,
        }
    }

    fn values(s: &TapeState) -> Vec<Vec<f64>> {
        let tape = s.tape.borrow();
        s.parts
            .iter()
            .map(|&v| tape.value(v).as_slice().to_vec())
            .collect()
    }

    #[test]
    fn in_place_ops_build_one_node_per_part_and_match_f64() {
        let tape = Rc::new(RefCell::new(Tape::new()));
        let y = state(&tape, &[&[1.0, 2.0], &[0.5, -0.25]]);
        let k1 = state(&tape, &[&[0.3, -0.7], &[1.5, 2.5]]);
        let k2 = state(&tape, &[&[-1.1, 0.9], &[0.125, 4.0]]);
        let nodes = tape.borrow().len();

        // copy_from records nothing and takes over the parts.
        let mut out = k2.clone();
        out.copy_from(&y);
        assert_eq!(tape.borrow().len(), nodes);
        assert_eq!(out.parts, y.parts);

        let (c1, c2) = (0.1 * 0.75, -2.0 / 3.0);
        out.add_scaled_assign(&[(c1, &k1), (c2, &k2)]);
        assert_eq!(tape.borrow().len(), nodes + 2, "one lincomb per part");
        let (vy, v1, v2) = (values(&y), values(&k1), values(&k2));
        let expected: Vec<Vec<f64>> = (0..2)
            .map(|p| {
                (0..2)
                    .map(|i| vy[p][i] + c1 * v1[p][i] + c2 * v2[p][i])
                    .collect()
            })
            .collect();
        let bits =
            |v: &[Vec<f64>]| -> Vec<u64> { v.iter().flatten().map(|x| x.to_bits()).collect() };
        assert_eq!(bits(&values(&out)), bits(&expected));
        // add_scaled is the same node structure on a fresh value.
        let fresh = y.add_scaled(&[(c1, &k1), (c2, &k2)]);
        assert_eq!(bits(&values(&fresh)), bits(&expected));
        // The inputs are unchanged; an empty term list records nothing.
        assert_eq!(bits(&values(&y)), bits(&vy));
        let n = tape.borrow().len();
        out.add_scaled_assign(&[]);
        assert_eq!(tape.borrow().len(), n);
        assert!(out.is_finite());
    }
}
