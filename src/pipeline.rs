//! The pipeline: train the diffeomorphic DS on demonstrations ([`crate::demos`]: LASA or
//! recorded files), roll it out from every demonstration's start and score the reproductions;
//! and [`ShapeSet`], the LASA shapes as the comparison and the Python package read them.

use std::ops::ControlFlow;
use std::path::Path;
use std::sync::{Mutex, PoisonError};

use anyhow::{Context, Result, bail};
use diffeo_ds::{
    DataRecord, DiffeoDs, DsError, JacobianMode, Normalization, Progress, RolloutConfig,
    SavedModel, TerminationReason, TrainReport, TrainingData,
};
use lasa_data::{DemoSet, Normalized, NormalizedSet, Shape, ShapeData};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::csv_table::CsvTable;
use crate::demos::Demonstrations;
use crate::settings::{MonitorKind, Sampling, Selection, TrainSettings};

/// A shape's data in model (normalised) coordinates with its map back to millimetres.
pub struct ShapeSet {
    /// The shape.
    pub shape: Shape,
    /// Normalised data (full resolution) with scale and origin.
    pub normalized: Normalized,
}

impl ShapeSet {
    /// Loads and normalises a bundled shape.
    ///
    /// # Errors
    /// A missing or damaged data file.
    pub fn load(shape: Shape) -> Result<Self> {
        let normalized = load_project_data(shape)?;
        Ok(Self { shape, normalized })
    }

    /// The normalisation record stored in the model file: x_mm = scale · x + origin.
    pub fn normalization(&self) -> Normalization {
        Normalization {
            scale: self.normalized.scale,
            offset: self.normalized.origin.to_vec(),
            unit: "mm".into(),
        }
    }

    /// The training data of `settings` from all demonstrations (see [`training_sets`]).
    ///
    /// # Errors
    /// Too many points for the demonstrations.
    pub fn training_sets(&self, settings: &TrainSettings) -> Result<TrainingSets> {
        training_sets(&self.normalized.data, settings)
    }
}

/// The project's preprocessing of a bundled shape, which every method gets: the recordings
/// that start mid-motion lose their first samples ([`lasa_data::StartTransient`], the default
/// rule), then the shape is normalised to [−0.5, 0.5]² ([`ShapeData::normalize`]).
///
/// # Errors
/// A missing or damaged data file.
pub fn load_project_data(shape: Shape) -> Result<Normalized> {
    let raw = lasa_data::load(shape).with_context(|| format!("loading shape {shape}"))?;
    let (trimmed, _) = raw
        .trim_start_transients(&Default::default())
        .with_context(|| format!("trimming the start transients of shape {shape}"))?;
    trimmed
        .normalize()
        .with_context(|| format!("normalising shape {shape}"))
}

/// What training sees: the pairs it samples from, and the full-resolution demonstrations
/// that the rollout monitor scores when they differ from the pairs.
pub struct TrainingSets {
    /// The pairs the minibatches are drawn from, grouped by demonstration.
    pub data: TrainingData,
    /// The full-resolution demonstrations for the rollout monitor (`fixed` sampling only).
    pub monitor: Option<TrainingData>,
}

/// Every demonstration of `data` at full resolution, with its dt.
///
/// # Errors
/// Empty or non-finite demonstrations.
pub fn demos_data(data: &ShapeData) -> Result<TrainingData> {
    set_data(&DemoSet::from_shape_data(data, String::new()))
}

/// Every demonstration of a demonstration set at full resolution, with its dt.
///
/// # Errors
/// Empty or non-finite demonstrations.
pub fn set_data(set: &DemoSet) -> Result<TrainingData> {
    let refs: Vec<(&[f64], &[f64], f64)> = set
        .demos
        .iter()
        .map(|d| (d.pos.as_slice(), d.vel.as_slice(), d.dt))
        .collect();
    Ok(TrainingData::from_demos(set.dim, &refs)?)
}

/// The training data of `settings` from the demonstrations `train`: all samples for
/// `stratified` sampling (each step draws from them), or `points_per_demo` evenly spaced ones
/// for `fixed`, with the full-resolution demonstrations for the rollout monitor.
///
/// # Errors
/// Too many points for the demonstrations; bad data.
pub fn training_sets(train: &ShapeData, settings: &TrainSettings) -> Result<TrainingSets> {
    training_sets_of(demos_data(train)?, settings)
}

