//! The training objective: the velocity loss (1/M) Σₖ ‖f(xₖ) − ẋₖ‖² and its exact gradient
//! through both solves, sharded over threads, plus the optional trajectory term.

use lasa_data::TrainingData;
use neural_field::{Matrix, Real, Workspace};
use ode_solvers::Tableau;
use rayon::prelude::*;

use crate::DsError;
use crate::ds::{DiffeoDs, JacobianMode};
use crate::flow::check_batch;
use crate::speed::{speed_gradient, speeds_into};
use crate::tape_flow::{TangentPass, fixed_scheme};
use crate::trajectory::trajectory_loss_and_gradient_in;

use super::config::{Precision, TrainConfig};

/// The training loss (1/M) Σₖ ‖f(xₖ) − ẋₖ‖² evaluated on the f64 path with `mode`.
///
/// # Errors
/// As [`DiffeoDs::velocities`]; a dimension that differs from the model's.
pub fn loss(ds: &DiffeoDs, data: &TrainingData, mode: JacobianMode) -> Result<f64, DsError> {
    check_dim(ds, data)?;
    let f = ds.velocities(data.positions(), mode)?;
    let sq: f64 = f
        .iter()
        .zip(data.velocities())
        .map(|(a, b)| (a - b) * (a - b))
        .sum();
    Ok(sq / data.len() as f64)
}

pub(super) fn check_dim(ds: &DiffeoDs, data: &TrainingData) -> Result<(), DsError> {
    if data.dim() != ds.dim() {
        return Err(DsError::DimensionMismatch {
            what: "training data dimension",
            expected: ds.dim(),
            got: data.dim(),
        });
    }
    Ok(())
}

/// Bytes of step tapes one gradient evaluation may keep alive for its reverse sweep, shared by
/// its shards (each segment of a shard gets its share); beyond this, steps are recomputed one
/// at a time, so memory stays bounded whatever the batch and step count.
const TAPE_BUDGET_BYTES: usize = 512 << 20;

/// The loss (1/M) Σₖ ‖f(xₖ) − ẋₖ‖² with f from the `Tangent` construction, and its exact
/// gradient with respect to [`DiffeoDs::params`] (the field's parameters, then the learned
/// speed's; single-threaded).
///
/// Positions and velocities are M × d row-major. y* = φ_1⁻¹(x*) is recomputed on the tape
/// (it depends on the parameters), so the loss does not need a refreshed latent target.
///
/// # Errors
/// [`DsError::InvalidConfig`] for adaptive integration or an empty batch; dimension
/// mismatches; a non-finite loss or gradient ([`DsError::NonFinite`]).
pub fn loss_and_gradient(
    ds: &DiffeoDs,
    positions: &[f64],
    velocities: &[f64],
) -> Result<(f64, Vec<f64>), DsError> {
    loss_and_gradient_sharded(ds, positions, velocities, 1)
}

/// [`loss_and_gradient`] with the batch split into `shards` contiguous pieces computed on as
/// many threads. The loss is a sum over points, and each shard carries its own copy of the
/// y* solve, so the shard gradients add up to the full one exactly (up to the order of the
/// floating-point sums, which depends only on `shards`: results are reproducible bit for bit
/// for a given shard count).
///
/// # Errors
/// As [`loss_and_gradient`].
pub fn loss_and_gradient_sharded(
    ds: &DiffeoDs,
    positions: &[f64],
    velocities: &[f64],
    shards: usize,
) -> Result<(f64, Vec<f64>), DsError> {
    loss_and_gradient_sharded_in::<f64>(ds, positions, velocities, shards)
}

