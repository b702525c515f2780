//! Training (paper eq. 4): θ* = argmin (1/M) Σₖ ‖f(xₖ) − ẋₖ‖² over demonstration pairs, by Adam.
//!
//! The gradient is exact for the discrete model: reverse mode through every stage of the
//! fixed-step backward solve (y = φ_1⁻¹(x) and y* = φ_1⁻¹(x*)) and of the forward tangent
//! solve (w = J_1(y) f0(y) from dw/dt = Dv w), through Dv itself (mixed second derivatives of
//! the network). Memory is bounded by checkpointing at step boundaries (see `tape_flow`):
//! the step tapes of a solve are kept for its reverse sweep while they fit a budget
//! (512 MiB per gradient, shared by its shards); beyond it each step is recomputed in the
//! sweep, so only one step's tape is alive at a time.
//!
//! An optional trajectory term ([`crate::trajectory_loss`], `TrainConfig::trajectory`) adds the
//! squared error of the system's closed-form solution from each demonstration's start.
//!
//! The split follows argmin's: the *problem* is [`loss_and_gradient`] (behind a
//! `neural_field::trainer::Objective`), the *solver* is `neural_field::Adam`, and the loop is
//! the workspace's one trainer, `neural_field::trainer::train`, which SDS-EF shares.

use crate::ds::{DiffeoDs, JacobianMode};
use crate::{DsError, RolloutConfig};
use lasa_data::{DemoSpan, TrainingData};
pub use neural_field::LrSchedule;
use neural_field::trainer::{
    self, Diverged, Evaluate, Every, Objective, Rollback, Score, TrainError,
};
pub use neural_field::trainer::{Progress, TerminationReason, TrainReport};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::borrow::BorrowMut;
use std::ops::ControlFlow;

mod config;
mod objective;

pub use config::{Minibatch, Monitor, Precision, TrainConfig};
use objective::{check_dim, objective};
pub use objective::{
    loss, loss_and_gradient, loss_and_gradient_sharded, loss_and_gradient_sharded_in,
};

/// The mean over `data`'s demonstrations of the index-aligned squared error of an explicit
/// Euler rollout from the demonstration's start (its dt, its length) against it: the LASA
/// evaluation's MSE, on the training demonstrations.
///
/// # Errors
/// A demonstration without a sampling interval; a failed rollout.
pub fn rollout_error(ds: &DiffeoDs, data: &TrainingData) -> Result<f64, DsError> {
    let [error] = rollout_scores(ds, data, |demo, rollout| {
        Ok([squared_error(data, demo, rollout)])
    })?;
    Ok(error)
}

/// The mean over `data`'s demonstrations of the swept error area
/// (`eval_metrics::swept_error_area`) between the same rollouts as [`rollout_error`]'s and
/// the demonstrations: the LASA evaluation's SEA, on the training demonstrations.
///
/// # Errors
/// As [`rollout_error`]; demonstrations that are not 2-D.
pub fn rollout_area(ds: &DiffeoDs, data: &TrainingData) -> Result<f64, DsError> {
    Ok(rollout_error_and_area(ds, data)?.1)
}

/// [`rollout_error`] and [`rollout_area`] from one set of rollouts.
///
/// # Errors
/// As [`rollout_area`].
pub fn rollout_error_and_area(ds: &DiffeoDs, data: &TrainingData) -> Result<(f64, f64), DsError> {
    let d = data.dim();
    if d != 2 {
        return Err(DsError::InvalidConfig(format!(
            "the swept error area needs 2-D demonstrations, got {d}-D"
        )));
    }
    let [error, area] = rollout_scores(ds, data, |demo, rollout| {
        let view = |x| eval_metrics::TrajectoryRef::new(x, d);
        let area = || eval_metrics::swept_error_area(view(demo)?, view(rollout)?);
        let area = area().map_err(|e| DsError::InvalidConfig(format!("swept error area: {e}")))?;
        Ok([squared_error(data, demo, rollout), area])
    })?;
    Ok((error, area))
}

