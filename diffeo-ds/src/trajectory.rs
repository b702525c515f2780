//! A trajectory term for training: the learned system's own solution from each demonstration's
//! start, compared with the demonstration at sampled times.
//!
//! The velocity loss (paper eq. 4) never sees a rollout, while the LASA score is an
//! index-aligned rollout error. Here the rollout is available in closed form: with ẏ =
//! −K (y − y*) and K diagonal, the latent solution from y₀ = φ_1⁻¹(x₀) is
//! y(τ) = y* + exp(−K τ)(y₀ − y*), and the task-space solution of ẋ = f(x) is
//! x(τ) = φ_1(y(τ)), exactly for the exact flow and to solver accuracy for the numerical one.
//! So the term is
//!
//! L_traj = (1/P) Σ_{(n, k)} ‖φ_1(y* + exp(−K k Δtₙ)(φ_1⁻¹(xₙ,₀) − y*)) − xₙ,ₖ‖²
//!
//! over P sampled (demonstration n, sample k) pairs. With a matching window W > 0, each
//! predicted point is compared instead with the nearest of the samples xₙ,ₖ₋W … xₙ,ₖ₊W: a
//! timing offset of up to W samples costs nothing, and what is scored is the distance from
//! the demonstrated path (what the swept-area score measures) rather than the timing. A path
//! part (`path_weight`) adds, for the same predicted points, the squared distance to the
//! nearest sample anywhere along the demonstration. One backward solve of the starts (and x*)
//! and one forward solve of the P latent points, both on the tape, so its gradient is exact
//! for the discrete model like the velocity loss's. The architecture, and with it the
//! stability guarantee, is unchanged: this only changes what the parameters are fitted to.

use lasa_data::{DemoSpan, TrainingData};
use neural_field::{Matrix, Real};
use serde::{Deserialize, Serialize};

use crate::DsError;
use crate::ds::DiffeoDs;
use crate::integration::Direction;
use crate::tape_flow::{Segment, fixed_scheme};
use crate::train::Precision;

/// The trajectory term of [`crate::TrainConfig`]: `weight` × L_traj is added to the velocity
/// loss, with `points_per_demo` times drawn per demonstration and step (stratified, like the
/// velocity pairs), each matched within `window` samples.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrajectoryLoss {
    /// Weight of L_traj relative to the velocity loss.
    pub weight: f64,
    /// Sampled times per demonstration and step.
    pub points_per_demo: usize,
    /// Matching window in samples: each predicted point is compared with the nearest
    /// demonstration sample within this many of its own time (0: the sample at that time).
    #[serde(default)]
    pub window: usize,
    /// Weight of a path part added to L_traj (so scaled by `weight` too): the squared
    /// distance from each predicted point to the nearest sample anywhere along its
    /// demonstration (0: none).
    #[serde(default)]
    pub path_weight: f64,
}

/// The row of the demonstration `span` nearest to `point` among the rows within `window` of
/// `row` (the first of equals, so `row` itself when `window` is 0), with its squared distance.
fn matched_row(
    data: &TrainingData,
    span: &DemoSpan,
    row: usize,
    window: usize,
    point: &[f64],
) -> (usize, f64) {
    let d = data.dim();
    let lo = row.saturating_sub(window).max(span.start);
    let hi = row.saturating_add(window).min(span.start + span.len - 1);
    let sq = |r: usize| -> f64 {
        let x = &data.positions()[r * d..(r + 1) * d];
        point.iter().zip(x).map(|(a, b)| (a - b) * (a - b)).sum()
    };
    let mut best = (lo, sq(lo));
    for r in lo + 1..=hi {
        let e = sq(r);
        if e < best.1 {
            best = (r, e);
        }
    }
    best
}

/// The parts of L_traj as (weight, matching window): the part matched within `window` of
/// each point's time, then the path part (matched anywhere) when `path_weight` > 0.
fn parts(window: usize, path_weight: f64) -> impl Iterator<Item = (f64, usize)> {
    let path = (path_weight > 0.0).then_some((path_weight, usize::MAX));
    std::iter::once((1.0, window)).chain(path)
}