/// [`training_sets`] for demonstrations of any dimension: `full` itself for `stratified`
/// sampling, else `points_per_demo` evenly spaced pairs per demonstration with `full` for the
/// rollout monitor.
///
/// # Errors
/// Too many points for the demonstrations.
pub fn training_sets_of(full: TrainingData, settings: &TrainSettings) -> Result<TrainingSets> {
    if settings.sampling == Sampling::Stratified {
        return Ok(TrainingSets {
            data: full,
            monitor: None,
        });
    }
    let sub = full.subsample_to(settings.points_per_demo)?;
    Ok(TrainingSets {
        data: sub,
        monitor: matches!(
            settings.monitor,
            MonitorKind::Rollout | MonitorKind::RolloutArea | MonitorKind::Solution
        )
        .then_some(full),
    })
}

/// A trained model and what training did.
pub struct Trained {
    /// The model with its normalisation.
    pub model: SavedModel,
    /// Training report.
    pub report: TrainReport,
}

/// Trains the DS on demonstrations (normalised first; the target x* is the origin of the
/// normalised data) and records them in the model. `observer` sees every iteration with the
/// attempt's index (Break stops; best kept).
///
/// # Errors
/// Invalid settings, data problems, divergence.
pub fn train_demos(
    demos: &Demonstrations,
    settings: &TrainSettings,
    observer: impl FnMut(usize, &Progress) -> ControlFlow<()> + Send,
) -> Result<Trained> {
    let (normalized, normalization) = demos.normalized()?;
    let sets = training_sets_of(set_data(&normalized.set)?, settings)?;
    let (ds, report) = train_ds(&sets, &vec![0.0; demos.set.dim], settings, observer)?;
    Ok(Trained {
        model: SavedModel {
            ds,
            normalization: Some(normalization),
            data: Some(demos.record.clone()),
        },
        report,
    })
}