/// The index-aligned mean squared error of a rollout against its demonstration (both
/// row-major, same length).
fn squared_error(data: &TrainingData, demo: &[f64], rollout: &[f64]) -> f64 {
    let sq: f64 = demo
        .iter()
        .zip(rollout)
        .map(|(a, b)| (a - b) * (a - b))
        .sum();
    sq / (demo.len() / data.dim()) as f64
}

/// The means over `data`'s demonstrations of `score(demonstration, rollout)` (both row-major,
/// same length), the rollouts explicit Euler from each demonstration's start with its dt and
/// length.
fn rollout_scores<const N: usize>(
    ds: &DiffeoDs,
    data: &TrainingData,
    score: impl Fn(&[f64], &[f64]) -> Result<[f64; N], DsError>,
) -> Result<[f64; N], DsError> {
    check_dim(ds, data)?;
    let mut total = [0.0; N];
    // Demonstrations with the same dt and length roll out in lockstep (one batched f per step).
    let mut groups: Vec<((u64, usize), Vec<&DemoSpan>)> = Vec::new();
    for span in data.demos() {
        let Some(dt) = span.dt else {
            return Err(DsError::InvalidConfig(
                "rollout monitoring needs demonstrations with a sampling interval".into(),
            ));
        };
        let key = (dt.to_bits(), span.len);
        match groups.iter_mut().find(|(k, _)| *k == key) {
            Some((_, g)) => g.push(span),
            None => groups.push((key, vec![span])),
        }
    }
    for ((dt_bits, len), spans) in groups {
        let starts = data.starts(spans.iter().copied());
        let config = RolloutConfig::euler(f64::from_bits(dt_bits), len - 1);
        let rollouts = ds.rollouts(&starts, &config)?;
        for (span, r) in spans.iter().zip(&rollouts) {
            let s = score(data.demo_positions(span), &r.states)?;
            total.iter_mut().zip(s).for_each(|(t, v)| *t += v);
        }
    }
    let n = data.demos().len() as f64;
    Ok(total.map(|t| t / n))
}

/// Trains `ds` in place on `data` (and monitors `validation` if given), leaving it with the
/// best parameters seen and a refreshed y*.
///
/// The loop is `neural_field::trainer::train` with the criterion of [`Monitor`] evaluated
/// every `eval_every` steps, decoupled weight decay, and rollback with learning-rate halving
/// on a non-finite step. `observer` is called after every iteration; returning
/// `ControlFlow::Break(())` stops training after that step (the best parameters are still
/// restored). [`Session`] is the same run in pieces.
///
/// # Errors
/// Invalid config, dimension mismatch, adaptive integration, or [`DsError::Diverged`] when
/// `max_retries` consecutive steps were non-finite.
pub fn train(
    ds: &mut DiffeoDs,
    data: &TrainingData,
    validation: Option<&TrainingData>,
    config: &TrainConfig,
    observer: impl FnMut(&Progress) -> ControlFlow<()>,
) -> Result<TrainReport, DsError> {
    let mut session = Session::new(ds, data, validation, config)?;
    session.run_until(config.iterations, observer)?;
    Ok(session.finish()?.1)
}

/// [`train`] in pieces: a run that pauses after any step and goes on later with the same bits
/// as an uninterrupted [`train`]. It holds the system (`D` is a `DiffeoDs` or a `&mut` one) and
/// gives it back, trained, from [`Session::finish`].
///
/// Successive halving over attempts uses it: each attempt trains a prefix, the best one by
/// [`Session::with_best`] goes on.
pub struct Session<'a, D: BorrowMut<DiffeoDs>> {
    run: trainer::Run<DsObjective<'a, D>, Every, Rollback>,
}

