//! The training policy: attempts from derived seeds, restarts after a collapse, selection
//! among attempts (all trained, or successive halving) and the collapse check.

use std::ops::ControlFlow;
use std::sync::{Mutex, PoisonError};

use anyhow::{Context, Result, anyhow, bail};
use diffeo_ds::{DiffeoDs, DsError, Progress, TrainReport, TrainingData};
use rayon::prelude::*;

use super::data::TrainingSets;
use crate::settings::{AttemptSelection, TrainSettings};

/// Builds the flow of `settings` and trains a DS with equilibrium `target` on `data`: each of
/// `settings.attempts.count` seeds (then restarts on collapse), keeping the attempt that scores best
/// by `settings.attempts.select_by`. The report is the kept attempt's (`kept_attempt` is its index),
/// except `seconds`, which sums every attempt's training time.
///
/// With `settings.attempts.select_after` = P between 0 and `iterations` (successive halving), every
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
    let selection = settings.attempts.select_by;
    if selection == AttemptSelection::RolloutArea && d != 2 {
        bail!("attempts.select_by = \"rollout-area\" needs 2-D demonstrations, got {d}-D");
    }
    let side_by_side = attempts_side_by_side(settings);
    let run = Attempts {
        sets,
        target,
        settings,
        demos: sets.monitor.as_ref().unwrap_or(&sets.data),
        side_by_side,
        threads_per_attempt: if side_by_side > 1 {
            1
        } else {
            settings.threads
        },
        observer: SharedObserver::new(observer),
    };
    let sound_below = settings.attempts.collapse_fraction * spread_about(run.demos, target);
    let prefix = settings.attempts.select_after;
    let (mut kept, go_on, next) =
        if settings.attempts.count > 1 && prefix > 0 && prefix < settings.optimiser.iterations {
            let (kept, go_on) = run.halving(prefix, sound_below)?;
            (kept, go_on, settings.attempts.count)
        } else {
            let (first, others) = run_side_by_side(0, run.wave_end(0), &|a| run.full(a));
            let (mut kept, mut go_on) = Kept::new(first?, 0.0, sound_below);
            for outcome in others {
                if !go_on {
                    break;
                }
                go_on = kept.keep(outcome?);
            }
            (kept, go_on, run.wave_end(0))
        };
    if go_on {
        run.more_waves(&mut kept, next)?;
    }
    let (ds, mut report, _) = kept.best;
    report.seconds = kept.seconds;
    Ok((ds, report))
}

/// The attempts of one run of [`train_ds`]: what starts, advances and scores each of them.
struct Attempts<'a, O> {
    sets: &'a TrainingSets,
    target: &'a [f64],
    settings: &'a TrainSettings,
    /// The demonstrations the attempts are scored on (the monitor's, else the training data).
    demos: &'a TrainingData,
    /// Attempts that train at the same time.
    side_by_side: usize,
    threads_per_attempt: usize,
    observer: SharedObserver<O>,
}

impl<'a, O: FnMut(usize, &Progress) -> ControlFlow<()> + Send> Attempts<'a, O> {
    /// The end of the wave of attempts that starts at `wave` (they train side by side).
    fn wave_end(&self, wave: usize) -> usize {
        (wave + self.side_by_side).min(self.settings.attempts.count)
    }