/// Builds the flow of `settings` and trains a DS with equilibrium `target` on `data`: each of
/// `settings.attempts` seeds (then restarts on collapse), keeping the attempt that scores best
/// by `settings.select_by`. The report is the kept attempt's (`attempt` is its index), except
/// `seconds`, which sums every attempt's training time.
///
/// With `settings.select_after` = P between 0 and `iterations` (successive halving), every
/// attempt trains its first P steps, they are compared at that point (each by its best
/// parameters so far), and only the best goes on to `iterations`: the kept model is then the
/// one a single run of that attempt's seed gives, bit for bit. With P = 0 every attempt trains
/// all its steps before they are compared.
///
/// With more than one attempt and more than one thread, attempts run side by side, up to
/// `settings.threads` at a time, each on one thread (the one that goes on, and restarts, also
/// on one thread): the result is then the same, bit for bit, whatever `settings.threads` is,
/// and equal to a run with `threads = 1`. The observer gets the attempt's index (0 = the first)
/// with each step's progress; once it returns `Break`, every attempt stops after its current
/// step.
///
/// # Errors
/// Invalid settings, a target of the wrong dimension, divergence.
pub fn train_ds(
    sets: &TrainingSets,
    target: &[f64],
    settings: &TrainSettings,
    observer: impl FnMut(usize, &Progress) -> ControlFlow<()> + Send,
) -> Result<(DiffeoDs, TrainReport)> {
    settings.validate()?;
    let d = target.len();
    if sets.data.dim() != d {
        bail!(
            "the target has dimension {d} but the demonstrations have dimension {}",
            sets.data.dim()
        );
    }
    let demos = sets.monitor.as_ref().unwrap_or(&sets.data);
    let spread = spread_about(demos, target);
    let selection = settings.select_by;
    if selection == Selection::RolloutArea && d != 2 {
        bail!("select_by = \"rollout-area\" needs 2-D demonstrations, got {d}-D");
    }
    let side_by_side = attempts_side_by_side(settings);
    let threads_per_attempt = if side_by_side > 1 {
        1
    } else {
        settings.threads
    };
    let observer = SharedObserver::new(observer);
    let start = |attempt: usize| -> Result<AttemptRun<'_>> {
        // An attempt changes the initialisation and the minibatch draws, nothing else.
        let attempt_settings = TrainSettings {
            seed: attempt_seed(settings.seed, attempt),
            threads: threads_per_attempt,
            ..settings.clone()
        };
        let ds = attempt_settings.build_ds(target)?;
        let config = attempt_settings.train_config();
        let session = diffeo_ds::Session::new(ds, &sets.data, sets.monitor.as_ref(), &config)
            .context("training")?;
        Ok(AttemptRun { attempt, session })
    };
    let score = |ds: &DiffeoDs| attempt_scores(ds, demos, selection, settings.attempts);
    // Trains an attempt's steps up to `steps`.
    let advance = |run: &mut AttemptRun<'_>, steps: usize| -> Result<()> {
        let attempt = run.attempt;
        run.session
            .run_until(steps, |p| observer.observe(attempt, p))
            .context("training")
    };
    let finish = |run: AttemptRun<'_>| -> Result<Attempt> {
        let (ds, mut report) = run.session.finish().context("training")?;
        report.attempt = run.attempt;
        let scores = score(&ds)?;
        Ok(Attempt { ds, report, scores })
    };
    let full = |attempt: usize| -> Result<Attempt> {
        let mut run = start(attempt)?;
        advance(&mut run, settings.iterations)?;
        finish(run)
    };

    let mut kept = Kept {
        best: None,
        any_sound: false,
        seconds: 0.0,
        stop: false,
        sound_below: settings.collapse_fraction * spread,
    };
    let prefix = settings.select_after;
    let mut next = settings.attempts;
    if settings.attempts > 1 && prefix > 0 && prefix < settings.iterations {
        // Successive halving: every attempt trains the prefix, the best goes on alone.
        let mut runs: Vec<(AttemptRun<'_>, f64)> = Vec::new();
        for wave in (0..settings.attempts).step_by(side_by_side) {
            if observer.stopped() {
                break;
            }
            let end = (wave + side_by_side).min(settings.attempts);
            let scored = run_side_by_side(wave..end, &|attempt| {
                let mut run = start(attempt)?;
                advance(&mut run, prefix)?;
                let scores = run.session.with_best(score).context("training")??;
                let (_, score) = scores.expect("several attempts have rollouts to compare");
                Ok((run, score))
            });
            for outcome in scored {
                runs.push(outcome?);
            }
        }
        let winner = (0..runs.len())
            .min_by(|&a, &b| runs[a].1.total_cmp(&runs[b].1))
            .expect("at least two attempts");
        let (mut going_on, _) = runs.swap_remove(winner);
        for (run, _) in runs {
            // The others end at the prefix: only their time counts.
            kept.seconds += run.session.finish().context("training")?.1.seconds;
        }
        if !observer.stopped() {
            advance(&mut going_on, settings.iterations)?;
        }
        kept.keep(finish(going_on)?);
    } else {
        next = 0;
    }
    'waves: while next < settings.attempts + settings.restarts {
        if kept.stop || (kept.any_sound && next >= settings.attempts) {
            break;
        }
        let end = if next < settings.attempts {
            (next + side_by_side).min(settings.attempts)
        } else {
            next + 1
        };
        for outcome in run_side_by_side(next..end, &full) {
            if !kept.keep(outcome?) {
                break 'waves;
            }
        }
        next = end;
    }
    let (ds, mut report, _) = kept.best.expect("at least one attempt ran");
    report.seconds = kept.seconds;
    Ok((ds, report))
}

/// The best attempt of a run so far, and what decides whether more are trained.
struct Kept {
    best: Option<(DiffeoDs, TrainReport, f64)>,
    /// Whether an attempt fitted its demonstrations (no restart is needed).
    any_sound: bool,
    /// Training seconds of every attempt so far.
    seconds: f64,
    /// Whether training was interrupted.
    stop: bool,
    /// The rollout error below which an attempt is sound.
    sound_below: f64,
}

