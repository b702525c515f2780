//! Every training hyperparameter in one place: [`TrainSettings`], read from TOML, overridden by
//! flags, written beside the model as `config.toml`.
//!
//! The defaults below are the tuned defaults of `odemorph train` (see [`TrainSettings::default`]).

use std::path::Path;

use anyhow::{Context, Result, bail};
use clap::ValueEnum;
use diffeo_ds::neural_field::{
    Activation, Architecture, Init, Network, NetworkSpec, UnknownActivation,
};
use diffeo_ds::ode_solvers::{Method, UnknownMethod};
use diffeo_ds::{
    DiffeoDs, Flow, Integration, LatentDynamics, LrSchedule, Minibatch, Monitor, TrainConfig,
    TrajectoryLoss,
};
use serde::{Deserialize, Serialize};

use crate::names::{self, ByName, NameParser, Named};

/// Pairs per demonstration in the fixed subset the `loss` monitor evaluates.
pub const MONITOR_POINTS_PER_DEMO: usize = 100;

/// The network shape of `architecture` (its layers and width are separate settings).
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

/// How the pairs of each Adam step are chosen (`sampling`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Sampling {
    /// A fresh stratified draw of `points_per_demo` pairs per demonstration every step.
    Stratified,
    /// `points_per_demo` evenly spaced pairs chosen once, in minibatches of `batch_size`.
    Fixed,
}

impl Named for Sampling {
    const KIND: &'static str = "sampling";
}

/// The learning-rate schedule (`schedule`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Schedule {
    /// The base rate throughout.
    Constant,
    /// Cosine decay to `final_lr_fraction` of the base rate.
    Cosine,
}

impl Named for Schedule {
    const KIND: &'static str = "schedule";
}

/// What keeps the best parameters (`monitor`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum MonitorKind {
    /// The MSE of Euler rollouts from the training demonstrations' starts.
    Rollout,
    /// The swept error area of the same rollouts (2-D).
    RolloutArea,
    /// The rollouts' MSE for the system's closed-form solution from the same starts: no
    /// time-stepping error, a fraction of the cost.
    Solution,
    /// The velocity loss on a fixed subset of [`MONITOR_POINTS_PER_DEMO`] pairs per
    /// demonstration.
    Loss,
}

impl Named for MonitorKind {
    const KIND: &'static str = "monitor";
}

/// How the attempts of a run are compared (`select_by`).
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