/// For each row of `data`, its demonstration's first row and the time since that row.
fn row_times(data: &TrainingData, rows: &[usize]) -> Result<Vec<(usize, usize, f64)>, DsError> {
    rows.iter()
        .map(|&r| {
            let (n, span) = data
                .demos()
                .iter()
                .enumerate()
                .find(|(_, s)| (s.start..s.start + s.len).contains(&r))
                .ok_or_else(|| {
                    DsError::InvalidConfig(format!("row {r} lies outside the training data"))
                })?;
            let dt = span.dt.ok_or_else(|| {
                DsError::InvalidConfig(
                    "the trajectory loss needs demonstrations with a sampling interval".into(),
                )
            })?;
            Ok((n, r, (r - span.start) as f64 * dt))
        })
        .collect()
}

/// The diagonal of K, or an error if K is not diagonal, or if the system has a learned speed
/// and `window` does not span every demonstration of `data`: a speed changes when the path is
/// travelled, not the path, so with one the closed form gives only the path, and only a term
/// that matches anywhere along the record (a pure path term) is defined.
fn diagonal_gain(ds: &DiffeoDs, data: &TrainingData, window: usize) -> Result<Vec<f64>, DsError> {
    let longest = data.demos().iter().map(|s| s.len).max().unwrap_or(0);
    if ds.speed_network().is_some() && window < longest {
        return Err(DsError::InvalidConfig(format!(
            "with a learned speed the trajectory loss has a closed form for the path only: \
             give it a window of at least the longest demonstration ({longest} samples), \
             set its weight to 0 (trajectory_weight = 0), or train without a speed"
        )));
    }
    let d = ds.dim();
    let k = ds.latent().gain();
    let off_diagonal = (0..d * d).any(|ij| ij / d != ij % d && k[ij] != 0.0);
    if off_diagonal {
        return Err(DsError::InvalidConfig(
            "the trajectory loss needs a diagonal latent gain K".into(),
        ));
    }
    Ok((0..d).map(|i| k[i * d + i]).collect())
}

/// Sample times per demonstration at which [`solution_error`] compares, at most.
pub const SOLUTION_TIMES: usize = 100;

/// The indices of at most `max` samples of `len`, evenly spaced from the first to the last
/// (all of them when `len ≤ max`).
fn spread_indices(len: usize, max: usize) -> impl Iterator<Item = usize> {
    let n = len.min(max.max(2));
    (0..n).map(move |j| {
        if n == len {
            j
        } else {
            ((j * (len - 1)) as f64 / (n - 1) as f64).round() as usize
        }
    })
}

/// The mean over `data`'s demonstrations of the index-aligned squared error of the system's
/// closed-form solution x(τ) = φ_1(y* + exp(−K τ)(φ_1⁻¹(x₀) − y*)) from the demonstration's
/// start x₀ against it, at [`SOLUTION_TIMES`] of its sample times spread from the first to the
/// last (all of them for a shorter demonstration): the rollout error of
/// [`crate::rollout_error`] without the time stepper's error, for one backward solve per
/// demonstration and one batched forward solve of those samples instead of a full query per
/// Euler step (the `Solution` monitor).
///
/// # Errors
/// A demonstration without a sampling interval, a non-diagonal K, a learned speed (the closed
/// form has the path only), a failed solve.
pub fn solution_error(ds: &DiffeoDs, data: &TrainingData) -> Result<f64, DsError> {
    let d = ds.dim();
    if data.dim() != d {
        return Err(DsError::DimensionMismatch {
            what: "training data",
            expected: d,
            got: data.dim(),
        });
    }
    if ds.speed_network().is_some() {
        return Err(DsError::InvalidConfig(
            "the solution monitor needs a system without a learned speed (use `rollout`)".into(),
        ));
    }
    let gain = diagonal_gain(ds, data, usize::MAX)?;
    let y0 = ds.flow().inverse_flow(&data.starts(data.demos()))?;
    let y_star = ds.latent_target();
    let mut latent = Vec::with_capacity(data.len() * d);
    for (n, span) in data.demos().iter().enumerate() {
        let dt = span.dt.ok_or_else(|| {
            DsError::InvalidConfig(
                "the solution monitor needs demonstrations with a sampling interval".into(),
            )
        })?;
        for k in spread_indices(span.len, SOLUTION_TIMES) {
            let tau = k as f64 * dt;
            latent.extend(
                (0..d).map(|i| y_star[i] + (-gain[i] * tau).exp() * (y0[n * d + i] - y_star[i])),
            );
        }
    }
    let mut predicted = vec![0.0; latent.len()];
    ds.flow_batch_into(&latent, &mut predicted, &mut ds.workspace())?;
    let mut total = 0.0;
    let mut rows = predicted.chunks_exact(d);
    for span in data.demos() {
        let demo = data.demo_positions(span);
        let (sq, count) = spread_indices(span.len, SOLUTION_TIMES)
            .zip(rows.by_ref())
            .fold((0.0, 0usize), |(sq, count), (k, p)| {
                let x = &demo[k * d..(k + 1) * d];
                let e: f64 = x.iter().zip(p).map(|(a, b)| (a - b) * (a - b)).sum();
                (sq + e, count + 1)
            });
        total += sq / count as f64;
    }
    let value = total / data.demos().len() as f64;
    if value.is_finite() {
        Ok(value)
    } else {
        Err(DsError::NonFinite {
            what: "solution monitor",
        })
    }
}