    /// A fresh attempt: an attempt changes the initialisation and the minibatch draws, nothing
    /// else.
    fn start(&self, attempt: usize) -> Result<AttemptRun<'a>> {
        let attempt_settings = TrainSettings {
            seed: attempt_seed(self.settings.seed, attempt),
            threads: self.threads_per_attempt,
            ..self.settings.clone()
        };
        let ds = attempt_settings.build_ds(self.target)?;
        let config = attempt_settings.train_config();
        let session =
            diffeo_ds::Session::new(ds, &self.sets.data, self.sets.monitor.as_ref(), &config)
                .context("training")?;
        Ok(AttemptRun { attempt, session })
    }

    /// Trains an attempt's steps up to `steps`.
    fn advance(&self, run: &mut AttemptRun<'_>, steps: usize) -> Result<()> {
        let attempt = run.attempt;
        run.session
            .run_until(steps, |p| self.observer.observe(attempt, p))
            .context("training")
    }

    /// The attempt's model with its best parameters, its report and its scores.
    fn finish(&self, run: AttemptRun<'_>) -> Result<Attempt> {
        let (ds, mut report) = run.session.finish().context("training")?;
        report.kept_attempt = run.attempt;
        let scores = attempt_scores(
            &ds,
            self.demos,
            self.settings.attempts.select_by,
            self.settings.attempts.count,
        )?;
        Ok(Attempt { ds, report, scores })
    }

    /// An attempt trained through all its steps.
    fn full(&self, attempt: usize) -> Result<Attempt> {
        let mut run = self.start(attempt)?;
        self.advance(&mut run, self.settings.optimiser.iterations)?;
        self.finish(run)
    }

    /// An attempt trained for the `prefix`, with its score by its best parameters so far.
    fn prefix(&self, attempt: usize, prefix: usize) -> Result<(AttemptRun<'a>, f64)> {
        let mut run = self.start(attempt)?;
        self.advance(&mut run, prefix)?;
        // Successive halving compares attempts, so their data must have rollouts.
        let compared = |ds: &DiffeoDs| {
            rollout_scores(ds, self.demos, self.settings.attempts.select_by)
                .map_err(|e| needs_rollouts(self.settings.attempts.count, &e))
        };
        let (_, score) = run.session.with_best(compared).context("training")??;
        Ok((run, score))
    }

    /// Successive halving: every attempt trains the `prefix`, the best goes on alone. Returns
    /// it kept, and whether more attempts may be compared with it.
    fn halving(&self, prefix: usize, sound_below: f64) -> Result<(Kept, bool)> {
        let count = self.settings.attempts.count;
        let prefix_run = |attempt: usize| self.prefix(attempt, prefix);
        // The first wave always trains (nothing has asked to stop yet); it leads the others.
        let (first, mut outcomes) = run_side_by_side(0, self.wave_end(0), &prefix_run);
        let mut leader = first?;
        let mut behind = Vec::new();
        let mut wave = 0;
        loop {
            for outcome in outcomes {
                let run = outcome?;
                // Strictly lower: of equal scores the first attempt leads.
                if run.1.total_cmp(&leader.1).is_lt() {
                    behind.push(std::mem::replace(&mut leader, run).0);
                } else {
                    behind.push(run.0);
                }
            }
            wave += self.side_by_side;
            if wave >= count || self.observer.stopped() {
                break;
            }
            let (first, others) = run_side_by_side(wave, self.wave_end(wave), &prefix_run);
            outcomes = std::iter::once(first).chain(others).collect();
        }
        let (mut going_on, _) = leader;
        let mut seconds = 0.0;
        for run in behind {
            // The others end at the prefix: only their time counts.
            seconds += run.session.finish().context("training")?.1.seconds;
        }
        if !self.observer.stopped() {
            self.advance(&mut going_on, self.settings.optimiser.iterations)?;
        }
        Ok(Kept::new(self.finish(going_on)?, seconds, sound_below))
    }

    /// The waves from attempt `next` on: the rest of the attempts, then restarts one at a time
    /// while no attempt is sound, until an attempt is interrupted.
    fn more_waves(&self, kept: &mut Kept, mut next: usize) -> Result<()> {
        let (count, restarts) = (
            self.settings.attempts.count,
            self.settings.attempts.restarts,
        );
        while next < count + restarts {
            if kept.stop || (kept.any_sound && next >= count) {
                break;
            }
            let end = if next < count {
                self.wave_end(next)
            } else {
                next + 1
            };
            let (first, others) = run_side_by_side(next, end, &|a| self.full(a));
            for outcome in std::iter::once(first).chain(others) {
                if !kept.keep(outcome?) {
                    return Ok(());
                }
            }
            next = end;
        }
        Ok(())
    }
}

/// The best attempt of a run so far, and what decides whether more are trained.
struct Kept {
    /// The model, its report and its score by `select_by` (NaN without rollouts).
    best: (DiffeoDs, TrainReport, f64),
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
    /// The first finished attempt, after `seconds` of other training, kept; and whether more
    /// may be compared with it (false when the data have no rollouts to compare by).
    fn new(first: Attempt, seconds: f64, sound_below: f64) -> (Self, bool) {
        let Attempt { ds, report, scores } = first;
        let kept = Self {
            seconds: seconds + report.seconds,
            stop: report.interrupted(),
            any_sound: scores.is_some_and(|(error, _)| error <= sound_below),
            best: (ds, report, scores.map_or(f64::NAN, |(_, score)| score)),
            sound_below,
        };
        (kept, scores.is_some())
    }