impl Kept {
    /// Folds a finished attempt in; false when the data have no rollouts to compare by (it is
    /// then the only attempt, and kept).
    fn keep(&mut self, outcome: Attempt) -> bool {
        let Attempt { ds, report, scores } = outcome;
        self.seconds += report.seconds;
        self.stop |= report.termination == TerminationReason::Interrupted;
        let Some((error, score)) = scores else {
            self.best = Some((ds, report, f64::NAN));
            return false;
        };
        if self.best.as_ref().is_none_or(|(_, _, s)| score < *s) {
            self.best = Some((ds, report, score));
        }
        self.any_sound |= error <= self.sound_below;
        true
    }
}

/// An attempt in training.
struct AttemptRun<'a> {
    attempt: usize,
    session: diffeo_ds::Session<'a, DiffeoDs>,
}

/// An attempt's rollout error and its score by `selection` (infinite for a rollout that left
/// the finite numbers), or none when the data have no rollouts and the run has one attempt.
///
/// # Errors
/// Several `attempts` on data without rollouts; a failed swept-area computation.
fn attempt_scores(
    ds: &DiffeoDs,
    demos: &TrainingData,
    selection: Selection,
    attempts: usize,
) -> Result<Option<(f64, f64)>> {
    let scores = match selection {
        Selection::RolloutArea => diffeo_ds::rollout_error_and_area(ds, demos),
        Selection::Rollout => diffeo_ds::rollout_error(ds, demos).map(|e| (e, e)),
    };
    let (error, score) = match scores {
        Ok((e, s)) if e.is_finite() => (e, s),
        // Without sampling intervals there is no rollout to judge a collapse by.
        Err(DsError::InvalidConfig(_)) if attempts == 1 => return Ok(None),
        Err(DsError::InvalidConfig(e)) => {
            bail!("attempts = {attempts} needs rollouts to compare: {e}")
        }
        // A rollout that left the finite numbers: the worst attempt, never the kept one.
        Ok(_) | Err(_) => (f64::INFINITY, f64::INFINITY),
    };
    // A non-finite score (NaN included) ranks last.
    let score = if score.is_finite() {
        score
    } else {
        f64::INFINITY
    };
    Ok(Some((error, score)))
}

/// How many attempts of a run train at the same time: `threads` of them (at most `attempts`)
/// when a run has more than one attempt, else one (which then uses every thread itself).
fn attempts_side_by_side(settings: &TrainSettings) -> usize {
    if settings.attempts > 1 {
        settings.threads.clamp(1, settings.attempts)
    } else {
        1
    }
}

/// One trained attempt with its rollout error and its score by `select_by` (infinite for a
/// rollout that left the finite numbers); no scores when the data have no rollouts.
struct Attempt {
    ds: DiffeoDs,
    report: TrainReport,
    scores: Option<(f64, f64)>,
}

/// An observer that attempts training side by side share: one call at a time, and once it has
/// asked to stop, every later call stops without asking it again.
struct SharedObserver<O> {
    inner: Mutex<(O, bool)>,
}

impl<O: FnMut(usize, &Progress) -> ControlFlow<()>> SharedObserver<O> {
    fn new(observer: O) -> Self {
        Self {
            inner: Mutex::new((observer, false)),
        }
    }

    fn observe(&self, attempt: usize, p: &Progress) -> ControlFlow<()> {
        let mut guard = self.inner.lock().unwrap_or_else(PoisonError::into_inner);
        let (observer, stopped) = &mut *guard;
        if *stopped {
            return ControlFlow::Break(());
        }
        let flow = observer(attempt, p);
        *stopped = flow.is_break();
        flow
    }

    /// Whether the observer has asked to stop.
    fn stopped(&self) -> bool {
        self.inner.lock().unwrap_or_else(PoisonError::into_inner).1
    }
}

/// Stack of a thread that trains an attempt (the calling thread's own is the platform's).
const ATTEMPT_STACK_BYTES: usize = 64 << 20;