impl<'a, D: BorrowMut<DiffeoDs>> Session<'a, D> {
    /// Checks the settings and the data and scores the start.
    ///
    /// # Errors
    /// As [`train`].
    pub fn new(
        mut ds: D,
        data: &'a TrainingData,
        validation: Option<&'a TrainingData>,
        config: &TrainConfig,
    ) -> Result<Self, DsError> {
        config.validate()?;
        let system = ds.borrow_mut();
        config.precision.check_system(system)?;
        check_dim(system, data)?;
        if let Some(v) = validation {
            check_dim(system, v)?;
        }
        if config.monitor == Monitor::RolloutArea && system.dim() != 2 {
            return Err(DsError::InvalidConfig(format!(
                "the rollout-area monitor needs 2-D demonstrations, got {}-D",
                system.dim()
            )));
        }
        // The fixed subsets the loss monitor evaluates (evenly spaced, offset 0).
        let subset = |set: &TrainingData| match config.monitor {
            Monitor::Loss {
                points_per_demo: Some(k),
            } => set.subset(&set.stratified_rows(k, |_| 0)),
            _ => set.clone(),
        };
        let problem = DsObjective {
            train_subset: subset(data),
            val_subset: validation.map(subset),
            ds,
            data,
            validation,
            config: config.clone(),
            rng: ChaCha8Rng::seed_from_u64(config.seed),
            order: (0..data.len()).collect(),
            cursor: data.len(), // forces a shuffle on the first minibatch
        };
        let run = trainer::Run::new(problem, &config.trainer_config()).map_err(ds_error)?;
        Ok(Self { run })
    }

    /// Runs Adam steps until `steps` have run in all (at most `iterations`) or the run ends;
    /// `observer` as in [`train`].
    ///
    /// # Errors
    /// As [`train`].
    pub fn run_until(
        &mut self,
        steps: usize,
        observer: impl FnMut(&Progress) -> ControlFlow<()>,
    ) -> Result<(), DsError> {
        self.run.run_until(steps, observer).map_err(ds_error)
    }

    /// `f` of the system with the best parameters so far (what [`Session::finish`] would give
    /// now), the current ones put back afterwards.
    ///
    /// # Errors
    /// A failure to refresh y* with either set of parameters.
    pub fn with_best<R>(&mut self, f: impl FnOnce(&DiffeoDs) -> R) -> Result<R, DsError> {
        self.run.with_best(|p| f(p.ds.borrow()))
    }

    /// Ends the run: the system with the best parameters seen and a refreshed y*, and the
    /// report: `initial_loss` the full training loss of the start, `best_loss` the best
    /// criterion of [`Monitor`], `final_loss` the training loss (on the monitor's subset) of
    /// the returned parameters, `kept_attempt` 0.
    ///
    /// # Errors
    /// As [`train`].
    pub fn finish(self) -> Result<(D, TrainReport), DsError> {
        let (problem, report) = self.run.finish().map_err(ds_error)?;
        Ok((problem.ds, report.into()))
    }
}

/// The loop's error as the crate's.
fn ds_error(e: TrainError<DsError, Diverged>) -> DsError {
    match e {
        TrainError::Objective(e) => e,
        TrainError::NonFinite(Diverged {
            iteration,
            retries,
            learning_rate,
        }) => DsError::Diverged {
            iteration,
            retries,
            learning_rate,
        },
        TrainError::InvalidConfig(m) => DsError::InvalidConfig(m),
    }
}

/// The diffeomorphic system and its data as a `neural_field::trainer::Objective`.
struct DsObjective<'a, D> {
    ds: D,
    data: &'a TrainingData,
    validation: Option<&'a TrainingData>,
    config: TrainConfig,
    /// The fixed subsets of the loss monitor.
    train_subset: TrainingData,
    val_subset: Option<TrainingData>,
    /// The minibatch draws.
    rng: ChaCha8Rng,
    order: Vec<usize>,
    cursor: usize,
}