/// L_traj on the f64 path (with `ds`'s refreshed y*) at the given rows of `data`, each
/// matched within `window` samples.
///
/// # Errors
/// Rows outside the data, demonstrations without a sampling interval, a non-diagonal K, a
/// failed solve.
pub fn trajectory_loss(
    ds: &DiffeoDs,
    data: &TrainingData,
    rows: &[usize],
    window: usize,
    path_weight: f64,
) -> Result<f64, DsError> {
    let d = ds.dim();
    let gain = diagonal_gain(ds, data, window)?;
    let samples = row_times(data, rows)?;
    let starts = data.starts(data.demos());
    let y0 = ds.flow().inverse_flow(&starts)?;
    let y_star = ds.latent_target();
    let (gain, y0) = (&gain, &y0);
    let latent: Vec<f64> = samples
        .iter()
        .flat_map(|&(n, _, tau)| {
            (0..d).map(move |i| y_star[i] + (-gain[i] * tau).exp() * (y0[n * d + i] - y_star[i]))
        })
        .collect();
    let predicted = ds.flow().flow(&latent)?;
    let mut value = 0.0;
    for (w, win) in parts(window, path_weight) {
        let sq: f64 = samples
            .iter()
            .zip(predicted.chunks_exact(d))
            .map(|(&(n, r, _), p)| matched_row(data, &data.demos()[n], r, win, p).1)
            .sum();
        value += w * sq / samples.len() as f64;
    }
    Ok(value)
}

/// L_traj at the given rows of `data` (each matched within `window` samples) and its exact
/// gradient with respect to the network's flat parameters (y* recomputed on the tape, as in
/// [`crate::loss_and_gradient`]; with a window, the matched samples are held fixed, the
/// gradient of the minimum almost everywhere).
///
/// # Errors
/// As [`trajectory_loss`]; adaptive integration; no rows; a non-finite loss or gradient.
pub fn trajectory_loss_and_gradient(
    ds: &DiffeoDs,
    data: &TrainingData,
    rows: &[usize],
    window: usize,
    path_weight: f64,
    tape_budget: usize,
) -> Result<(f64, Vec<f64>), DsError> {
    trajectory_loss_and_gradient_in::<f64>(ds, data, rows, window, path_weight, tape_budget)
}

