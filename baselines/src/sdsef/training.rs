//! SDS-EF's training: the data, the loss and its gradient on the tape, and the Adam loop.

use std::ops::ControlFlow;

use lasa_data::TrainingData;
use neural_field::trainer::{
    self, NonFiniteStart, Objective, Progress, StepLoss, Stop, TrainError, TrainReport,
    TrainerConfig, WeightDecay,
};
use neural_field::{Activation, LrSchedule, Matrix, NetParams, Tape, Var};

use super::{SdsEf, SdsEfConfig};
use crate::demo::{Demonstration, training_data};
use crate::error::BaselineError;

impl SdsEf {
    /// Puts ψ on `tape` for the rows of `x` (`R × d`) with d forward tangents seeded with the
    /// unit vectors: returns ψ(x) (`R × d`) and the columns ∂ψ/∂x_j (`R × d` each).
    fn psi_tape(&self, tape: &mut Tape, leaves: &[Var], x: Var) -> (Var, Vec<Var>) {
        let (d, f) = (self.dim, self.config.features);
        let r = tape.value(x).rows();
        let mut parts = vec![x];
        for j in 0..d {
            let mut e = Matrix::zeros(r, d);
            (0..r).for_each(|b| e.set(b, j, 1.0));
            parts.push(tape.constant(e));
        }
        let mut s = tape.stack_rows(&parts);
        for k in 0..self.config.blocks {
            let m = tape.constant(Matrix::from_vec(
                1,
                d,
                (0..d).map(|i| self.mask(k, i)).collect(),
            ));
            let om = tape.constant(Matrix::from_vec(
                1,
                d,
                (0..d).map(|i| 1.0 - self.mask(k, i)).collect(),
            ));
            let u = tape.mul_row(s, m);
            let mut outs = [u, u];
            for (which, out) in outs.iter_mut().enumerate() {
                let net = 2 * k + which;
                let omega_t = tape.constant(Matrix::from_slice(f, d, &self.omega[net]).transpose());
                let phase = tape.constant(Matrix::from_slice(1, f, &self.phase[net]));
                let o = tape.hidden_layer_jvp(u, omega_t, phase, Activation::Sin, leaves[net], r);
                *out = tape.mul_row(o, om);
            }
            let [so, to] = outs;
            let s0 = tape.slice_rows(so, 0, r);
            let e = tape.exp(s0);
            let x0 = tape.slice_rows(s, 0, r);
            let p = tape.mul(x0, e);
            let t0 = tape.slice_rows(to, 0, r);
            let mut next = vec![tape.add(p, t0)];
            for j in 1..=d {
                let xj = tape.slice_rows(s, j * r, r);
                let a = tape.mul(xj, e);
                let sj = tape.slice_rows(so, j * r, r);
                let b = tape.mul(p, sj);
                let tj = tape.slice_rows(to, j * r, r);
                next.push(tape.lincomb(None, &[(1.0, a), (1.0, b), (1.0, tj)]));
            }
            s = tape.stack_rows(&next);
        }
        let y = tape.slice_rows(s, 0, r);
        let cols = (1..=d).map(|j| tape.slice_rows(s, j * r, r)).collect();
        (y, cols)
    }

    /// The parameter leaves: one per coupling net (`features × d`), then the speed net's.
    fn leaves(&self, tape: &mut Tape) -> (Vec<Var>, NetParams) {
        let n = self.config.features * self.dim;
        let coupling = self
            .coupling
            .chunks_exact(n)
            .map(|w| tape.leaf(Matrix::from_slice(self.config.features, self.dim, w)))
            .collect();
        (coupling, self.speed.params_on_tape(tape))
    }

