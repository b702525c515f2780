//! The LASA comparison behind `lasa-bench`: the ODE method, SDS-EF and DMP trained and scored on
//! the same data, split and rollout protocol.
//!
//! - **Data**: one preprocessing for every method ([`Preprocessing`]). The ODE method and SDS-EF
//!   train on the same `points_per_demo` evenly subsampled pairs (x, ẋ) per demonstration; each
//!   DMP fits its demonstration at full resolution (a DMP needs the whole time series).
//! - **Protocols** ([`Protocol`]): reproduction trains on all 7 demonstrations and rolls out from
//!   each one's start; generalisation trains on demonstrations 1–4 and rolls out from the starts
//!   of 5–7, compared with 5–7.
//! - **Rollouts**: from the demonstration's start with its dt and length (T − 1 steps); explicit
//!   Euler on ẋ = f(x) for the two state-feedback fields, RK4 on the time-indexed DMP.
//! - **Scores**: [`DemoMetrics::score`] (the `eval-metrics` crate) for every method alike.

use std::ops::ControlFlow;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use baselines::{Demonstration, DmpConfig, DmpScaling, MotionModel, SdsEfConfig};
use clap::ValueEnum;
use clap::builder::PossibleValue;
use diffeo_ds::{DataRecord, DiffeoDs, Normalization, TerminationReason};
use lasa_data::{Demo, DemoSplit, Shape, ShapeData};
use serde::{Deserialize, Serialize};

use learn::names::Named;
use learn::pipeline::{self, DemoMetrics};
use learn::settings::TrainSettings;

pub use crate::trial::{
    MethodRun, Trial, load_trial, same_settings, saved_ode_settings, trial_from_json, trial_key,
};

/// A fit stopped by the stop flag (Ctrl-C) before its last step: not a finished trial, so
/// nothing is saved for it and `--resume` runs the job again.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("interrupted after {done} of {total} training {unit} (not saved)")]
pub struct Interrupted {
    /// Steps (or epochs) run.
    pub done: usize,
    /// Steps (or epochs) the settings ask for.
    pub total: usize,
    /// What a step is called for the method: `steps` or `epochs`.
    pub unit: &'static str,
}

/// A method of the comparison.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum MethodKind {
    /// The ODE-driven diffeomorphic DS of this project.
    Ode,
    /// Euclideanizing flows (Rana, Li & Fox 2020), crate `baselines`, with the release's
    /// data density and schedule ([`CompareSettings::sdsef_release`]): the headline baseline.
    SdsEfRelease,
    /// Euclideanizing flows with the schedule and data density of the `--sdsef-*` flags
    /// ([`CompareSettings::sdsef`]; shortened by default, equal-time with `--sdsef-budget`).
    SdsEf,
    /// One discrete DMP per demonstration (Ijspeert et al. 2013), crate `baselines`.
    Dmp,
}

impl MethodKind {
    /// All methods, in table order.
    pub const ALL: [MethodKind; 4] = [
        MethodKind::Ode,
        MethodKind::SdsEfRelease,
        MethodKind::SdsEf,
        MethodKind::Dmp,
    ];

    /// Command-line name.
    pub fn name(self) -> &'static str {
        match self {
            MethodKind::Ode => "ode",
            MethodKind::SdsEfRelease => "sdsef-release",
            MethodKind::SdsEf => "sdsef",
            MethodKind::Dmp => "dmp",
        }
    }

    /// Name in tables and figures.
    pub fn label(self) -> &'static str {
        match self {
            MethodKind::Ode => "ODE (ours)",
            MethodKind::SdsEfRelease => "SDS-EF (release)",
            MethodKind::SdsEf => "SDS-EF",
            MethodKind::Dmp => "DMP",
        }
    }
}

/// The command-line names ([`MethodKind::name`]); `diffeo` is accepted for `ode`, `sds-ef` for
/// `sdsef`.
impl ValueEnum for MethodKind {
    fn value_variants<'a>() -> &'a [Self] {
        &Self::ALL
    }