/// Runs `run` for every index of `attempts` at once; the outcomes in index order.
///
/// On one of rayon's workers (a `lasa-bench` job, say) the attempts are rayon tasks, so that
/// a worker waiting for them keeps taking work (threads of their own would need workers for
/// their batch queries while every worker waits). Elsewhere the first runs on the calling
/// thread (so that an observer that must run there, Python's signal check, still sees steps)
/// and the others on threads of their own.
fn run_side_by_side<T: Send>(
    attempts: std::ops::Range<usize>,
    run: &(impl Fn(usize) -> Result<T> + Sync),
) -> Vec<Result<T>> {
    if rayon::current_thread_index().is_some() {
        return attempts.into_par_iter().map(run).collect();
    }
    let first = attempts.start;
    std::thread::scope(|scope| {
        let others: Vec<_> = (first + 1..attempts.end)
            .map(|attempt| {
                std::thread::Builder::new()
                    .stack_size(ATTEMPT_STACK_BYTES)
                    .spawn_scoped(scope, move || run(attempt))
            })
            .collect();
        let mut out = vec![run(first)];
        for handle in others {
            out.push(match handle {
                Ok(h) => h
                    .join()
                    .unwrap_or_else(|panic| std::panic::resume_unwind(panic)),
                Err(e) => Err(anyhow::Error::new(e).context("could not start an attempt's thread")),
            });
        }
        out
    })
}

/// Seeds of successive attempts differ by this much (far from the seeds a user steps through).
const ATTEMPT_SEED_STRIDE: u64 = 1_000_003;

/// The seed of attempt `attempt` (0 = the first) of a run from `seed`: `seed + attempt ·
/// 1000003`, wrapping.
///
/// ```
/// assert_eq!(odemorph::pipeline::attempt_seed(5, 2), 2_000_011);
/// ```
pub fn attempt_seed(seed: u64, attempt: usize) -> u64 {
    seed.wrapping_add(ATTEMPT_SEED_STRIDE.wrapping_mul(attempt as u64))
}

/// The mean over demonstrations of the mean squared distance of their samples from `target`:
/// the rollout error of a model that never leaves the target.
fn spread_about(data: &TrainingData, target: &[f64]) -> f64 {
    let d = target.len();
    let per_demo: Vec<f64> = data
        .demos()
        .iter()
        .map(|span| {
            let rows = data.demo_positions(span).chunks_exact(d);
            let sq: f64 = rows
                .map(|x| {
                    x.iter()
                        .zip(target)
                        .map(|(a, b)| (a - b) * (a - b))
                        .sum::<f64>()
                })
                .sum();
            sq / span.len as f64
        })
        .collect();
    per_demo.iter().sum::<f64>() / per_demo.len().max(1) as f64
}

/// Rolls a 2-D model out from `start` with `steps` explicit Euler steps of `dt` (the evaluation
/// protocol); the result has `steps + 1` states.
///
/// # Errors
/// A failed or early-stopped rollout.
pub fn rollout_2d(ds: &DiffeoDs, start: [f64; 2], dt: f64, steps: usize) -> Result<Vec<[f64; 2]>> {
    let path = ds
        .rollout(
            &start,
            &RolloutConfig {
                mode: JacobianMode::Tangent,
                ..RolloutConfig::euler(dt, steps)
            },
        )
        .context("rolling out the model")?;
    let repro: Vec<[f64; 2]> = (0..path.len())
        .map(|i| [path.state(i)[0], path.state(i)[1]])
        .collect();
    if repro.len() != steps + 1 {
        bail!(
            "rollout stopped after {} of {} states",
            repro.len(),
            steps + 1
        );
    }
    Ok(repro)
}

/// Rolls a model of any dimension out from `start` as [`rollout_2d`] does; the states
/// row-major, `(steps + 1) × d`.
///
/// # Errors
/// A failed or early-stopped rollout.
pub fn rollout_flat(ds: &DiffeoDs, start: &[f64], dt: f64, steps: usize) -> Result<Vec<f64>> {
    let path = ds
        .rollout(
            start,
            &RolloutConfig {
                mode: JacobianMode::Tangent,
                ..RolloutConfig::euler(dt, steps)
            },
        )
        .context("rolling out the model")?;
    if path.len() != steps + 1 {
        bail!(
            "rollout stopped after {} of {} states",
            path.len(),
            steps + 1
        );
    }
    Ok((0..path.len())
        .flat_map(|i| path.state(i).to_vec())
        .collect())
}