/// [`loss_and_gradient_sharded`] with the solves on a tape of scalar `T` (the parameters
/// rounded to `T`; the loss, its adjoints and the returned gradient in f64). `f64` is
/// [`loss_and_gradient_sharded`] itself, bit for bit.
///
/// # Errors
/// As [`loss_and_gradient`]; [`DsError::Unsupported`] for a learned speed in `f32` (its
/// network is not on the f32 tape).
pub fn loss_and_gradient_sharded_in<T: Real>(
    ds: &DiffeoDs,
    positions: &[f64],
    velocities: &[f64],
    shards: usize,
) -> Result<(f64, Vec<f64>), DsError> {
    Precision::of::<T>().check_system(ds)?;
    let d = ds.dim();
    check_batch(positions, d)?;
    if velocities.len() != positions.len() {
        return Err(DsError::DimensionMismatch {
            what: "velocities (as many as positions)",
            expected: positions.len(),
            got: velocities.len(),
        });
    }
    let m = positions.len() / d;
    if m == 0 {
        return Err(DsError::InvalidConfig("empty batch".into()));
    }
    let (tableau, steps) = fixed_scheme(ds.flow())?;
    let shards = shards.clamp(1, m);
    let bounds: Vec<(usize, usize)> = (0..shards)
        .map(|i| (i * m / shards, (i + 1) * m / shards))
        .collect();
    let run = |&(a, b): &(usize, usize)| {
        shard_loss_and_gradient::<T>(
            ds,
            &tableau,
            steps,
            &positions[a * d..b * d],
            &velocities[a * d..b * d],
            m,
            TAPE_BUDGET_BYTES / shards,
        )
    };
    // Shards run on rayon's persistent workers, not on threads spawned per call: the tape's
    // buffer pool is per thread, and a fresh thread starts with an empty one (profiled: with
    // spawned threads two shards were slower than one, the time going to page faults and
    // zeroing fresh buffers).
    let parts: Vec<Result<(f64, Vec<f64>), DsError>> = if shards == 1 {
        bounds.iter().map(run).collect()
    } else {
        bounds.par_iter().map(run).collect()
    };
    let mut value = 0.0;
    let mut grad = vec![0.0; ds.num_params()];
    for part in parts {
        let (v, g) = part?;
        value += v;
        for (acc, gi) in grad.iter_mut().zip(g) {
            *acc += gi;
        }
    }
    if !value.is_finite() {
        return Err(DsError::NonFinite {
            what: "training loss",
        });
    }
    if !grad.iter().all(|g| g.is_finite()) {
        return Err(DsError::NonFinite {
            what: "training gradient",
        });
    }
    Ok((value, grad))
}

