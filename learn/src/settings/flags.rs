//! The training flags of `odemorph train` (and of `reach`, `lasa-bench`, …): each flag names
//! the key it sets ([`FLAGS`]), and the flags given become an [`Overrides`] applied to the
//! config file's settings like any other.

use std::path::PathBuf;

use clap::builder::{BoolValueParser, TypedValueParser, ValueParser};
use clap::{Arg, ArgAction, ArgMatches, Args, Command, FromArgMatches};
use diffeo_ds::neural_field::Activation;
use diffeo_ds::ode_solvers::Method;
use serde_json::Value;

use super::keys::{Origin, Overrides};
use super::kinds::{
    ArchitectureKind, AttemptSelection, MonitorKind, PrecisionKind, Sampling, Schedule,
};
use super::{TrainSettings, parse_seconds};
use crate::names::{self, ByName, NameParser, Named};
use anyhow::Result;

/// One flag: its name, the key it sets, its help and the parser of its value.
#[derive(Clone, Copy)]
pub struct Flag {
    /// `--lr` without the dashes.
    pub long: &'static str,
    /// The setting's key ([`super::keys::keys`]).
    pub key: &'static str,
    /// The help line.
    pub help: &'static str,
    parser: fn() -> ValueParser,
    negative: bool,
}

const fn flag(long: &'static str, key: &'static str, help: &'static str) -> Flag {
    Flag {
        long,
        key,
        help,
        parser: count,
        negative: false,
    }
}

impl Flag {
    const fn parsed_by(self, parser: fn() -> ValueParser) -> Self {
        Self { parser, ..self }
    }

    /// Takes negative numbers as values (to reject them with the setting's own message).
    const fn negative(self) -> Self {
        Self {
            negative: true,
            ..self
        }
    }

    fn arg(&self) -> Arg {
        Arg::new(self.key)
            .long(self.long)
            .help(self.help)
            .value_name(self.long.replace('-', "_").to_uppercase())
            .value_parser((self.parser)())
            .allow_negative_numbers(self.negative)
            .action(ArgAction::Set)
    }
}