/// A metric that may be absent: NaN in memory, `null` in JSON (serde_json writes a NaN as
/// `null`; this reads it back).
fn nan_if_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// Metrics of one reproduction against its demonstration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DemoMetrics {
    /// Mean squared error (eq. 14).
    pub mse: f64,
    /// Swept error area (eq. 15); planar data only (NaN, `null` in JSON, otherwise).
    #[serde(deserialize_with = "nan_if_null")]
    pub sea: f64,
    /// DTW distance divided by the warping-path length.
    pub dtw: f64,
    /// Distance between the last points.
    pub endpoint_error: f64,
}

impl DemoMetrics {
    /// Scores `repro` against `demo` (index-aligned, same length).
    ///
    /// # Errors
    /// Lengths differ or values are not finite.
    pub fn score(demo: &[[f64; 2]], repro: &[[f64; 2]]) -> Result<Self> {
        Ok(Self {
            mse: eval_metrics::mse(demo, repro)?,
            sea: eval_metrics::swept_error_area(demo, repro)?,
            dtw: eval_metrics::dtw(demo, repro)?.mean(),
            endpoint_error: eval_metrics::endpoint_error(demo, repro)?,
        })
    }

    /// Scores `repro` against `demo`, both `T × dim` row-major: the swept error area only for
    /// `dim = 2` (NaN otherwise), the other metrics in any dimension. For 2-D data the same
    /// numbers as [`DemoMetrics::score`].
    ///
    /// # Errors
    /// Lengths differ or values are not finite.
    pub fn score_flat(demo: &[f64], repro: &[f64], dim: usize) -> Result<Self> {
        let a = eval_metrics::TrajectoryRef::new(demo, dim)?;
        let b = eval_metrics::TrajectoryRef::new(repro, dim)?;
        Ok(Self {
            mse: eval_metrics::mse(a, b)?,
            sea: if dim == 2 {
                eval_metrics::swept_error_area(a, b)?
            } else {
                f64::NAN
            },
            dtw: eval_metrics::dtw(a, b)?.mean(),
            endpoint_error: eval_metrics::endpoint_error(a, b)?,
        })
    }

    /// The same metrics in task units: squared for MSE and SEA, linear for DTW and endpoint.
    pub fn scaled(&self, scale: f64) -> Self {
        Self {
            mse: self.mse * scale * scale,
            sea: self.sea * scale * scale,
            dtw: self.dtw * scale,
            endpoint_error: self.endpoint_error * scale,
        }
    }

    /// The mean over demonstrations.
    pub fn mean(all: &[DemoMetrics]) -> Self {
        let n = all.len().max(1) as f64;
        let sum = |f: fn(&DemoMetrics) -> f64| all.iter().map(f).sum::<f64>() / n;
        Self {
            mse: sum(|m| m.mse),
            sea: sum(|m| m.sea),
            dtw: sum(|m| m.dtw),
            endpoint_error: sum(|m| m.endpoint_error),
        }
    }
}

/// Per-demo and mean metrics in one unit system.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MetricTable {
    /// One entry per demonstration.
    pub per_demo: Vec<DemoMetrics>,
    /// Their mean.
    pub mean: DemoMetrics,
}

/// What `metrics.json` holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MetricsFile {
    /// The data scored: the LASA shape's name, or the files.
    pub data: String,
    /// The LASA shape's name, for LASA data.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shape: Option<String>,
    /// Whether the data are the model's own training data (their sha256 is the recorded one).
    pub training_data: bool,
    /// The dimension d.
    pub dim: usize,
    /// Metrics in normalised model units.
    pub normalized: MetricTable,
    /// Metrics in the data's units (`unit`; squared for MSE and SEA).
    pub task: MetricTable,
    /// The data's unit (`mm` for LASA).
    pub unit: String,
    /// The normalisation scale (data units per model unit).
    pub scale: f64,
    /// Rollout integrator and step.
    pub rollout: String,
    /// Training summary, when the file comes from `train`.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub training: Option<TrainingSummary>,
}