impl<D: BorrowMut<DiffeoDs>> Objective for DsObjective<'_, D> {
    type Error = DsError;

    fn params(&self) -> Vec<f64> {
        self.ds.borrow().params()
    }

    fn update(&mut self, params: &[f64]) -> Result<(), DsError> {
        let ds = self.ds.borrow_mut();
        ds.set_params(params);
        let net = ds.flow_mut().field_mut();
        if net.spec().spectral_norm.is_some() {
            // One power-iteration round per step, as spectral normalisation prescribes.
            net.update_spectral_norm();
        }
        Ok(())
    }

    fn restore(&mut self, params: &[f64]) -> Result<(), DsError> {
        let ds = self.ds.borrow_mut();
        ds.set_params(params);
        ds.refresh_latent_target()
    }

    fn loss_and_gradient(&mut self, _step: usize) -> Result<Option<(f64, Vec<f64>)>, DsError> {
        let (data, config) = (self.data, &self.config);
        let n = data.len();
        let rows: Vec<usize> = match config.minibatch {
            Minibatch::Full => self.order.clone(),
            Minibatch::Shuffled { size } => {
                let size = size.min(n);
                if self.cursor + size > n {
                    self.order.shuffle(&mut self.rng);
                    self.cursor = 0;
                }
                self.cursor += size;
                self.order[self.cursor - size..self.cursor].to_vec()
            }
            Minibatch::Stratified { per_demo } => {
                data.stratified_rows(per_demo, |stride| self.rng.random_range(0..stride))
            }
        };
        let (xs, vs) = data.gather(&rows);
        let trajectory_rows = config.trajectory.map(|t| {
            data.stratified_rows(t.points_per_demo, |stride| self.rng.random_range(0..stride))
        });
        match objective(
            self.ds.borrow_mut(),
            data,
            &xs,
            &vs,
            trajectory_rows.as_deref(),
            config,
        ) {
            Ok(v) => Ok(Some(v)),
            Err(DsError::NonFinite { .. }) => Ok(None),
            Err(e) => Err(e),
        }
    }
}