/// The flags and the keys they set.
pub const FLAGS: [Flag; 32] = [
    flag("iters", "optimiser.iterations", "Number of Adam steps"),
    flag("lr", "optimiser.learning_rate", "Base learning rate")
        .parsed_by(real)
        .negative(),
    flag(
        "layers",
        "network.layers",
        "Hidden layers / residual blocks",
    ),
    flag("width", "network.width", "Units per hidden layer"),
    flag(
        "activation",
        "network.activation",
        "Hidden activation: tanh, softplus, sigmoid, elu, sin, swish (or silu)",
    )
    .parsed_by(by_name::<Activation>),
    flag(
        "architecture",
        "network.architecture",
        "Architecture: mlp, resnet, resnet-ln",
    )
    .parsed_by(named::<ArchitectureKind>),
    flag(
        "method",
        "system.method",
        "Runge–Kutta method of the flow, run with --steps fixed steps: rk4 (Kutta's 3/8 rule, \
         as torchdiffeq's `rk4`; alias rk4-38), rk4-classic (the classic RK4), euler, \
         midpoint, heun2, heun3, …",
    )
    .parsed_by(by_name::<Method>),
    flag("steps", "system.steps", "Flow steps over [0, 1]"),
    flag(
        "points-per-demo",
        "data.points_per_demo",
        "Training points per demonstration",
    ),
    flag(
        "batch-size",
        "data.batch_size",
        "Minibatch size (0 = full batch)",
    ),
    flag("seed", "seed", "Seed of initialisation and minibatching").parsed_by(seed),
    flag(
        "sampling",
        "data.sampling",
        "Pair sampling: stratified (fresh draw per step) or fixed",
    )
    .parsed_by(named::<Sampling>),
    flag(
        "schedule",
        "optimiser.schedule",
        "Learning-rate schedule: constant or cosine",
    )
    .parsed_by(named::<Schedule>),
    flag(
        "monitor",
        "monitor.criterion",
        "What selects the kept parameters: rollout, rollout-area, solution or loss",
    )
    .parsed_by(named::<MonitorKind>),
    flag(
        "budget",
        "optimiser.budget_seconds",
        "Wall-clock training budget, e.g. `90s`, `2m` or `90` (seconds); 0 = none",
    )
    .parsed_by(seconds)
    .negative(),
    flag(
        "threads",
        "threads",
        "Threads of the run: the gradient's shards with one attempt; attempts side by side, \
         one thread each, with several",
    ),
    flag(
        "grad-clip",
        "optimiser.grad_clip",
        "Gradient-norm clip (0 = none)",
    )
    .parsed_by(real)
    .negative(),
    flag(
        "eval-every",
        "monitor.eval_every",
        "Evaluate the monitor every this many steps",
    ),
    flag(
        "pinned",
        "system.pinned",
        "Pin the flow at the target (true) or shift the latent target (false)",
    )
    .parsed_by(boolean),
    flag(
        "trajectory-weight",
        "trajectory.weight",
        "Weight of the trajectory term (0 = velocity loss only)",
    )
    .parsed_by(real),
    flag(
        "trajectory-points",
        "trajectory.points_per_demo",
        "Times per demonstration and step of the trajectory term",
    ),
    flag(
        "trajectory-window",
        "trajectory.window",
        "Matching window of the trajectory term in samples (0 = index-aligned)",
    ),
    flag(
        "trajectory-path-weight",
        "trajectory.path_weight",
        "Weight of the trajectory term's path part (0 = none)",
    )
    .parsed_by(real),
    flag(
        "latent-gain",
        "system.latent_gain",
        "Gain k of the latent system ẏ = −k (y − y*)",
    )
    .parsed_by(real),
    flag(
        "average",
        "optimiser.average",
        "Polyak averaging factor of the parameters, e.g. 0.99 (0 = none)",
    )
    .parsed_by(real),
    flag(
        "restarts",
        "attempts.restarts",
        "Restarts from a new seed when training collapses",
    ),
    flag(
        "attempts",
        "attempts.count",
        "Seeds trained per run; the one whose training rollouts score best is kept",
    ),
    flag(
        "select-by",
        "attempts.select_by",
        "How attempts are compared: `rollout` (MSE) or `rollout-area` (swept error area)",
    )
    .parsed_by(named::<AttemptSelection>),
    flag(
        "select-after",
        "attempts.select_after",
        "Adam steps every attempt trains before only the best goes on (0 = all train fully)",
    ),
    flag(
        "speed-layers",
        "network.speed_layers",
        "Hidden layers of a learned speed s(x) = exp(σ(x)) (0 = none; needs \
         --trajectory-weight 0)",
    ),
    flag(
        "speed-width",
        "network.speed_width",
        "Units per hidden layer of the learned speed",
    ),
    flag(
        "precision",
        "optimiser.precision",
        "Scalar type of the loss and gradient's solves: f64 or f32 (the parameters, Adam and \
         the model stay f64)",
    )
    .parsed_by(named::<PrecisionKind>),
];

/// The id of `--set`.
const SET: &str = "set";

/// Command-line overrides of [`TrainSettings`]: the config file, then each flag given, by
/// its key ([`FLAGS`]), and `--set KEY=VALUE` for any key.
#[derive(Debug, Clone, Default)]
pub struct TrainFlags {
    /// TOML file with training settings (`--config`, as a saved config.toml).
    pub config: Option<PathBuf>,
    /// The settings the flags give.
    pub overrides: Overrides,
}

impl TrainFlags {
    /// The effective settings: defaults, then the config file, then the flags.
    ///
    /// # Errors
    /// An unreadable or invalid config file; invalid values.
    pub fn resolve(&self) -> Result<TrainSettings> {
        let base = match &self.config {
            Some(path) => TrainSettings::from_file(path)?,
            None => TrainSettings::default(),
        };
        base.overridden(&self.overrides)
    }
}