/// All hyperparameters of one training run. Unknown keys in a config file are an error that
/// names the valid keys. A named setting is held as its value and saved under its canonical
/// name ([`names::by_name`]); an alias reads as the value it names, an unknown name is an
/// error listing the valid ones.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainSettings {
    /// Network shape of the velocity field v(t, x): `mlp`, `resnet` or `resnet-ln`.
    #[serde(with = "names::by_name")]
    pub architecture: ArchitectureKind,
    /// Hidden layers (MLP) or residual blocks (ResNet).
    pub layers: usize,
    /// Units per hidden layer.
    pub width: usize,
    /// Hidden activation (`tanh`, `softplus`, `sigmoid`, `elu`, `sin`, `swish`).
    #[serde(with = "names::by_name")]
    pub activation: Activation,
    /// Runge–Kutta method of the flow (torchdiffeq names: `rk4`, `dopri5`, …); fixed steps.
    #[serde(with = "names::by_name")]
    pub method: Method,
    /// Steps of the flow over t ∈ [0, 1].
    pub steps: usize,
    /// Adam steps.
    pub iterations: usize,
    /// Base learning rate (cosine decay to `final_lr_fraction` of it).
    pub learning_rate: f64,
    /// Learning rate at the last iteration, as a fraction of the base rate.
    pub final_lr_fraction: f64,
    /// How the pairs of each Adam step are chosen: `stratified` (a fresh draw of
    /// `points_per_demo` pairs from every demonstration's samples each step, at a stride with
    /// a random offset) or `fixed` (`points_per_demo` evenly spaced pairs chosen once, with
    /// `batch_size` minibatches of them).
    #[serde(with = "names::by_name")]
    pub sampling: Sampling,
    /// Training points per demonstration and step (`stratified`) or in all (`fixed`).
    pub points_per_demo: usize,
    /// Minibatch size of the `fixed` sampling (0 = all its pairs every step).
    pub batch_size: usize,
    /// Learning-rate schedule: `constant` or `cosine` (decay to `final_lr_fraction`).
    #[serde(with = "names::by_name")]
    pub schedule: Schedule,
    /// What keeps the best parameters: `rollout` (the MSE of the evaluation's Euler rollouts
    /// from the training demonstrations' starts, every `eval_every` steps), `rollout-area`
    /// (the swept error area of the same rollouts), `solution` (the same MSE for the system's
    /// closed-form solution from the same starts, without the time stepper and far cheaper)
    /// or `loss` (the velocity loss on a fixed subset of 100 pairs per demonstration).
    #[serde(with = "names::by_name")]
    pub monitor: MonitorKind,
    /// Wall-clock budget of the training in seconds (0 = none: `iterations` decides).
    pub budget_seconds: f64,
    /// Threads of the run: `train` gives rayon this many workers. With one attempt the
    /// gradient is split into this many shards (results are bit-for-bit reproducible for a
    /// given value); with several, up to this many attempts train side by side, each on one
    /// thread, and the result is that of `threads = 1` whatever the value.
    pub threads: usize,
    /// Gradient-norm clip (0 = none).
    pub grad_clip: f64,
    /// Adam's decoupled weight decay.
    pub weight_decay: f64,
    /// Evaluate the full loss every this many steps and keep the best parameters.
    pub eval_every: usize,
    /// Start from the identity flow (zero output layer) instead of a random field.
    pub zero_init: bool,
    /// Pin the flow at the target, v(t, x) = N(x, t) − N(x*, t), so that φ_t(x*) = x* and
    /// y* = x*; otherwise the latent target is shifted to y* = φ_1⁻¹(x*).
    pub pinned: bool,
    /// Weight of the trajectory term added to the velocity loss (0 = velocity loss only): the
    /// squared error of the system's closed-form solution from each training demonstration's
    /// start against the demonstration (`diffeo_ds::trajectory_loss`).
    pub trajectory_weight: f64,
    /// Times per demonstration and step at which the trajectory term compares (stratified).
    pub trajectory_points_per_demo: usize,
    /// Matching window of the trajectory term in samples: each predicted point is compared
    /// with the nearest demonstration sample within this many of its time (0 = the sample at
    /// that time; see `diffeo_ds::TrajectoryLoss`). Left out of the saved file when 0.
    #[serde(skip_serializing_if = "is_zero")]
    pub trajectory_window: usize,
    /// Weight of the trajectory term's path part relative to its index-aligned part (0 = none;
    /// both are scaled by `trajectory_weight`): the squared distance from each predicted point
    /// to the nearest sample anywhere along its demonstration. A file without
    /// the key (saved before it existed, when the part was absent) takes the default.
    pub trajectory_path_weight: f64,
    /// Gain k of the latent system ẏ = −k (y − y*), k > 0: the rate at which every motion
    /// decays into the target (Df(x*) = −k I with the pinned flow). Left out of the saved
    /// file at 1.
    #[serde(skip_serializing_if = "is_one")]
    pub latent_gain: f64,
    /// Polyak averaging factor β of the parameters (0 = none): the monitor scores, and
    /// training keeps, the moving average θ̄ ← β θ̄ + (1 − β) θ of the steps' parameters.
    /// Left out of the saved file when 0.
    #[serde(skip_serializing_if = "is_zero_f64")]
    pub average: f64,
    /// Restarts from a new seed (at most) when training collapses: when the rollout error on
    /// the training demonstrations exceeds `collapse_fraction` × their mean squared distance
    /// from the target. Of all attempts, the one that scores best by `select_by` is kept.
    pub restarts: usize,
    /// The collapse threshold of `restarts`, as a fraction of the demonstrations' spread.
    pub collapse_fraction: f64,
    /// Seeds trained per run, at least 1 (3 by default): attempt i starts from seed
    /// `seed + i · 1000003`, and the attempt whose rollouts from the training demonstrations
    /// score best by `select_by` is kept; restarts on collapse come after these. Each attempt
    /// costs a full training. Left out of the saved file at 1, and a file without the key
    /// (saved before attempts existed) means 1.
    #[serde(default = "one_attempt", skip_serializing_if = "is_one_usize")]
    pub attempts: usize,
    /// How attempts are compared: `rollout` (the rollouts' MSE) or `rollout-area` (their swept
    /// error area; 2-D only; the default). Left out of the saved file at `rollout`, and a file
    /// without the key means `rollout`.
    #[serde(
        with = "names::by_name",
        default = "select_by_rollout",
        skip_serializing_if = "is_rollout"
    )]
    pub select_by: AttemptSelection,
    /// Successive halving over the attempts: every attempt trains this many Adam steps, and
    /// only the one that then scores best by `select_by` (by its best parameters so far)
    /// trains the rest of `iterations`; the kept model is the one a run of that attempt's seed
    /// alone gives. 0 (or at least `iterations`) trains every attempt fully. Left out of the
    /// saved file when 0, and a file without the key (saved before halving existed) means 0.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub select_after: usize,
    /// Hidden layers of a learned speed s(x) = exp(σ(x)) multiplying f, σ an MLP with the
    /// field's activation (0 = no learned speed; needs `trajectory_weight = 0`). Left out of
    /// the saved file when 0.
    #[serde(skip_serializing_if = "is_zero")]
    pub speed_layers: usize,
    /// Units per hidden layer of the speed MLP. Left out of the saved file at its default.
    #[serde(skip_serializing_if = "is_default_speed_width")]
    pub speed_width: usize,
    /// Seed of the network initialisation and of the minibatch order.
    pub seed: u64,
}