    fn to_possible_value(&self) -> Option<PossibleValue> {
        let aliases: &[&'static str] = match self {
            MethodKind::Ode => &["diffeo"],
            MethodKind::SdsEfRelease => &["sds-ef-release"],
            MethodKind::SdsEf => &["sds-ef"],
            MethodKind::Dmp => &[],
        };
        Some(PossibleValue::new(self.name()).aliases(aliases.iter().copied()))
    }
}

impl Named for MethodKind {
    const KIND: &'static str = "method";
}

/// Which demonstrations train and which are rolled out and scored.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Protocol {
    /// Train on all demonstrations; roll out from each one's start (the paper's protocol).
    Reproduction,
    /// Train on the first [`GENERALISATION_TRAIN`] demonstrations; roll out from the starts of
    /// the others and compare with them.
    Generalisation,
}

/// Demonstrations that train under [`Protocol::Generalisation`] (1–4 of LASA's 7).
pub const GENERALISATION_TRAIN: usize = 4;

impl Protocol {
    /// Both protocols, in table order.
    pub const ALL: [Protocol; 2] = [Protocol::Reproduction, Protocol::Generalisation];

    /// Command-line name.
    pub fn name(self) -> &'static str {
        match self {
            Protocol::Reproduction => "reproduction",
            Protocol::Generalisation => "generalisation",
        }
    }

    /// One-line description for tables.
    pub fn description(self) -> &'static str {
        match self {
            Protocol::Reproduction => {
                "train on all 7 demonstrations, roll out from each one's start"
            }
            Protocol::Generalisation => {
                "train on demonstrations 1–4, roll out from the starts of 5–7 and compare with 5–7"
            }
        }
    }

    /// The training and evaluation demonstrations of `data`.
    ///
    /// # Errors
    /// Too few demonstrations for the protocol.
    pub fn split(self, data: &ShapeData) -> Result<(ShapeData, ShapeData)> {
        match self {
            Protocol::Reproduction => Ok((data.clone(), data.clone())),
            Protocol::Generalisation => {
                if data.demos.len() <= GENERALISATION_TRAIN {
                    bail!(
                        "generalisation needs more than {GENERALISATION_TRAIN} demonstrations, \
                         {} has {}",
                        data.shape,
                        data.demos.len()
                    );
                }
                let split = data.split(&DemoSplit::First(GENERALISATION_TRAIN))?;
                Ok((split.train, split.test))
            }
        }
    }
}

/// The command-line names ([`Protocol::name`]); `repro`, `generalization` and `gen` are
/// accepted too.
impl ValueEnum for Protocol {
    fn value_variants<'a>() -> &'a [Self] {
        &Self::ALL
    }

    fn to_possible_value(&self) -> Option<PossibleValue> {
        let aliases: &[&'static str] = match self {
            Protocol::Reproduction => &["repro"],
            Protocol::Generalisation => &["generalization", "gen"],
        };
        Some(PossibleValue::new(self.name()).aliases(aliases.iter().copied()))
    }
}

impl Named for Protocol {
    const KIND: &'static str = "protocol";
}

/// How the raw LASA demonstrations become model data.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Preprocessing {
    /// The project's preprocessing ([`learn::pipeline::load_project_data`]): the file's samples
    /// and velocities without the start transients of the recordings that begin mid-motion,
    /// target at the origin, one scale for both axes (data in [−0.5, 0.5]²).
    Project,
    /// The SDS-EF release's pipeline ([`baselines::official_lasa_preprocessing`]): subsample by
    /// 4, smooth, cut, trim, per-axis scaling to [−0.5, 0.5], finite-difference velocities.
    Official,
}

impl Preprocessing {
    /// What a saved result depends on: the name and, for the project's pipeline, the
    /// start-transient rule.
    pub fn key(self) -> String {
        match self {
            Preprocessing::Project => {
                let rule = lasa_data::StartTransient::default();
                format!(
                    "project (start transients: window {}, ratio {})",
                    rule.window, rule.ratio
                )
            }
            Preprocessing::Official => self.name().to_owned(),
        }
    }