/// [`trajectory_loss_and_gradient`] with the solves on a tape of scalar `T` (the loss, its
/// adjoints and the gradient in f64); `f64` is [`trajectory_loss_and_gradient`] itself.
///
/// # Errors
/// As [`trajectory_loss_and_gradient`]; [`DsError::Unsupported`] for a learned speed in
/// `f32`.
pub fn trajectory_loss_and_gradient_in<T: Real>(
    ds: &DiffeoDs,
    data: &TrainingData,
    rows: &[usize],
    window: usize,
    path_weight: f64,
    tape_budget: usize,
) -> Result<(f64, Vec<f64>), DsError> {
    Precision::of::<T>().check_system(ds)?;
    let d = ds.dim();
    let gain = diagonal_gain(ds, data, window)?;
    let samples = row_times(data, rows)?;
    if samples.is_empty() {
        return Err(DsError::InvalidConfig(
            "the trajectory loss needs at least one sampled time".into(),
        ));
    }
    let (tableau, steps) = fixed_scheme(ds.flow())?;
    let segment = |dir| Segment::of(ds.flow(), &tableau, steps, dir);
    let n_demos = data.demos().len();
    let p = samples.len();

    // 1. Backward solve of the starts with x* as an extra last row: [Y₀; y*] = φ_1⁻¹([X₀; x*]).
    let mut stacked = data.starts(data.demos());
    stacked.extend_from_slice(ds.target());
    let back = segment(Direction::Backward);
    let back_points = back.run(
        vec![Matrix::<T>::from_f64_slice(n_demos + 1, d, &stacked)],
        tape_budget,
    );
    let latent_starts: Matrix = back_points.last()[0].cast();
    let y_star = latent_starts.row(n_demos).to_vec();

    // 2. The latent solution at each sampled time: y = y* + e^{−K τ} (y₀ − y*).
    let decay: Vec<f64> = samples
        .iter()
        .flat_map(|&(_, _, tau)| gain.iter().map(move |g| (-g * tau).exp()))
        .collect();
    let mut latent = Matrix::zeros(p, d);
    for (j, &(n, _, _)) in samples.iter().enumerate() {
        for i in 0..d {
            let e = decay[j * d + i];
            latent.set(j, i, y_star[i] + e * (latent_starts.get(n, i) - y_star[i]));
        }
    }

    // 3. Forward solve: the predicted positions φ_1(y).
    let fwd = segment(Direction::Forward);
    let fwd_points = fwd.run(vec![latent.cast::<T>()], tape_budget);
    let predicted: Matrix = fwd_points.last()[0].cast();

    // The loss and its adjoint Σ_parts w · 2 (x̂ − x) / P, x each part's matched sample.
    let mut value = 0.0;
    let mut adj: Matrix = Matrix::zeros(p, d);
    for (w, win) in parts(window, path_weight) {
        let mut sq = 0.0;
        for (j, &(n, r, _)) in samples.iter().enumerate() {
            let (r, _) = matched_row(data, &data.demos()[n], r, win, predicted.row(j));
            for i in 0..d {
                let e = predicted.get(j, i) - data.positions()[r * d + i];
                sq += e * e;
                adj.set(j, i, adj.get(j, i) + w * 2.0 * e / p as f64);
            }
        }
        value += w * sq / p as f64;
    }
    if !value.is_finite() {
        return Err(DsError::NonFinite {
            what: "trajectory loss",
        });
    }

    let mut grad = vec![0.0; ds.flow().field().num_params()];
    // 4. Back through the forward solve, then through y = y* + e (y₀ − y*).
    let adj_latent: Matrix = fwd.backprop(&fwd_points, vec![adj.cast::<T>()], &mut grad)[0].cast();
    let mut adj_starts: Matrix = Matrix::zeros(n_demos + 1, d);
    for (j, &(n, _, _)) in samples.iter().enumerate() {
        for i in 0..d {
            let (a, e) = (adj_latent.get(j, i), decay[j * d + i]);
            adj_starts.set(n, i, adj_starts.get(n, i) + e * a);
            adj_starts.set(n_demos, i, adj_starts.get(n_demos, i) + (1.0 - e) * a);
        }
    }
    // 5. Back through the backward solve (starts and target together).
    back.backprop(&back_points, vec![adj_starts.cast::<T>()], &mut grad);
    if !grad.iter().all(|g| g.is_finite()) {
        return Err(DsError::NonFinite {
            what: "trajectory gradient",
        });
    }
    Ok((value, grad))
}