/// Units per hidden layer of the speed MLP by default.
pub const DEFAULT_SPEED_WIDTH: usize = 32;

fn is_zero(n: &usize) -> bool {
    *n == 0
}

fn is_zero_f64(x: &f64) -> bool {
    *x == 0.0
}

/// Exactly the default 1 (the saved file leaves the key out only then).
fn is_one(x: &f64) -> bool {
    x.to_bits() == 1.0f64.to_bits()
}

fn is_one_usize(n: &usize) -> bool {
    *n == 1
}

/// `attempts` of a file without the key: one, as before attempts existed.
fn one_attempt() -> usize {
    1
}

fn is_rollout(selection: &AttemptSelection) -> bool {
    *selection == AttemptSelection::Rollout
}

/// `select_by` of a file without the key.
fn select_by_rollout() -> AttemptSelection {
    AttemptSelection::Rollout
}

fn is_default_speed_width(n: &usize) -> bool {
    *n == DEFAULT_SPEED_WIDTH
}

impl Default for TrainSettings {
    /// The defaults (docs/benchmark.md says how they were chosen).
    fn default() -> Self {
        Self {
            architecture: ArchitectureKind::Mlp,
            layers: 3,
            width: 64,
            activation: Activation::Tanh,
            method: Method::Rk4,
            steps: 10,
            iterations: 1200,
            learning_rate: 1e-3,
            final_lr_fraction: 0.05,
            sampling: Sampling::Stratified,
            points_per_demo: 20,
            batch_size: 0,
            schedule: Schedule::Constant,
            monitor: MonitorKind::Rollout,
            budget_seconds: 0.0,
            threads: 2,
            grad_clip: 10.0,
            weight_decay: 0.0,
            eval_every: 100,
            zero_init: false,
            pinned: true,
            trajectory_weight: 1.0,
            trajectory_points_per_demo: 20,
            trajectory_window: 0,
            trajectory_path_weight: 1.0,
            latent_gain: 1.0,
            average: 0.0,
            restarts: 0,
            collapse_fraction: 0.1,
            attempts: 3,
            select_by: AttemptSelection::RolloutArea,
            select_after: 0,
            speed_layers: 0,
            speed_width: DEFAULT_SPEED_WIDTH,
            seed: 0,
        }
    }
}