impl Args for TrainFlags {
    fn augment_args(cmd: Command) -> Command {
        cmd.arg(
            Arg::new("config")
                .long("config")
                .value_name("CONFIG")
                .help("TOML file with training settings (as a saved config.toml)")
                .value_parser(clap::value_parser!(PathBuf)),
        )
        .args(FLAGS.iter().map(Flag::arg))
        .arg(
            Arg::new(SET)
                .long(SET)
                .value_name("KEY=VALUE")
                .help(
                    "Any setting by its key in config.toml, e.g. `optimiser.weight_decay=1e-4` \
                     (repeatable)",
                )
                .value_parser(key_value)
                .action(ArgAction::Append),
        )
    }

    fn augment_args_for_update(cmd: Command) -> Command {
        Self::augment_args(cmd)
    }
}

impl FromArgMatches for TrainFlags {
    fn from_arg_matches(matches: &ArgMatches) -> Result<Self, clap::Error> {
        let mut flags = Self::default();
        flags.update_from_arg_matches(matches)?;
        Ok(flags)
    }

    fn update_from_arg_matches(&mut self, matches: &ArgMatches) -> Result<(), clap::Error> {
        let invalid =
            |e: anyhow::Error| clap::Error::raw(clap::error::ErrorKind::ValueValidation, e);
        if let Some(path) = matches.get_one::<PathBuf>("config") {
            self.config = Some(path.clone());
        }
        for f in &FLAGS {
            if let Some(value) = matches.get_one::<Value>(f.key) {
                self.overrides
                    .set(f.key, value.clone(), Origin::Flag(f.long))
                    .map_err(invalid)?;
            }
        }
        for (key, value) in matches
            .get_many::<(String, Value)>(SET)
            .into_iter()
            .flatten()
        {
            self.overrides
                .set(key, value.clone(), Origin::Flag("--set"))
                .map_err(invalid)?;
        }
        Ok(())
    }
}

/// A count (`usize`).
fn count() -> ValueParser {
    ValueParser::new(|text: &str| text.parse::<usize>().map(Value::from))
}

/// A seed (`u64`).
fn seed() -> ValueParser {
    ValueParser::new(|text: &str| text.parse::<u64>().map(Value::from))
}

/// A finite real number.
fn real() -> ValueParser {
    ValueParser::new(|text: &str| match text.parse::<f64>() {
        Ok(x) if x.is_finite() => Ok(Value::from(x)),
        Ok(_) => Err(format!("`{text}` is not a finite number")),
        Err(e) => Err(e.to_string()),
    })
}

/// A duration ([`parse_seconds`]).
fn seconds() -> ValueParser {
    ValueParser::new(|text: &str| parse_seconds(text).map(Value::from))
}

/// `true` or `false`.
fn boolean() -> ValueParser {
    ValueParser::new(BoolValueParser::new().map(Value::from))
}

/// One of `T`'s names, as its canonical name (the help lists them).
fn named<T: Named>() -> ValueParser {
    ValueParser::new(NameParser::<T>::new().map(|v| Value::from(names::name_of(&v))))
}

/// A name of `T`, as its canonical name.
fn by_name<T: ByName + Clone + Send + Sync + 'static>() -> ValueParser {
    ValueParser::new(|text: &str| {
        names::parse_by_name::<T>(text).map(|v| Value::from(v.canonical_name()))
    })
}

/// `KEY=VALUE` of `--set`: the value as in a TOML file (`1e-4`, `true`, `"loss"`), or a bare
/// word as a string (`loss`).
fn key_value(text: &str) -> Result<(String, Value), String> {
    let (key, value) = text
        .split_once('=')
        .ok_or_else(|| format!("`{text}` is not KEY=VALUE"))?;
    let (key, value) = (key.trim(), value.trim());
    super::keys::resolve(key).map_err(|e| e.to_string())?;
    let parsed = toml::from_str::<toml::Table>(&format!("v = {value}"))
        .ok()
        .and_then(|mut t| t.remove("v"));
    let value = match parsed {
        Some(v) => serde_json::to_value(v).map_err(|e| e.to_string())?,
        None => Value::from(value),
    };
    Ok((key.to_owned(), value))
}
