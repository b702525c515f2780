//! Every training hyperparameter in one place: [`TrainSettings`], read from TOML, overridden by
//! flags or Python keywords, written beside the model as `config.toml`.
//!
//! The settings are grouped in sections by what they configure ([`sections`]); the saved file
//! has one TOML table per section:
//!
//! ```
//! use learn::settings::TrainSettings;
//! let s = TrainSettings::from_toml("[optimiser]\niterations = 500\n\n[attempts]\ncount = 3\n")?;
//! assert_eq!((s.optimiser.iterations, s.attempts.count), (500, 3));
//! // Files saved before the sections existed read as the same settings (the keys they leave
//! // out at what they meant then: here f64 and the rollout monitor, so both are given).
//! let flat = "iterations = 500\nattempts = 3\nselect_by = \"rollout-area\"\n\
//!             precision = \"f32\"\nmonitor = \"solution\"\n";
//! let flat = TrainSettings::from_toml(flat)?;
//! assert_eq!(flat, s);
//! assert!(s.to_toml().contains("\n[optimiser]\niterations = 500\n"));
//! # anyhow::Ok(())
//! ```
//!
//! A file, the flags ([`TrainFlags`]) and the Python package's keywords all become the same
//! key → value table ([`Overrides`]), applied by [`TrainSettings::overridden`]: a key is dotted
//! (`optimiser.learning_rate`), and the flat names of the earlier files (`learning_rate`) name
//! the same settings ([`FLAT_NAMES`]).
//!
//! The defaults below are the tuned defaults of `odemorph train` (see [`TrainSettings::default`]).

mod build;
mod flags;
mod keys;
mod kinds;
pub mod sections;

use std::path::Path;

use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};

pub use flags::{FLAGS, Flag, TrainFlags};
pub use keys::{FLAT_NAMES, Origin, Overrides, keys, resolve, sections as section_names};
pub use kinds::{
    ArchitectureKind, AttemptSelection, MonitorKind, PrecisionKind, Sampling, Schedule,
};
pub use sections::{
    AttemptSettings, DEFAULT_SPEED_WIDTH, DataSettings, MonitorSettings, NetworkSettings,
    OptimiserSettings, SystemSettings, TrajectorySettings,
};

/// Pairs per demonstration in the fixed subset the `loss` monitor evaluates.
pub const MONITOR_POINTS_PER_DEMO: usize = 100;

/// All hyperparameters of one training run, by section. Unknown keys in a config file are an
/// error that names the valid keys. A named setting is held as its value and saved under its
/// canonical name ([`crate::names::by_name`]); an alias reads as the value it names, an
/// unknown name is an error listing the valid ones.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainSettings {
    /// Seed of the network initialisation and of the minibatch order.
    pub seed: u64,
    /// Threads of the run: `train` gives rayon this many workers. With one attempt the
    /// gradient is split into this many shards (results are bit-for-bit reproducible for a
    /// given value); with several, up to this many attempts train side by side, each on one
    /// thread, and the result is that of `threads = 1` whatever the value.
    pub threads: usize,
    /// The velocity field and the learned speed.
    pub network: NetworkSettings,
    /// The flow's integration and pinning, and the latent system.
    pub system: SystemSettings,
    /// The training pairs of each step.
    pub data: DataSettings,
    /// Adam and its schedule.
    pub optimiser: OptimiserSettings,
    /// The trajectory term of the loss.
    pub trajectory: TrajectorySettings,
    /// What keeps the best parameters.
    pub monitor: MonitorSettings,
    /// The seeds of a run and how the kept one is chosen.
    pub attempts: AttemptSettings,
}

impl Default for TrainSettings {
    /// The defaults (docs/benchmark.md says how they were chosen).
    fn default() -> Self {
        Self {
            seed: 0,
            threads: 2,
            network: NetworkSettings::default(),
            system: SystemSettings::default(),
            data: DataSettings::default(),
            optimiser: OptimiserSettings::default(),
            trajectory: TrajectorySettings::default(),
            monitor: MonitorSettings::default(),
            attempts: AttemptSettings::default(),
        }
    }
}

impl TrainSettings {
    /// What a flat file (saved before sections) means by a key it leaves out: the defaults
    /// of then. One attempt compared by rollout MSE (such files left out `attempts` at 1 and
    /// `select_by` at `rollout`, and files saved before attempts existed ran one), f64, the
    /// rollout monitor. A `trajectory_path_weight` left out takes the default.
    pub fn flat_file_defaults() -> Self {
        let now = Self::default();
        Self {
            optimiser: OptimiserSettings {
                precision: PrecisionKind::F64,
                ..now.optimiser
            },
            monitor: MonitorSettings {
                criterion: MonitorKind::Rollout,
                ..now.monitor
            },
            attempts: AttemptSettings {
                count: 1,
                select_by: AttemptSelection::Rollout,
                ..now.attempts
            },
            ..now
        }
    }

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

    /// Parses settings from TOML text: sectioned as [`TrainSettings::to_toml`] writes it (a
    /// key left out takes the default), or flat as files saved before sections (a key left
    /// out takes [`TrainSettings::flat_file_defaults`]). A file with only `seed` and
    /// `threads` is sectioned.
    ///
    /// # Errors
    /// As [`TrainSettings::from_file`]; flat keys mixed with sections.
    pub fn from_toml(text: &str) -> Result<Self> {
        let overrides = Overrides::from_toml(text)?;
        let base = if overrides.has_flat_names() {
            Self::flat_file_defaults()
        } else {
            Self::default()
        };
        base.overridden(&overrides)
    }

    /// The settings as sectioned TOML (what `config.toml` holds): every key, `seed` and
    /// `threads` first, then one table per section.
    ///
    /// # Panics
    /// A seed above `i64::MAX`, which TOML cannot hold.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("plain settings serialise")
    }

    /// Checks every value, section by section, then the sections together (a named setting is
    /// valid by its type: an unknown name is an error when it is read).
    ///
    /// # Errors
    /// The first invalid value, naming the valid range.
    pub fn validate(&self) -> Result<()> {
        if self.threads == 0 {
            bail!("threads must be at least 1");
        }
        self.network.validate()?;
        self.system.validate()?;
        self.data.validate()?;
        self.optimiser.validate()?;
        self.trajectory.validate()?;
        self.monitor.validate()?;
        self.attempts.validate()?;
        if self.network.speed_layers > 0
            && self.trajectory.weight > 0.0
            && self.trajectory.window == 0
        {
            bail!(
                "a learned speed (network.speed_layers = {}) needs trajectory.weight = 0 or a \
                 trajectory.window spanning the demonstrations: with a speed the trajectory \
                 term's closed form holds for the path only, not its timing",
                self.network.speed_layers
            );
        }
        if self.network.speed_layers > 0 {
            let mut unsupported = Vec::new();
            if self.optimiser.precision == PrecisionKind::F32 {
                unsupported.push("optimiser.precision = f32");
            }
            if self.monitor.criterion == MonitorKind::Solution {
                unsupported.push("monitor.criterion = solution");
            }
            if !unsupported.is_empty() {
                bail!(
                    "a learned speed (network.speed_layers = {}) is not supported with {} \
                     (the defaults are f32 and the solution monitor): train it with \
                     --precision f64 --monitor rollout",
                    self.network.speed_layers,
                    unsupported.join(" and ")
                );
            }
        }
        Ok(())
    }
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