/// Command-line overrides of [`TrainSettings`]; each given flag replaces the file's value.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct TrainFlags {
    /// TOML file with training settings (keys as in the saved config.toml).
    #[arg(long)]
    pub config: Option<std::path::PathBuf>,
    /// Number of Adam steps.
    #[arg(long)]
    pub iters: Option<usize>,
    /// Base learning rate.
    #[arg(long, allow_negative_numbers = true)]
    pub lr: Option<f64>,
    /// Hidden layers / residual blocks.
    #[arg(long)]
    pub layers: Option<usize>,
    /// Units per hidden layer.
    #[arg(long)]
    pub width: Option<usize>,
    /// Hidden activation: tanh, softplus, sigmoid, elu, sin, swish (or silu).
    #[arg(long, value_parser = names::parse_by_name::<Activation>)]
    pub activation: Option<Activation>,
    /// Architecture: mlp, resnet, resnet-ln.
    #[arg(long, value_parser = NameParser::<ArchitectureKind>::new())]
    pub architecture: Option<ArchitectureKind>,
    /// Runge–Kutta method of the flow, run with --steps fixed steps: rk4 (Kutta's 3/8 rule, as
    /// torchdiffeq's `rk4`; alias rk4-38), rk4-classic (the classic RK4), euler, midpoint, heun2,
    /// heun3, ….
    #[arg(long, value_parser = names::parse_by_name::<Method>)]
    pub method: Option<Method>,
    /// Flow steps over [0, 1].
    #[arg(long)]
    pub steps: Option<usize>,
    /// Training points per demonstration.
    #[arg(long)]
    pub points_per_demo: Option<usize>,
    /// Minibatch size (0 = full batch).
    #[arg(long)]
    pub batch_size: Option<usize>,
    /// Seed of initialisation and minibatching.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Pair sampling: stratified (fresh draw per step) or fixed.
    #[arg(long, value_parser = NameParser::<Sampling>::new())]
    pub sampling: Option<Sampling>,
    /// Learning-rate schedule: constant or cosine.
    #[arg(long, value_parser = NameParser::<Schedule>::new())]
    pub schedule: Option<Schedule>,
    /// What selects the kept parameters: rollout, rollout-area or loss.
    #[arg(long, value_parser = NameParser::<MonitorKind>::new())]
    pub monitor: Option<MonitorKind>,
    /// Wall-clock training budget, e.g. `90s`, `2m` or `90` (seconds); 0 = none.
    #[arg(long, allow_negative_numbers = true, value_parser = parse_seconds)]
    pub budget: Option<f64>,
    /// Threads of the run: the gradient's shards with one attempt; attempts side by side,
    /// one thread each, with several.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Gradient-norm clip (0 = none).
    #[arg(long, allow_negative_numbers = true)]
    pub grad_clip: Option<f64>,
    /// Evaluate the monitor every this many steps.
    #[arg(long)]
    pub eval_every: Option<usize>,
    /// Pin the flow at the target (true) or shift the latent target (false).
    #[arg(long)]
    pub pinned: Option<bool>,
    /// Weight of the trajectory term (0 = velocity loss only).
    #[arg(long)]
    pub trajectory_weight: Option<f64>,
    /// Times per demonstration and step of the trajectory term.
    #[arg(long)]
    pub trajectory_points: Option<usize>,
    /// Matching window of the trajectory term in samples (0 = index-aligned).
    #[arg(long)]
    pub trajectory_window: Option<usize>,
    /// Weight of the trajectory term's path part (0 = none).
    #[arg(long)]
    pub trajectory_path_weight: Option<f64>,
    /// Gain k of the latent system ẏ = −k (y − y*).
    #[arg(long)]
    pub latent_gain: Option<f64>,
    /// Polyak averaging factor of the parameters, e.g. 0.99 (0 = none).
    #[arg(long)]
    pub average: Option<f64>,
    /// Restarts from a new seed when training collapses.
    #[arg(long)]
    pub restarts: Option<usize>,
    /// Seeds trained per run; the one whose training rollouts score best is kept.
    #[arg(long)]
    pub attempts: Option<usize>,
    /// How attempts are compared: `rollout` (MSE) or `rollout-area` (swept error area).
    #[arg(long, value_parser = NameParser::<AttemptSelection>::new())]
    pub select_by: Option<AttemptSelection>,
    /// Adam steps every attempt trains before only the best goes on (0 = all train fully).
    #[arg(long)]
    pub select_after: Option<usize>,
    /// Hidden layers of a learned speed s(x) = exp(σ(x)) (0 = none; needs
    /// --trajectory-weight 0).
    #[arg(long)]
    pub speed_layers: Option<usize>,
    /// Units per hidden layer of the learned speed.
    #[arg(long)]
    pub speed_width: Option<usize>,
}