    /// Folds a finished attempt in; false when the data have no rollouts to compare by (it is
    /// then the only attempt, and kept).
    fn keep(&mut self, outcome: Attempt) -> bool {
        let Attempt { ds, report, scores } = outcome;
        self.seconds += report.seconds;
        self.stop |= report.interrupted();
        let Some((error, score)) = scores else {
            self.best = (ds, report, f64::NAN);
            return false;
        };
        if score < self.best.2 {
            self.best = (ds, report, score);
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
/// Several `attempts` on data without rollouts.
fn attempt_scores(
    ds: &DiffeoDs,
    demos: &TrainingData,
    selection: AttemptSelection,
    attempts: usize,
) -> Result<Option<(f64, f64)>> {
    match rollout_scores(ds, demos, selection) {
        Ok(scores) => Ok(Some(scores)),
        // Without sampling intervals there is no rollout to judge a collapse by.
        Err(_) if attempts == 1 => Ok(None),
        Err(e) => Err(needs_rollouts(attempts, &e)),
    }
}

/// The error of several `attempts` on data without rollouts (`why`).
fn needs_rollouts(attempts: usize, why: &str) -> anyhow::Error {
    anyhow!("attempts = {attempts} needs rollouts to compare: {why}")
}

/// An attempt's rollout error and its score by `selection` (infinite for a rollout that left
/// the finite numbers), or why the data have no rollouts (no sampling intervals).
fn rollout_scores(
    ds: &DiffeoDs,
    demos: &TrainingData,
    selection: AttemptSelection,
) -> std::result::Result<(f64, f64), String> {
    let scores = match selection {
        AttemptSelection::RolloutArea => diffeo_ds::rollout_error_and_area(ds, demos),
        AttemptSelection::Rollout => diffeo_ds::rollout_error(ds, demos).map(|e| (e, e)),
    };
    let (error, score) = match scores {
        Ok((e, s)) if e.is_finite() => (e, s),
        Err(DsError::InvalidConfig(e)) => return Err(e),
        // A rollout that left the finite numbers: the worst attempt, never the kept one.
        Ok(_) | Err(_) => (f64::INFINITY, f64::INFINITY),
    };
    // A non-finite score (NaN included) ranks last.
    let score = if score.is_finite() {
        score
    } else {
        f64::INFINITY
    };
    Ok((error, score))
}

/// The threads a run of `settings` keeps busy, and so the CPUs to give it: its attempts side by
/// side, one thread each, or with one attempt at a time that attempt's `threads`.
pub fn threads_in_use(settings: &TrainSettings) -> usize {
    match attempts_side_by_side(settings) {
        1 => settings.threads,
        side_by_side => side_by_side,
    }
}

/// How many attempts of a run train at the same time: `threads` of them (at most `attempts`)
/// when a run has more than one attempt, else one (which then uses every thread itself).
fn attempts_side_by_side(settings: &TrainSettings) -> usize {
    if settings.attempts.count > 1 {
        settings.threads.clamp(1, settings.attempts.count)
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

/// Runs `run` for the attempts `first..end` at once (`first` also when the range is empty):
/// the first one's outcome and the others' in index order.
///
/// On one of rayon's workers (a `lasa-bench` job, say) the attempts are rayon tasks, so that
/// a worker waiting for them keeps taking work (threads of their own would need workers for
/// their batch queries while every worker waits). Elsewhere the first runs on the calling
/// thread (so that an observer that must run there, Python's signal check, still sees steps)
/// and the others on threads of their own.
fn run_side_by_side<T: Send>(
    first: usize,
    end: usize,
    run: &(impl Fn(usize) -> Result<T> + Sync),
) -> (Result<T>, Vec<Result<T>>) {
    if rayon::current_thread_index().is_some() {
        return rayon::join(
            || run(first),
            || (first + 1..end).into_par_iter().map(run).collect(),
        );
    }
    std::thread::scope(|scope| {
        let others: Vec<_> = (first + 1..end)
            .map(|attempt| {
                std::thread::Builder::new()
                    .stack_size(ATTEMPT_STACK_BYTES)
                    .spawn_scoped(scope, move || run(attempt))
            })
            .collect();
        let first = run(first);
        let others = others
            .into_iter()
            .map(|handle| match handle {
                Ok(h) => h
                    .join()
                    .unwrap_or_else(|panic| std::panic::resume_unwind(panic)),
                Err(e) => Err(anyhow::Error::new(e).context("could not start an attempt's thread")),
            })
            .collect();
        (first, others)
    })
}

/// Seeds of successive attempts differ by this much (far from the seeds a user steps through).
const ATTEMPT_SEED_STRIDE: u64 = 1_000_003;

/// The seed of attempt `attempt` (0 = the first) of a run from `seed`: `seed + attempt ·
/// 1000003`, wrapping.
///
/// ```
/// assert_eq!(learn::pipeline::attempt_seed(5, 2), 2_000_011);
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
