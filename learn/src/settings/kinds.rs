//! The settings that take a name from a closed list, and the names of the other crates' types
//! that settings give by name (the activation, the Runge–Kutta method).

use clap::ValueEnum;
use diffeo_ds::neural_field::{Activation, UnknownActivation};
use diffeo_ds::ode_solvers::{Method, UnknownMethod};

use crate::names::{ByName, Named};

/// The network shape of `network.architecture` (its layers and width are separate settings).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ArchitectureKind {
    /// A multilayer perceptron (alias `fc`).
    #[value(alias = "fc")]
    Mlp,
    /// Residual blocks.
    Resnet,
    /// Residual blocks with layer normalisation (alias `resnet_ln`).
    #[value(alias = "resnet_ln")]
    ResnetLn,
}

impl Named for ArchitectureKind {
    const KIND: &'static str = "architecture";
}

/// How the pairs of each Adam step are chosen (`data.sampling`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Sampling {
    /// A fresh stratified draw of `data.points_per_demo` pairs per demonstration every step.
    Stratified,
    /// `points_per_demo` evenly spaced pairs chosen once, in minibatches of `data.batch_size`.
    Fixed,
}

impl Named for Sampling {
    const KIND: &'static str = "sampling";
}

/// The learning-rate schedule (`optimiser.schedule`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Schedule {
    /// The base rate throughout.
    Constant,
    /// Cosine decay to `optimiser.final_lr_fraction` of the base rate.
    Cosine,
}

impl Named for Schedule {
    const KIND: &'static str = "schedule";
}

/// What keeps the best parameters (`monitor.criterion`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum MonitorKind {
    /// The MSE of Euler rollouts from the training demonstrations' starts.
    Rollout,
    /// The swept error area of the same rollouts (2-D).
    RolloutArea,
    /// The rollouts' MSE for the system's closed-form solution from the same starts: no
    /// time-stepping error, a fraction of the cost.
    Solution,
    /// The velocity loss on a fixed subset of
    /// [`MONITOR_POINTS_PER_DEMO`](super::MONITOR_POINTS_PER_DEMO) pairs per demonstration.
    Loss,
}

impl Named for MonitorKind {
    const KIND: &'static str = "monitor";
}

/// The scalar type of the training tape (`optimiser.precision`): `diffeo_ds::Precision`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PrecisionKind {
    /// f64 throughout (what a learned speed needs).
    F64,
    /// The loss and gradient's solves in f32, the default (parameters, Adam, evaluation and
    /// the model stay f64); not with a learned speed.
    F32,
}

impl Named for PrecisionKind {
    const KIND: &'static str = "precision";
}

/// How the attempts of a run are compared (`attempts.select_by`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum AttemptSelection {
    /// The MSE of Euler rollouts from the training demonstrations' starts.
    Rollout,
    /// The swept error area of the same rollouts (2-D).
    RolloutArea,
}

impl Named for AttemptSelection {
    const KIND: &'static str = "select_by";
}

/// The activation by its crate's names (`tanh`, …, `swish`; `silu` for `swish`; any case).
impl ByName for Activation {
    type Err = UnknownActivation;

    fn canonical_name(&self) -> String {
        self.name().to_owned()
    }

    fn parse_name(text: &str) -> Result<Self, UnknownActivation> {
        text.parse()
    }
}

/// The Runge–Kutta method by its torchdiffeq names and aliases (`rk4`, `rk4-38`, `dopri5`, …).
impl ByName for Method {
    type Err = UnknownMethod;

    fn canonical_name(&self) -> String {
        self.name().to_owned()
    }

    fn parse_name(text: &str) -> Result<Self, UnknownMethod> {
        text.parse()
    }
}