/// Parses a duration in seconds: `90`, `90s`, `1.5m` or `2h`.
///
/// # Errors
/// Text that is not a non-negative number with an optional unit.
pub fn parse_seconds(text: &str) -> Result<f64, String> {
    let t = text.trim();
    let (num, unit) = match t.char_indices().find(|(_, c)| c.is_ascii_alphabetic()) {
        Some((i, _)) => t.split_at(i),
        None => (t, "s"),
    };
    let factor = match unit {
        "s" => 1.0,
        "m" | "min" => 60.0,
        "h" => 3600.0,
        other => return Err(format!("unknown time unit `{other}` (use s, m or h)")),
    };
    match num.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(v * factor),
        _ => Err(format!("`{text}` is not a duration such as 90s or 2m")),
    }
}

impl TrainFlags {
    /// The effective settings: defaults, then the config file, then the flags.
    ///
    /// # Errors
    /// An unreadable or invalid config file; invalid values.
    pub fn resolve(&self) -> Result<TrainSettings> {
        let mut s = match &self.config {
            Some(path) => TrainSettings::from_file(path)?,
            None => TrainSettings::default(),
        };
        macro_rules! set {
            ($flag:ident => $field:ident) => {
                if let Some(v) = &self.$flag {
                    s.$field = v.clone();
                }
            };
        }
        set!(iters => iterations);
        set!(lr => learning_rate);
        set!(layers => layers);
        set!(width => width);
        set!(activation => activation);
        set!(architecture => architecture);
        set!(method => method);
        set!(steps => steps);
        set!(points_per_demo => points_per_demo);
        set!(batch_size => batch_size);
        set!(seed => seed);
        set!(sampling => sampling);
        set!(schedule => schedule);
        set!(monitor => monitor);
        set!(budget => budget_seconds);
        set!(threads => threads);
        set!(grad_clip => grad_clip);
        set!(eval_every => eval_every);
        set!(pinned => pinned);
        set!(trajectory_weight => trajectory_weight);
        set!(trajectory_points => trajectory_points_per_demo);
        set!(trajectory_window => trajectory_window);
        set!(trajectory_path_weight => trajectory_path_weight);
        set!(latent_gain => latent_gain);
        set!(average => average);
        set!(restarts => restarts);
        set!(attempts => attempts);
        set!(select_by => select_by);
        set!(select_after => select_after);
        set!(speed_layers => speed_layers);
        set!(speed_width => speed_width);
        s.validate()?;
        Ok(s)
    }
}

impl TrainSettings {
    /// Reads settings from a TOML file (missing keys take the defaults).
    ///
    /// # Errors
    /// An unreadable file, TOML syntax errors, unknown keys (the message lists the valid
    /// ones), wrongly typed or invalid values.
    pub fn from_file(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read config file {}", path.display()))?;
        Self::from_toml(&text).with_context(|| format!("config file {}", path.display()))
    }

    /// Parses settings from TOML text.
    ///
    /// # Errors
    /// As [`TrainSettings::from_file`].
    pub fn from_toml(text: &str) -> Result<Self> {
        let s: Self = toml::from_str(text).map_err(|e| {
            let msg = e.message().trim().replace('\n', " ");
            match e.span() {
                Some(sp) => {
                    let start = sp.start.min(text.len());
                    let l = text[..start].matches('\n').count();
                    let src = text.lines().nth(l).unwrap_or("").trim();
                    anyhow::anyhow!("line {}: {msg} (in `{src}`)", l + 1)
                }
                None => anyhow::anyhow!("{msg}"),
            }
        })?;
        s.validate()?;
        Ok(s)
    }