/// Short training summary for `metrics.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainingSummary {
    /// Loss before training.
    pub initial_loss: f64,
    /// Loss of the returned parameters.
    pub final_loss: f64,
    /// Adam steps run.
    pub iterations_run: usize,
    /// Why training stopped (`interrupted` after Ctrl-C).
    pub termination: TerminationReason,
    /// Seconds of training summed over every attempt (each attempt's wall-clock time; attempts
    /// that trained side by side overlap, so the run took less).
    pub seconds: f64,
    /// (Adam step, monitored criterion) at every evaluation of the kept attempt.
    #[serde(default)]
    pub history: Vec<(usize, f64)>,
    /// Index of the kept attempt (0 = the first seed; see `TrainSettings::attempts`).
    #[serde(default)]
    pub kept_attempt: usize,
}

impl From<&TrainReport> for TrainingSummary {
    fn from(r: &TrainReport) -> Self {
        Self {
            initial_loss: r.initial_loss,
            final_loss: r.final_train_loss,
            iterations_run: r.iterations_run,
            termination: r.termination,
            seconds: r.seconds,
            history: r.history.clone(),
            kept_attempt: r.attempt,
        }
    }
}

/// Demonstrations, reproductions and their scores.
pub struct Evaluation {
    /// The dimension d.
    pub dim: usize,
    /// The coordinates' names.
    pub columns: Vec<String>,
    /// Demonstrations in model units, `T × d` row-major each.
    pub demos: Vec<Vec<f64>>,
    /// Reproductions from each demo's start, same length and time step.
    pub repros: Vec<Vec<f64>>,
    /// Scores.
    pub metrics: MetricsFile,
}

impl Evaluation {
    /// The demonstrations as planar points (2-D data).
    pub fn demos_2d(&self) -> Vec<Vec<[f64; 2]>> {
        planar(&self.demos)
    }

    /// The reproductions as planar points (2-D data).
    pub fn repros_2d(&self) -> Vec<Vec<[f64; 2]>> {
        planar(&self.repros)
    }
}

fn planar(paths: &[Vec<f64>]) -> Vec<Vec<[f64; 2]>> {
    paths
        .iter()
        .map(|p| p.chunks_exact(2).map(|c| [c[0], c[1]]).collect())
        .collect()
}

/// Rolls the model out from every demonstration's start (Euler, the demo's dt, as many steps
/// as the demo has samples minus one) and scores each reproduction. `data` are in the model's
/// coordinates ([`Demonstrations::in_model_units`]), `training_data` says whether they are
/// the ones it records.
///
/// # Errors
/// Data of another dimension than the model; a failed rollout.
pub fn evaluate(
    ds: &DiffeoDs,
    demos: &Demonstrations,
    data: &NormalizedSet,
    training_data: bool,
) -> Result<Evaluation> {
    let set = &data.set;
    if ds.dim() != set.dim {
        bail!(
            "the model has dimension {} but the data ({}) have dimension {}",
            ds.dim(),
            demos.label(),
            set.dim
        );
    }
    let mut out_demos = Vec::new();
    let mut repros = Vec::new();
    let mut per_demo = Vec::new();
    let mut dt_used = 0.0;
    for demo in &set.demos {
        let steps = demo.len() - 1;
        dt_used = demo.dt;
        let repro = rollout_flat(ds, demo.start(), demo.dt, steps)?;
        per_demo.push(DemoMetrics::score_flat(&demo.pos, &repro, set.dim)?);
        out_demos.push(demo.pos.clone());
        repros.push(repro);
    }
    let scale = data.scale;
    let task: Vec<DemoMetrics> = per_demo.iter().map(|m| m.scaled(scale)).collect();
    let metrics = MetricsFile {
        data: demos.label(),
        shape: demos.shape().map(|s| s.name().to_string()),
        training_data,
        dim: set.dim,
        normalized: MetricTable {
            mean: DemoMetrics::mean(&per_demo),
            per_demo,
        },
        task: MetricTable {
            mean: DemoMetrics::mean(&task),
            per_demo: task,
        },
        unit: demos.unit().to_string(),
        scale,
        rollout: format!("euler, dt = {dt_used} s, from each demonstration's start"),
        training: None,
    };
    Ok(Evaluation {
        dim: set.dim,
        columns: set.columns.clone(),
        demos: out_demos,
        repros,
        metrics,
    })
}