impl<D: BorrowMut<DiffeoDs>> Evaluate for DsObjective<'_, D> {
    fn criterion(&mut self) -> Result<Score, DsError> {
        let ds = self.ds.borrow_mut();
        ds.refresh_latent_target()?;
        let mode = JacobianMode::Tangent;
        let train_loss = loss(ds, &self.train_subset, mode)?;
        let monitored = match (self.config.monitor, &self.val_subset) {
            (Monitor::Rollout, _) => rollout_error(ds, self.validation.unwrap_or(self.data))?,
            (Monitor::RolloutArea, _) => rollout_area(ds, self.validation.unwrap_or(self.data))?,
            (Monitor::Solution, _) => {
                crate::solution_error(ds, self.validation.unwrap_or(self.data))?
            }
            (_, Some(v)) => loss(ds, v, mode)?,
            (_, None) => train_loss,
        };
        Ok(Score {
            criterion: monitored,
            loss: train_loss,
        })
    }

    /// A monitored criterion that cannot be computed (a rollout that left the finite numbers)
    /// counts as no improvement rather than ending the run.
    fn recoverable(e: &DsError) -> bool {
        matches!(
            e,
            DsError::NonFinite { .. } | DsError::SingularJacobian { .. }
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Flow, Integration, LatentDynamics};
    use neural_field::{Activation, Init, Network, NetworkSpec};

    /// The identity flow (a zero field) with K = I and x* = 0 in dimension `d`: f(x) = −x.
    fn identity_flow_system(d: usize) -> DiffeoDs {
        let mut spec = NetworkSpec::mlp(d, 1, 4, Activation::Tanh);
        spec.init = Init::ZeroField;
        let flow = Flow::new(Network::new(spec).unwrap(), Integration::default()).unwrap();
        DiffeoDs::new(flow, LatentDynamics::identity(d), vec![0.0; d]).unwrap()
    }

    #[test]
    fn rollout_area_of_the_identity_flow_is_the_hand_computed_triangle() {
        let ds = identity_flow_system(2);
        // f(x) = −x, one Euler step of 0.1 from (0.5, 0): (0.45, 0). The demonstration goes
        // from (0.5, 0) to (0.5, 0.1). The swept quadrilateral is the triangle (0.5, 0),
        // (0.45, 0), (0.5, 0.1) of area ½ · 0.05 · 0.1, divided by the T = 2 points.
        let p = [0.5, 0.0, 0.5, 0.1];
        let data = TrainingData::from_demos(2, &[(&p, &p, 0.1)]).unwrap();
        let got = rollout_area(&ds, &data).unwrap();
        assert!((got - 0.5 * 0.05 * 0.1 / 2.0).abs() <= 1e-15, "{got}");
        // Not in the plane: a typed error, from the function and from `train`.
        let mut ds3 = identity_flow_system(3);
        let q = [0.5, 0.0, 0.0, 0.5, 0.1, 0.0];
        let data3 = TrainingData::from_demos(3, &[(&q, &q, 0.1)]).unwrap();
        assert!(matches!(
            rollout_area(&ds3, &data3),
            Err(DsError::InvalidConfig(_))
        ));
        let config = TrainConfig {
            monitor: Monitor::RolloutArea,
            ..TrainConfig::default()
        };
        assert!(matches!(
            train(&mut ds3, &data3, None, &config, |_| ControlFlow::Continue(
                ()
            )),
            Err(DsError::InvalidConfig(_))
        ));
    }

    #[test]
    fn solution_error_of_the_identity_flow_is_the_hand_computed_exact_error() {
        let ds = identity_flow_system(2);
        // f(x) = −x: the solution is x(τ) = e^{−τ} x_0, exactly, while Euler's is (1 − dt)^k x_0.
        // Against samples of the exact solution the monitor is 0 and the rollout error is
        // Euler's own; against a demonstration that stands still, e^{−k dt} replaces (1 − dt)^k.
        let (dt, n) = (0.1, 5);
        let x0 = [0.5, -0.2];
        let exact: Vec<f64> = (0..n)
            .flat_map(|k| x0.map(|x| x * (-(k as f64) * dt).exp()))
            .collect();
        let v = vec![0.0; exact.len()];
        let data = TrainingData::from_demos(2, &[(&exact, &v, dt)]).unwrap();
        let got = crate::solution_error(&ds, &data).unwrap();
        assert!(got <= 1e-30, "{got}");
        assert!(rollout_error(&ds, &data).unwrap() > 1e-6);
        let still = x0.repeat(n);
        let data = TrainingData::from_demos(2, &[(&still, &v, dt)]).unwrap();
        let expected: f64 = (0..n)
            .map(|k| {
                let s = 1.0 - (-(k as f64) * dt).exp();
                s * s * (0.5f64 * 0.5 + 0.2 * 0.2)
            })
            .sum::<f64>()
            / n as f64;
        let got = crate::solution_error(&ds, &data).unwrap();
        assert!((got - expected).abs() <= 1e-15, "{got} vs {expected}");
        // No sampling interval: no times to solve at.
        let flat = TrainingData::new(2, still.clone(), still).unwrap();
        assert!(matches!(
            crate::solution_error(&ds, &flat),
            Err(DsError::InvalidConfig(_))
        ));
    }

    #[test]
    fn solution_error_of_a_long_demonstration_compares_at_spread_times() {
        // The identity flow against a demonstration that stands still: the error at sample k
        // is (1 − e^{−k dt})² ‖x₀‖². With 1 000 samples the monitor compares at the 100
        // indices round(j · 999 / 99), j = 0..99, first and last included.
        let ds = identity_flow_system(2);
        let (dt, n) = (0.004, 1000);
        let x0 = [0.5, -0.2];
        let still = x0.repeat(n);
        let v = vec![0.0; still.len()];
        let data = TrainingData::from_demos(2, &[(&still, &v, dt)]).unwrap();
        let at = |k: usize| {
            let s = 1.0 - (-(k as f64) * dt).exp();
            s * s * (0.5f64 * 0.5 + 0.2 * 0.2)
        };
        let times = crate::SOLUTION_TIMES;
        let indices: Vec<usize> = (0..times)
            .map(|j| ((j * (n - 1)) as f64 / (times - 1) as f64).round() as usize)
            .collect();
        assert_eq!((indices[0], indices[times - 1]), (0, n - 1));
        assert!(indices.windows(2).all(|w| w[0] < w[1]));
        let expected = indices.iter().map(|&k| at(k)).sum::<f64>() / times as f64;
        let all = (0..n).map(at).sum::<f64>() / n as f64;
        let got = crate::solution_error(&ds, &data).unwrap();
        assert!(
            (got - expected).abs() <= 1e-15 * expected,
            "{got} vs {expected}"
        );
        // The spread samples stand for all of them: within 1 % here.
        assert!((got - all).abs() <= 0.01 * all, "{got} vs {all}");
    }

    #[test]
    fn solution_error_of_a_random_field_tracks_its_euler_rollouts() {
        // A random (not the identity) field on LASA-like data: the closed form and Euler's
        // rollouts differ by the time stepper's error only, O(dt).
        let mut spec = NetworkSpec::mlp(2, 2, 16, Activation::Tanh);
        spec.seed = 3;
        let flow = Flow::pinned(
            Network::new(spec).unwrap(),
            Integration::default(),
            vec![0.0, 0.0],
        )
        .unwrap();
        let ds = DiffeoDs::new(flow, LatentDynamics::identity(2), vec![0.0, 0.0]).unwrap();
        let (dt, n) = (0.004, 1000);
        let demo: Vec<f64> = (0..n)
            .flat_map(|k| {
                let s = k as f64 / (n - 1) as f64;
                [0.4 * (1.0 - s), 0.3 * (1.0 - s) * (3.0 * s).sin()]
            })
            .collect();
        let v = vec![0.0; demo.len()];
        let data = TrainingData::from_demos(2, &[(&demo, &v, dt)]).unwrap();
        let (solution, euler) = (
            crate::solution_error(&ds, &data).unwrap(),
            rollout_error(&ds, &data).unwrap(),
        );
        assert!(
            (solution - euler).abs() <= 0.02 * euler,
            "{solution} vs {euler}"
        );
    }

    #[test]
    fn rollout_error_of_the_identity_flow_is_the_hand_computed_euler_error() {
        let ds = identity_flow_system(2);
        // f(x) = −x: Euler gives x_k = (1 − dt)^k x_0. The demonstration stands still at x_0.
        let (dt, n) = (0.1, 4);
        let p = [0.5, -0.2].repeat(n);
        let data = TrainingData::from_demos(2, &[(&p, &p, dt)]).unwrap();
        let expected: f64 = (0..n)
            .map(|k| {
                let s = 1.0 - (1.0 - dt).powi(k as i32);
                s * s * (0.5f64 * 0.5 + 0.2 * 0.2)
            })
            .sum::<f64>()
            / n as f64;
        let got = rollout_error(&ds, &data).unwrap();
        assert!((got - expected).abs() <= 1e-14, "{got} vs {expected}");
        // Data without a sampling interval cannot be rolled out.
        let flat = TrainingData::new(2, p.clone(), p).unwrap();
        assert!(matches!(
            rollout_error(&ds, &flat),
            Err(DsError::InvalidConfig(_))
        ));
    }

    #[test]
    fn a_wall_clock_budget_stops_training_early() {
        let flow = Flow::new(
            Network::new(NetworkSpec::mlp(2, 1, 8, Activation::Tanh)).unwrap(),
            Integration::default(),
        )
        .unwrap();
        let mut ds = DiffeoDs::new(flow, LatentDynamics::identity(2), vec![0.0, 0.0]).unwrap();
        let p: Vec<f64> = (0..400).map(|i| i as f64 * 1e-3).collect();
        let data = TrainingData::from_demos(2, &[(&p, &p, 0.01), (&p, &p, 0.01)]).unwrap();
        let config = TrainConfig {
            iterations: 1_000_000,
            budget_seconds: Some(0.2),
            minibatch: Minibatch::Stratified { per_demo: 5 },
            monitor: Monitor::Rollout,
            eval_every: 10,
            ..TrainConfig::default()
        };
        let report = train(&mut ds, &data, None, &config, |_| ControlFlow::Continue(())).unwrap();
        assert_eq!(report.termination, TerminationReason::Budget);
        assert!(report.iterations_run < 1_000_000);
        assert!(report.best_loss <= report.history[0].1);
    }
}