    /// The Huber loss Σ over one chunk of rows and its parameter gradient, accumulated.
    fn chunk_loss(&self, x: &[f64], v: &[f64], grad: &mut [f64]) -> Result<f64, BaselineError> {
        let d = self.dim;
        let b = x.len() / d;
        let mut tape = Tape::new();
        let (leaves, speed) = self.leaves(&mut tape);
        let mut rows = x.to_vec();
        rows.extend_from_slice(&self.goal);
        let xa = tape.constant(Matrix::from_vec(b + 1, d, rows));
        let (y, cols) = self.psi_tape(&mut tape, &leaves, xa);
        let ystar = tape.slice_rows(y, b, 1);
        let neg_ystar = tape.scale(ystar, -1.0);
        let yb = tape.slice_rows(y, 0, b);
        let diff = tape.add_bias(yb, neg_ystar);
        let sq = tape.square(diff);
        let n2 = tape.row_sum(sq);
        let eps = self.config.eps;
        let n2e = tape.affine(n2, 1.0, eps * eps);
        let inv = tape.powf(n2e, -0.5)?;
        let unit = tape.scale_rows(diff, inv);
        let yd = tape.scale(unit, -1.0);
        let mut jparts = Vec::with_capacity(d * d);
        let colb: Vec<Var> = cols.iter().map(|&c| tape.slice_rows(c, 0, b)).collect();
        for i in 0..d {
            for &c in &colb {
                jparts.push(tape.slice_cols(c, i, 1));
            }
        }
        let jac = tape.stack_cols(&jparts);
        let xhat = tape.rows_solve(jac, yd)?;
        let xb = tape.constant(Matrix::from_slice(b, d, x));
        let (h, _) = self.speed.forward_tape(&mut tape, &speed, xb, 0.0, &[]);
        let sp = tape.exp(h);
        let sp = tape.affine(sp, 1.0, eps);
        let xd = tape.scale_rows(xhat, sp);
        let target = tape.constant(Matrix::from_slice(b, d, v));
        let r = tape.sub(xd, target);
        let beta = self.config.huber_beta;
        let mut loss = 0.0;
        let mut seed = Matrix::zeros(b, d);
        for (s, &ri) in seed.as_mut_slice().iter_mut().zip(tape.value(r).as_slice()) {
            loss += huber(ri, beta);
            *s = (ri / beta).clamp(-1.0, 1.0);
        }
        let grads = tape.backward_seeded(&[(r, seed)]);
        let mut off = 0;
        for &l in &leaves {
            let g = grads.get_or_zeros(l);
            grad[off..off + g.len()]
                .iter_mut()
                .zip(g.as_slice())
                .for_each(|(a, b)| *a += b);
            off += g.len();
        }
        speed.accumulate_gradient(&grads, &mut grad[off..]);
        Ok(loss)
    }

    /// The training loss (mean smooth-L1 over all N·d velocity coordinates) and its gradient
    /// with respect to [`SdsEf::params`] (weight decay not included).
    ///
    /// # Errors
    /// [`BaselineError::InvalidArgument`] if the data's dimension differs; a tape failure.
    pub fn loss_and_gradient(&self, data: &TrainingData) -> Result<(f64, Vec<f64>), BaselineError> {
        let d = self.dim;
        if data.dim() != d {
            return Err(BaselineError::InvalidArgument(format!(
                "data of dimension {} for a model of dimension {d}",
                data.dim()
            )));
        }
        let mut grad = vec![0.0; self.num_params()];
        let mut loss = 0.0;
        // Samples at x* exactly: f(x*) = 0 independently of the parameters.
        let (mut xs, mut vs) = (Vec::new(), Vec::new());
        for (x, v) in data
            .positions()
            .chunks_exact(d)
            .zip(data.velocities().chunks_exact(d))
        {
            if x.iter()
                .zip(&self.goal)
                .all(|(a, b)| a.to_bits() == b.to_bits())
            {
                loss += v
                    .iter()
                    .map(|&vi| huber(-vi, self.config.huber_beta))
                    .sum::<f64>();
            } else {
                xs.extend_from_slice(x);
                vs.extend_from_slice(v);
            }
        }
        let rows = self.config.chunk_rows * d;
        for (xc, vc) in xs.chunks(rows).zip(vs.chunks(rows)) {
            loss += self.chunk_loss(xc, vc, &mut grad)?;
        }
        let count = (data.len() * d) as f64;
        grad.iter_mut().for_each(|g| *g /= count);
        Ok((loss / count, grad))
    }