    /// Command-line name.
    pub fn name(self) -> &'static str {
        match self {
            Preprocessing::Project => "project",
            Preprocessing::Official => "official",
        }
    }
}

/// The command-line names ([`Preprocessing::name`]).
impl ValueEnum for Preprocessing {
    fn value_variants<'a>() -> &'a [Self] {
        &[Preprocessing::Project, Preprocessing::Official]
    }

    fn to_possible_value(&self) -> Option<PossibleValue> {
        Some(PossibleValue::new(self.name()))
    }
}

impl Named for Preprocessing {
    const KIND: &'static str = "preprocessing";
}

/// One shape's demonstrations in model units and their common goal x*.
#[derive(Debug, Clone)]
pub struct BenchShape {
    /// The shape.
    pub shape: Shape,
    /// Demonstrations in model units.
    pub data: ShapeData,
    /// The equilibrium every method is given: the origin (project) or the common end point of
    /// the demonstrations (official).
    pub goal: [f64; 2],
    /// What a model file of the ODE method trained on these data records
    /// ([`BenchShape::saved_model`]): the normalisation back to millimetres and the data
    /// record. The project's preprocessing only: the release's per-axis scaling is not a
    /// uniform [`Normalization`], so a model trained on it records neither.
    pub model_frame: Option<(Normalization, DataRecord)>,
}

impl BenchShape {
    /// Loads a bundled shape and preprocesses it.
    ///
    /// # Errors
    /// A missing or damaged data file; data the preprocessing rejects.
    pub fn load(shape: Shape, preprocessing: Preprocessing) -> Result<Self> {
        match preprocessing {
            Preprocessing::Project => {
                let normalized = learn::pipeline::load_project_data(shape)?;
                let normalization = Normalization {
                    scale: normalized.scale,
                    offset: normalized.origin.to_vec(),
                    unit: "mm".into(),
                };
                let record = learn::demos::Demonstrations::lasa(shape)?.record;
                Ok(Self {
                    shape,
                    data: normalized.data,
                    goal: [0.0, 0.0],
                    model_frame: Some((normalization, record)),
                })
            }
            Preprocessing::Official => {
                let raw =
                    lasa_data::load(shape).with_context(|| format!("loading shape {shape}"))?;
                official(&raw)
            }
        }
    }

    /// `ds`, trained on these data, as a model file holds it: with the normalisation and the
    /// data record of [`model_frame`](Self::model_frame) (none of either under the official
    /// preprocessing).
    pub fn saved_model(&self, ds: DiffeoDs) -> diffeo_ds::SavedModel {
        let (normalization, data) = match &self.model_frame {
            Some((n, r)) => (Some(n.clone()), Some(r.clone())),
            None => (None, None),
        };
        diffeo_ds::SavedModel {
            ds,
            normalization,
            data,
        }
    }
}

/// The release's preprocessing of a raw shape as [`ShapeData`] (accelerations by forward
/// differences of the velocities, for completeness: no method here uses them).
fn official(raw: &ShapeData) -> Result<BenchShape> {
    let flat: Vec<Vec<f64>> = raw.demos.iter().map(Demo::pos_flat).collect();
    let refs: Vec<&[f64]> = flat.iter().map(Vec::as_slice).collect();
    let pre = baselines::official_lasa_preprocessing(&refs, 2, raw.dt, &Default::default())
        .with_context(|| format!("official preprocessing of shape {}", raw.shape))?;
    let demos = pre
        .positions
        .iter()
        .zip(&pre.velocities)
        .map(|(p, v)| {
            let (pos, vel) = (pairs(p), pairs(v));
            let mut acc: Vec<[f64; 2]> = vel
                .windows(2)
                .map(|w| [(w[1][0] - w[0][0]) / pre.dt, (w[1][1] - w[0][1]) / pre.dt])
                .collect();
            acc.push([0.0, 0.0]);
            let t = (0..pos.len()).map(|k| k as f64 * pre.dt).collect();
            Demo {
                pos,
                vel,
                acc,
                t,
                dt: pre.dt,
            }
        })
        .collect();
    let goal = pre.goal();
    Ok(BenchShape {
        shape: raw.shape,
        data: ShapeData {
            shape: raw.shape,
            dt: pre.dt,
            demos,
        },
        goal: [goal[0], goal[1]],
        model_frame: None,
    })
}