/// `rollouts.csv`: `demo,step,demo_<c>…,repro_<c>…` for each coordinate c (LASA:
/// `demo,step,demo_x,demo_y,repro_x,repro_y`) in model units, full precision; `demo` is the
/// demonstration's index in the data.
pub fn rollouts_csv(eval: &Evaluation) -> CsvTable {
    let mut header: Vec<String> = vec!["demo".into(), "step".into()];
    header.extend(eval.columns.iter().map(|c| format!("demo_{c}")));
    header.extend(eval.columns.iter().map(|c| format!("repro_{c}")));
    let names: Vec<&str> = header.iter().map(String::as_str).collect();
    let mut t = CsvTable::new(&names);
    let d = eval.dim;
    for (k, (demo, repro)) in eval.demos.iter().zip(&eval.repros).enumerate() {
        for (i, (p, q)) in demo.chunks_exact(d).zip(repro.chunks_exact(d)).enumerate() {
            let mut row = vec![k.to_string(), i.to_string()];
            row.extend(p.iter().chain(q).map(|v| format!("{v:?}")));
            t.push(row);
        }
    }
    t
}

/// [`rollouts_csv`] for planar demonstrations and reproductions, `ids[k]` naming pair k.
pub fn rollouts_csv_of(
    ids: &[usize],
    demos: &[Vec<[f64; 2]>],
    repros: &[Vec<[f64; 2]>],
) -> CsvTable {
    let mut t = CsvTable::new(&["demo", "step", "demo_x", "demo_y", "repro_x", "repro_y"]);
    for ((k, d), r) in ids.iter().zip(demos).zip(repros) {
        for (i, (p, q)) in d.iter().zip(r).enumerate() {
            t.push(vec![
                k.to_string(),
                i.to_string(),
                format!("{:?}", p[0]),
                format!("{:?}", p[1]),
                format!("{:?}", q[0]),
                format!("{:?}", q[1]),
            ]);
        }
    }
    t
}

/// The data a saved model records, read again and checked against the record: the same
/// sha256, and for LASA data the same normalisation.
///
/// # Errors
/// A model without a record (saved before models recorded their data); training files that
/// are missing or changed; a LASA file that changed.
pub fn recorded_data(model: &SavedModel, path: &Path) -> Result<Demonstrations> {
    let Some(record) = &model.data else {
        bail!(
            "{}: the model records no training data (it was saved before models recorded \
             them, or fitted from arrays), so there is nothing to score it against by default; \
             name the data explicitly with --shape NAME or --demos PATH",
            path.display()
        );
    };
    let demos = match &record.source {
        diffeo_ds::DataSource::Lasa { shape } => {
            let shape: Shape = shape
                .parse()
                .map_err(|e| anyhow::anyhow!("{}: data record: {e}", path.display()))?;
            Demonstrations::lasa(shape)?
        }
        diffeo_ds::DataSource::Files { names } => {
            let paths: Vec<std::path::PathBuf> = names.iter().map(Into::into).collect();
            if let Some(missing) = paths.iter().find(|p| !p.exists()) {
                bail!(
                    "{}: the model was trained on {}, but {} is not there (paths are as given \
                     to training, from the directory it ran in); run eval from there, or \
                     name the files with --demos PATH",
                    path.display(),
                    crate::demos::describe(&record.source),
                    missing.display()
                );
            }
            Demonstrations::files_like(&paths, Some(record), crate::demos::FrameChoice::Auto)?
        }
    };
    check_same_data(record, &demos, path)?;
    Ok(demos)
}

/// Refuses data whose sha256 is not the record's.
fn check_same_data(record: &DataRecord, demos: &Demonstrations, path: &Path) -> Result<()> {
    if demos.record.sha256 != record.sha256 {
        bail!(
            "{}: the training data ({}) have changed since the model was trained: sha256 {} \
             recorded, {} now; to score the model on the data as they are, pass them with \
             --demos PATH (or --shape NAME)",
            path.display(),
            crate::demos::describe(&record.source),
            record.sha256,
            demos.record.sha256
        );
    }
    Ok(())
}