/// One shard's share of the loss, (1/M) Σ_{k ∈ shard} ‖f(xₖ) − ẋₖ‖², and of its gradient:
/// the solves on a tape of `T`, the O(M d) glue between them (tangent start, loss, adjoints)
/// in f64.
fn shard_loss_and_gradient<T: Real>(
    ds: &DiffeoDs,
    tableau: &Tableau,
    steps: usize,
    positions: &[f64],
    velocities: &[f64],
    m_total: usize,
    tape_budget: usize,
) -> Result<(f64, Vec<f64>), DsError> {
    let d = ds.dim();
    let m = positions.len() / d;
    let net = ds.flow().field();
    let k = ds.latent().gain();

    // 1.–3. [Y; y*] = φ_1⁻¹([X; x*]), w₀ = f0(y), and the forward solve of [z, w]:
    // w₁ = J_1(y) f0(y) = f(x).
    let TangentPass {
        back,
        back_points,
        fwd,
        fwd_points,
        w1,
    } = TangentPass::<T>::run(ds, tableau, steps, positions, tape_budget);

    // f = s(x) w₁ (s ≡ 1 without a learned speed). The shard's loss, the adjoint of w₁,
    // 2 s (f − ẋ) / M, and that of each speed, 2 (f − ẋ)·w₁ / M.
    let mut speeds = Vec::new();
    match ds.speed_network() {
        Some(sigma) => speeds_into(sigma, positions, &mut speeds, &mut Workspace::new(sigma)),
        None => speeds.resize(m, 1.0),
    }
    let mut value = 0.0;
    let mut adj_f = Matrix::zeros(m, d);
    let mut adj_speed = vec![0.0; m];
    let m_total = m_total as f64;
    for b in 0..m {
        let (s, w, a) = (speeds[b], w1.row(b), adj_f.row_mut(b));
        for j in 0..d {
            // With s = 1 these are exactly the operations of the loss without a speed.
            let r = s * w[j] - velocities[b * d + j];
            value += r * r;
            a[j] = 2.0 * s * r / m_total;
            adj_speed[b] += 2.0 * r * w[j] / m_total;
        }
    }
    value /= m_total;
    if !value.is_finite() {
        return Err(DsError::NonFinite {
            what: "training loss",
        });
    }

    let mut grad = vec![0.0; net.num_params()];
    // 4. Back through the forward solve.
    let adj_start = fwd.backprop(
        &fwd_points,
        vec![Matrix::zeros(m, d), adj_f.cast::<T>()],
        &mut grad,
    );
    let (adj_z0, adj_w0): (Matrix, Matrix) = (adj_start[0].cast(), adj_start[1].cast());

    // 5. Through w₀ = −(y − y*) Kᵀ: ∂/∂y = −a_w K, ∂/∂y* = Σ_rows a_w K.
    let mut adj_latent = Matrix::zeros(m + 1, d);
    for b in 0..m {
        for j in 0..d {
            let awk: f64 = (0..d).map(|i| adj_w0.get(b, i) * k[i * d + j]).sum();
            adj_latent.set(b, j, adj_z0.get(b, j) - awk);
            adj_latent.set(m, j, adj_latent.get(m, j) + awk);
        }
    }

    // 6. Back through the backward solve (shard and target together).
    back.backprop(&back_points, vec![adj_latent.cast::<T>()], &mut grad);
    // 7. The speed network's parameters come after the field's.
    if let Some(sigma) = ds.speed_network() {
        let xs = Matrix::from_slice(m, d, positions);
        grad.extend(speed_gradient(sigma, &xs, &adj_speed));
    }
    Ok((value, grad))
}

/// One step's objective: the velocity loss on (`xs`, `vs`), plus the weighted trajectory term
/// at `trajectory_rows` when configured (computed beside the velocity shards on rayon's
/// threads when `config.threads > 1`; the sum is in a fixed order, so the result does not
/// depend on scheduling). Both terms run on the tape of `config.precision`.
pub(super) fn objective(
    ds: &DiffeoDs,
    data: &TrainingData,
    xs: &[f64],
    vs: &[f64],
    trajectory_rows: Option<&[usize]>,
    config: &TrainConfig,
) -> Result<(f64, Vec<f64>), DsError> {
    match config.precision {
        Precision::F64 => objective_in::<f64>(ds, data, xs, vs, trajectory_rows, config),
        Precision::F32 => objective_in::<f32>(ds, data, xs, vs, trajectory_rows, config),
    }
}

/// [`objective`] on a tape of `T`.
fn objective_in<T: Real>(
    ds: &DiffeoDs,
    data: &TrainingData,
    xs: &[f64],
    vs: &[f64],
    trajectory_rows: Option<&[usize]>,
    config: &TrainConfig,
) -> Result<(f64, Vec<f64>), DsError> {
    let velocity = || loss_and_gradient_sharded_in::<T>(ds, xs, vs, config.threads);
    let (Some(rows), Some(term)) = (trajectory_rows, config.trajectory) else {
        return velocity();
    };
    let trajectory = || {
        trajectory_loss_and_gradient_in::<T>(
            ds,
            data,
            rows,
            term.window,
            term.path_weight,
            TAPE_BUDGET_BYTES / 4,
        )
    };
    // One thread means one, as for the shards above: with `threads == 1` the two terms run
    // one after the other on the calling thread.
    let (vel, traj) = if config.threads == 1 {
        (velocity(), trajectory())
    } else {
        rayon::join(velocity, trajectory)
    };
    let ((value, mut grad), (t_value, t_grad)) = (vel?, traj?);
    grad.iter_mut()
        .zip(&t_grad)
        .for_each(|(g, t)| *g += term.weight * t);
    Ok((value + term.weight * t_value, grad))
}