/// Row-major 2-D samples as points.
fn pairs(flat: &[f64]) -> Vec<[f64; 2]> {
    flat.chunks_exact(2).map(|c| [c[0], c[1]]).collect()
}

/// One job: one method trained on one shape under one protocol with one seed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Job {
    /// Its protocol.
    pub protocol: Protocol,
    /// Its method.
    pub method: MethodKind,
    /// Its shape.
    pub shape: Shape,
    /// Its seed.
    pub seed: u64,
}

impl Job {
    /// The job's name, which is also its trial file's stem:
    /// `reproduction-ode-Sshape-seed0`.
    pub fn name(&self) -> String {
        format!(
            "{}-{}-{}-seed{}",
            self.protocol.name(),
            self.method.name(),
            self.shape.name(),
            self.seed
        )
    }
}

/// The settings of every method.
#[derive(Debug, Clone, PartialEq)]
pub struct CompareSettings {
    /// The ODE method.
    pub ode: TrainSettings,
    /// SDS-EF's training data: this many evenly spaced pairs per demonstration (the release's
    /// ×4 downsampling of LASA leaves about 250).
    pub sdsef_points_per_demo: usize,
    /// SDS-EF (its `seed` is replaced by the trial's seed).
    pub sdsef: SdsEfConfig,
    /// SDS-EF at the release's strength: its data density and schedule.
    pub sdsef_release: SdsEfRelease,
    /// DMP.
    pub dmp: DmpConfig,
}

/// SDS-EF as its release trains on LASA: ≈ 250 pairs per demonstration (its ×4
/// downsampling) and up to 5 000 Adam steps at lr 1e-4 with patience 250
/// ([`SdsEfConfig::default`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SdsEfRelease {
    /// Evenly spaced training pairs per demonstration, at most: demonstrations that all have
    /// no more samples than this (the release's own preprocessing leaves about 235) train on
    /// every sample, as the release does ([`SdsEfRelease::training_data`]).
    pub points_per_demo: usize,
    /// Model and schedule (its `seed` is replaced by the trial's seed).
    pub config: SdsEfConfig,
}

impl SdsEfRelease {
    /// The demonstrations the release trains on: all of `train` when no demonstration is
    /// longer than `points_per_demo`, else `points_per_demo` evenly spaced samples of each.
    ///
    /// # Errors
    /// Demonstrations of which some are longer than `points_per_demo` and some shorter.
    pub fn training_data(&self, train: &ShapeData) -> Result<ShapeData, lasa_data::LasaError> {
        if train.demos.iter().all(|d| d.len() <= self.points_per_demo) {
            Ok(train.clone())
        } else {
            train.subsample_to(self.points_per_demo)
        }
    }
}

impl Default for SdsEfRelease {
    fn default() -> Self {
        Self {
            points_per_demo: 250,
            config: SdsEfConfig::default(),
        }
    }
}

/// The DMP forcing-term scaling of re-targeted rollouts by its command-line name (the
/// `baselines` crate's [`DmpScaling`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum DmpScalingName {
    /// [`DmpScaling::PerAxis`]: Ijspeert et al.'s k = (g − y₀) / (g_demo − y₀,demo) per axis.
    PerAxis,
    /// [`DmpScaling::Unscaled`]: k = 1, only the spring's goal moves.
    Unscaled,
}

impl Named for DmpScalingName {
    const KIND: &'static str = "DMP scaling";
}

impl From<DmpScalingName> for DmpScaling {
    fn from(name: DmpScalingName) -> Self {
        match name {
            DmpScalingName::PerAxis => DmpScaling::PerAxis,
            DmpScalingName::Unscaled => DmpScaling::Unscaled,
        }
    }
}