    /// The defaults with the given keys replaced, as from a `config.toml` holding only them
    /// (the Python package's `**settings`).
    ///
    /// # Errors
    /// Unknown keys (the message lists the valid ones), wrongly typed or invalid values.
    pub fn with_overrides(overrides: serde_json::Map<String, serde_json::Value>) -> Result<Self> {
        let mut all = match serde_json::to_value(Self::default())? {
            serde_json::Value::Object(map) => map,
            _ => bail!("settings serialise as a table"),
        };
        all.extend(overrides);
        let s: Self = serde_json::from_value(serde_json::Value::Object(all))
            .map_err(|e| anyhow::anyhow!("settings: {e}"))?;
        s.validate()?;
        Ok(s)
    }

    /// The settings as TOML (what `config.toml` holds).
    ///
    /// # Panics
    /// Never for these plain fields (names, numbers and booleans serialise without fail).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("plain settings serialise")
    }

    /// Checks every value (a named setting is valid by its type: an unknown name is an error
    /// when it is read).
    ///
    /// # Errors
    /// The first invalid value, naming the valid range.
    pub fn validate(&self) -> Result<()> {
        if self.layers == 0 || self.width == 0 {
            bail!("layers and width must be at least 1");
        }
        if self.steps == 0 {
            bail!("steps must be at least 1");
        }
        if self.points_per_demo < 2 || self.points_per_demo > 1000 {
            bail!(
                "points_per_demo must be in 2..=1000 (LASA demos have 1000 samples), got {}",
                self.points_per_demo
            );
        }
        if !(self.learning_rate.is_finite() && self.learning_rate > 0.0) {
            bail!(
                "learning_rate (--lr) must be a finite number > 0, e.g. 1e-3; got {}",
                self.learning_rate
            );
        }
        if !(self.final_lr_fraction.is_finite() && (0.0..=1.0).contains(&self.final_lr_fraction)) {
            bail!(
                "final_lr_fraction must be in [0, 1], got {}",
                self.final_lr_fraction
            );
        }
        if !(self.grad_clip.is_finite() && self.grad_clip >= 0.0) {
            bail!(
                "grad_clip must be ≥ 0 (0 = no clipping), got {}",
                self.grad_clip
            );
        }
        if !(self.weight_decay.is_finite() && self.weight_decay >= 0.0) {
            bail!("weight_decay must be ≥ 0, got {}", self.weight_decay);
        }
        if self.eval_every == 0 {
            bail!("eval_every must be at least 1");
        }
        if !(self.trajectory_weight.is_finite() && self.trajectory_weight >= 0.0) {
            bail!(
                "trajectory_weight must be ≥ 0 (0 = off), got {}",
                self.trajectory_weight
            );
        }
        if !(self.collapse_fraction.is_finite() && self.collapse_fraction > 0.0) {
            bail!(
                "collapse_fraction must be positive, got {}",
                self.collapse_fraction
            );
        }
        if !(self.latent_gain.is_finite() && self.latent_gain > 0.0) {
            bail!("latent_gain must be positive, got {}", self.latent_gain);
        }
        if !(self.average == 0.0 || (self.average > 0.0 && self.average < 1.0)) {
            bail!(
                "average must lie in (0, 1) (0 = none), got {}",
                self.average
            );
        }
        if !(self.trajectory_path_weight.is_finite() && self.trajectory_path_weight >= 0.0) {
            bail!(
                "trajectory_path_weight must be ≥ 0 (0 = none), got {}",
                self.trajectory_path_weight
            );
        }
        if self.trajectory_points_per_demo == 0 {
            bail!("trajectory_points_per_demo must be at least 1");
        }
        if self.speed_width == 0 {
            bail!("speed_width must be at least 1");
        }
        if self.speed_layers > 0 && self.trajectory_weight > 0.0 && self.trajectory_window == 0 {
            bail!(
                "a learned speed (speed_layers = {}) needs trajectory_weight = 0 or a \
                 trajectory_window spanning the demonstrations: with a speed the trajectory \
                 term's closed form holds for the path only, not its timing",
                self.speed_layers
            );
        }
        if self.attempts == 0 {
            bail!("attempts must be at least 1");
        }
        if !(self.budget_seconds.is_finite() && self.budget_seconds >= 0.0) {
            bail!(
                "budget_seconds must be ≥ 0 (0 = none), got {}",
                self.budget_seconds
            );
        }
        if self.threads == 0 {
            bail!("threads must be at least 1");
        }
        Ok(())
    }

    /// The network architecture: `architecture` with `layers` and `width`.
    pub fn network_architecture(&self) -> Architecture {
        let (n, w) = (self.layers, self.width);
        match self.architecture {
            ArchitectureKind::Mlp => Architecture::Mlp {
                hidden_layers: n,
                width: w,
            },
            ArchitectureKind::Resnet => Architecture::ResNet {
                blocks: n,
                width: w,
            },
            ArchitectureKind::ResnetLn => Architecture::ResNetLn {
                blocks: n,
                width: w,
            },
        }
    }

    /// A freshly initialised flow of dimension `dim` with these settings.
    ///
    /// # Errors
    /// Invalid settings.
    pub fn build_flow(&self, target: &[f64]) -> Result<Flow> {
        let dim = target.len();
        let spec = NetworkSpec {
            architecture: self.network_architecture(),
            activation: self.activation,
            input_dim: dim,
            seed: self.seed,
            init: if self.zero_init {
                Init::ZeroField
            } else {
                Init::Default
            },
            spectral_norm: None,
            output_dim: None,
            time_input: true,
        };
        let net = Network::new(spec).context("building the network")?;
        let integration = Integration::Fixed {
            method: self.method,
            steps: self.steps,
        };
        if self.pinned {
            Flow::pinned(net, integration, target.to_vec())
        } else {
            Flow::new(net, integration)
        }
        .context("building the flow")
    }

    /// The system on the flow of [`TrainSettings::build_flow`] with K = `latent_gain` · I, and
    /// with a learned speed when `speed_layers > 0` (its output layer zero: s ≡ 1 at the
    /// start).
    ///
    /// # Errors
    /// As [`TrainSettings::build_flow`]; a failed solve for y*.
    pub fn build_ds(&self, target: &[f64]) -> Result<DiffeoDs> {
        let flow = self.build_flow(target)?;
        let latent = LatentDynamics::isotropic(target.len(), self.latent_gain)?;
        let ds = DiffeoDs::new(flow, latent, target.to_vec())?;
        if self.speed_layers == 0 {
            return Ok(ds);
        }
        let sigma = diffeo_ds::speed_network(
            target.len(),
            self.speed_layers,
            self.speed_width,
            self.activation,
            self.seed,
        )?;
        Ok(ds.with_speed(sigma)?)
    }

    /// The optimiser settings of `diffeo_ds::train`.
    pub fn train_config(&self) -> TrainConfig {
        TrainConfig {
            iterations: self.iterations,
            budget_seconds: (self.budget_seconds > 0.0).then_some(self.budget_seconds),
            learning_rate: self.learning_rate,
            schedule: match self.schedule {
                Schedule::Constant => LrSchedule::Constant,
                Schedule::Cosine => LrSchedule::Cosine {
                    final_fraction: self.final_lr_fraction,
                },
            },
            minibatch: match (self.sampling, self.batch_size) {
                (Sampling::Stratified, _) => Minibatch::Stratified {
                    per_demo: self.points_per_demo,
                },
                (Sampling::Fixed, 0) => Minibatch::Full,
                (Sampling::Fixed, size) => Minibatch::Shuffled { size },
            },
            grad_clip: (self.grad_clip > 0.0).then_some(self.grad_clip),
            weight_decay: self.weight_decay,
            seed: self.seed,
            eval_every: self.eval_every,
            monitor: match self.monitor {
                MonitorKind::Rollout => Monitor::Rollout,
                MonitorKind::RolloutArea => Monitor::RolloutArea,
                MonitorKind::Solution => Monitor::Solution,
                MonitorKind::Loss => Monitor::Loss {
                    points_per_demo: Some(MONITOR_POINTS_PER_DEMO),
                },
            },
            threads: self.threads,
            trajectory: (self.trajectory_weight > 0.0).then_some(TrajectoryLoss {
                weight: self.trajectory_weight,
                points_per_demo: self.trajectory_points_per_demo,
                window: self.trajectory_window,
                path_weight: self.trajectory_path_weight,
            }),
            average: (self.average > 0.0).then_some(self.average),
            ..TrainConfig::default()
        }
    }
}