    /// Trains on `data` with Adam (see the module docs); keeps the parameters of the lowest loss.
    ///
    /// The loop is `neural_field::trainer::train` configured with the release's semantics:
    /// full batch, the loss of every epoch as the criterion (patience in epochs), L2 weight
    /// decay in the gradient before clipping, and a non-finite step ends training.
    /// `observer` is called after every epoch; `ControlFlow::Break(())` stops training after
    /// that epoch, with the best parameters so far kept and the report's termination
    /// `Interrupted` ([`TrainReport::interrupted`]).
    ///
    /// The report's history holds the loss before each epoch's step and after the last step
    /// (a run that completes has `epochs + 1` entries), `initial_loss` the first of them,
    /// `best_loss` and `final_loss` the lowest, `best_iteration` the epoch whose parameters
    /// were kept. Its termination is `Iterations` when every epoch ran, `Patience`, `Budget`,
    /// `NonFinite` (a non-finite loss, gradient or update, as the release stops) or
    /// `Interrupted`.
    ///
    /// # Errors
    /// [`BaselineError::InvalidArgument`] for data of the wrong dimension (data is never empty:
    /// [`TrainingData`] refuses that on construction);
    /// [`BaselineError::Numerical`] if the initial loss is not finite. Later non-finite losses
    /// stop training (reported as
    /// [`TerminationReason::NonFinite`](crate::TerminationReason::NonFinite)).
    pub fn train(
        &mut self,
        data: &TrainingData,
        observer: impl FnMut(&Progress) -> ControlFlow<()>,
    ) -> Result<TrainReport, BaselineError> {
        let c = self.config;
        let config = TrainerConfig {
            iterations: c.epochs,
            learning_rate: c.lr,
            schedule: LrSchedule::Constant,
            grad_clip: Some(c.grad_clip),
            weight_decay: WeightDecay::L2(c.weight_decay),
            selection: StepLoss,
            patience: Some(c.patience),
            non_finite: Stop,
            budget_seconds: c.budget_seconds,
            average: None,
        };
        let mut problem = SdsEfObjective { model: self, data };
        let report = trainer::train(&mut problem, &config, observer).map_err(|e| match e {
            TrainError::Objective(e) => e,
            TrainError::InvalidConfig(m) => BaselineError::InvalidConfig(m),
            TrainError::NonFinite(NonFiniteStart) => {
                BaselineError::Numerical("initial loss or gradient is not finite".into())
            }
        })?;
        Ok(report.into())
    }
}

/// SDS-EF and its training data as a `neural_field::trainer::Objective`.
struct SdsEfObjective<'a> {
    model: &'a mut SdsEf,
    data: &'a TrainingData,
}

impl Objective for SdsEfObjective<'_> {
    type Error = BaselineError;

    fn params(&self) -> Vec<f64> {
        self.model.params()
    }

    fn update(&mut self, params: &[f64]) -> Result<(), BaselineError> {
        self.model.set_params(params)
    }

    fn loss_and_gradient(&mut self, step: usize) -> Result<Option<(f64, Vec<f64>)>, BaselineError> {
        match self.model.loss_and_gradient(self.data) {
            Ok(v) if v.0.is_finite() && v.1.iter().all(|g| g.is_finite()) => Ok(Some(v)),
            Ok(_) => Ok(None),
            // A failed factorisation after the start is the release's non-finite loss.
            Err(BaselineError::Tape(_) | BaselineError::Numerical(_)) if step > 0 => Ok(None),
            Err(e) => Err(e),
        }
    }
}

/// Smooth L1: ½ r²/β for |r| < β, |r| − ½β otherwise.
fn huber(r: f64, beta: f64) -> f64 {
    if r.abs() < beta {
        0.5 * r * r / beta
    } else {
        r.abs() - 0.5 * beta
    }
}

/// Builds a model with target `goal` and trains it on the demonstrations; `observer` as in
/// [`SdsEf::train`] (a stopped fit reports [`TrainReport::interrupted`]).
///
/// # Errors
/// As [`SdsEf::new`], [`training_data`] and [`SdsEf::train`].
pub fn fit_sdsef(
    demos: &[Demonstration<'_>],
    dim: usize,
    goal: &[f64],
    config: &SdsEfConfig,
    observer: impl FnMut(&Progress) -> ControlFlow<()>,
) -> Result<(SdsEf, TrainReport), BaselineError> {
    let data = training_data(demos, dim)?;
    let mut model = SdsEf::new(dim, goal, config)?;
    let report = model.train(&data, observer)?;
    Ok((model, report))
}