/// Trains `method` on `shape` under `protocol` with `seed` and scores its rollouts. `stop` is
/// polled between the training steps of the ODE method and SDS-EF; true stops the training
/// and the job is an error (a stopped training is not a finished trial).
///
/// # Errors
/// Invalid settings or data, divergent training, an interrupted ODE or SDS-EF training, a
/// failed rollout or metric.
pub fn run_method(
    bench: &BenchShape,
    method: MethodKind,
    protocol: Protocol,
    seed: u64,
    settings: &CompareSettings,
    stop: &(dyn Fn() -> bool + Sync),
) -> Result<MethodRun> {
    let (train, eval) = protocol.split(&bench.data)?;
    let eval_demos: Vec<usize> = match protocol {
        Protocol::Reproduction => (0..eval.demos.len()).collect(),
        Protocol::Generalisation => (GENERALISATION_TRAIN..bench.data.demos.len()).collect(),
    };
    let input = FitInput {
        train: &train,
        eval: &eval,
        goal: &bench.goal,
        protocol,
        seed,
        settings,
        stop,
    };
    let fitted = method.fit_and_roll_out(&input)?;
    let per_demo = eval
        .demos
        .iter()
        .zip(&fitted.repros)
        .map(|(d, r)| DemoMetrics::score(&d.pos, r))
        .collect::<Result<Vec<_>>>()?;
    Ok(MethodRun {
        eval_demos,
        mean: DemoMetrics::mean(&per_demo),
        per_demo,
        fit_seconds: fitted.fit_seconds,
        final_loss: fitted.final_loss,
        nonfinite_at: fitted.nonfinite_at,
        restarts: fitted.restarts,
        monitor_history: fitted.monitor_history,
        repros: fitted.repros,
        model: fitted.model,
    })
}

/// What a method is fitted on and rolled out from ([`run_method`]).
struct FitInput<'a> {
    /// The training demonstrations.
    train: &'a ShapeData,
    /// The scored demonstrations: one rollout from each one's start, with its dt and length.
    eval: &'a ShapeData,
    /// The equilibrium x*.
    goal: &'a [f64; 2],
    /// The protocol (DMP picks its rolled-out DMP by it).
    protocol: Protocol,
    /// The trial's seed.
    seed: u64,
    /// The settings of every method.
    settings: &'a CompareSettings,
    /// Polled between training steps: true stops the training.
    stop: &'a (dyn Fn() -> bool + Sync),
}

impl FitInput<'_> {
    /// The training loops' callback verdict: break when `stop` says so.
    fn poll(&self) -> ControlFlow<()> {
        if (self.stop)() {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    }
}

/// A fitted method's rollouts and what its fit reported ([`MethodRun`] has the same fields).
#[derive(Debug, Default)]
struct Fitted {
    /// One rollout per scored demonstration.
    repros: Vec<Vec<[f64; 2]>>,
    /// Loss of the returned parameters, if the method has one.
    final_loss: Option<f64>,
    /// Fitting wall-clock seconds, rollouts excluded.
    fit_seconds: f64,
    /// SDS-EF: the step of a non-finite loss.
    nonfinite_at: Option<usize>,
    /// ODE method: attempts before the kept one.
    restarts: usize,
    /// ODE method: the monitored criterion of the kept attempt.
    monitor_history: Vec<(usize, f64)>,
    /// ODE method: the trained system.
    model: Option<DiffeoDs>,
}

impl MethodKind {
    /// Fits this method on `input.train` and rolls it out from the starts of `input.eval`.
    fn fit_and_roll_out(self, input: &FitInput<'_>) -> Result<Fitted> {
        match self {
            MethodKind::Ode => fit_ode(input),
            MethodKind::SdsEfRelease => fit_sdsef(input, true),
            MethodKind::SdsEf => fit_sdsef(input, false),
            MethodKind::Dmp => fit_dmp(input),
        }
    }
}

/// The ODE method: `settings.ode` with the trial's seed, Euler rollouts of the learnt field.
fn fit_ode(input: &FitInput<'_>) -> Result<Fitted> {
    let started = Instant::now();
    let mut ode = input.settings.ode.clone();
    ode.seed = input.seed;
    let sets = pipeline::training_sets(input.train, &ode)?;
    let (ds, report) = pipeline::train_ds(&sets, input.goal, &ode, |_, _| input.poll())?;
    // A stopped training is not a finished trial: scoring and saving it would let a
    // resumed benchmark reuse a model trained for fewer steps than its settings say.
    if report.interrupted() {
        return Err(Interrupted {
            done: report.iterations_run,
            total: ode.optimiser.iterations,
            unit: "steps",
        }
        .into());
    }
    let fit_seconds = started.elapsed().as_secs_f64();
    let repros = input
        .eval
        .demos
        .iter()
        .map(|d| pipeline::rollout_2d(&ds, d.pos[0], d.dt, d.pos.len() - 1))
        .collect::<Result<Vec<_>>>()?;
    Ok(Fitted {
        repros,
        final_loss: Some(report.final_loss),
        fit_seconds,
        restarts: report.kept_attempt,
        monitor_history: report.history,
        model: Some(ds),
        ..Fitted::default()
    })
}

/// SDS-EF at the release's strength (`release`) or with the `--sdsef-*` settings, trained on
/// all training pairs as one demonstration.
fn fit_sdsef(input: &FitInput<'_>, release: bool) -> Result<Fitted> {
    let started = Instant::now();
    let (settings, train) = (input.settings, input.train);
    let (own, data) = if release {
        (
            settings.sdsef_release.config,
            settings.sdsef_release.training_data(train)?,
        )
    } else {
        (
            settings.sdsef,
            train.subsample_to(settings.sdsef_points_per_demo)?,
        )
    };
    let (xs, vs) = data.training_pairs_flat();
    let demos = [Demonstration::new(&xs, &vs, train.dt)];
    let config = SdsEfConfig {
        seed: input.seed,
        ..own
    };
    let (model, report) = baselines::fit_sdsef(&demos, 2, input.goal, &config, |_| input.poll())
        .context("training SDS-EF")?;
    // As for the ODE method: a stopped fit is not saved as a finished trial.
    if report.interrupted() {
        return Err(Interrupted {
            done: report.iterations_run,
            total: config.epochs,
            unit: "epochs",
        }
        .into());
    }
    let fit_seconds = started.elapsed().as_secs_f64();
    let repros = input
        .eval
        .demos
        .iter()
        .map(|d| Ok(pairs(&model.rollout(&d.pos[0], d.dt, d.pos.len() - 1)?)))
        .collect::<Result<Vec<_>>>()?;
    Ok(Fitted {
        repros,
        final_loss: Some(report.final_loss),
        fit_seconds,
        nonfinite_at: (report.termination == TerminationReason::NonFinite)
            .then_some(report.history.len()),
        ..Fitted::default()
    })
}

/// DMP: one per training demonstration at full resolution; under reproduction each scored
/// demonstration rolls out its own, under generalisation the one whose start is nearest.
fn fit_dmp(input: &FitInput<'_>) -> Result<Fitted> {
    let started = Instant::now();
    let flat: Vec<(Vec<f64>, Vec<f64>)> = input
        .train
        .demos
        .iter()
        .map(|d| (d.pos_flat(), d.vel_flat()))
        .collect();
    let demos: Vec<Demonstration<'_>> = flat
        .iter()
        .zip(&input.train.demos)
        .map(|((p, v), d)| Demonstration::new(p, v, d.dt))
        .collect();
    let set = baselines::fit_dmps(&demos, 2, &input.settings.dmp).context("fitting DMPs")?;
    let fit_seconds = started.elapsed().as_secs_f64();
    let repros = input
        .eval
        .demos
        .iter()
        .enumerate()
        .map(|(n, d)| {
            let (start, steps) = (&d.pos[0], d.pos.len() - 1);
            let path = match input.protocol {
                // Each demonstration's own DMP.
                Protocol::Reproduction => set.dmps()[n].rollout(start, d.dt, steps)?,
                // The DMP whose start is nearest, re-targeted to this start.
                Protocol::Generalisation => set.rollout(start, d.dt, steps)?,
            };
            Ok(pairs(&path))
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(Fitted {
        repros,
        fit_seconds,
        ..Fitted::default()
    })
}
