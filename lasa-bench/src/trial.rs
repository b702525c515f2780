//! A saved trial of the comparison: what one method produced on one (protocol, shape, seed)
//! ([`Trial`], [`MethodRun`]), and the key of the settings it was run with, by which
//! `--resume` reuses it ([`trial_key`], [`same_settings`]).

use anyhow::Result;
use diffeo_ds::DiffeoDs;
use learn::pipeline::DemoMetrics;
use learn::settings::{PrecisionKind, TrainSettings};
use serde::{Deserialize, Serialize};

use crate::compare::{CompareSettings, MethodKind, Preprocessing, Protocol};

/// One method trained and evaluated on one (protocol, shape, seed), as `lasa-bench` saves it
/// in `trials/` and `trials.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Trial {
    /// The protocol.
    pub protocol: Protocol,
    /// The method.
    pub method: MethodKind,
    /// The shape's name.
    pub shape: String,
    /// The seed.
    pub seed: u64,
    /// The settings it was run with ([`trial_key`]).
    pub key: String,
    /// What the run produced.
    #[serde(flatten)]
    pub run: MethodRun,
}

/// What a saved trial must have been run with to be reused by `--resume`: the method's own
/// settings and the preprocessing.
pub fn trial_key(method: MethodKind, settings: &CompareSettings, pre: Preprocessing) -> String {
    let own = match method {
        MethodKind::Ode => settings.ode.to_toml(),
        MethodKind::SdsEfRelease => format!(
            "{:?}; points_per_demo = {}; numerics = {}",
            settings.sdsef_release.config,
            settings.sdsef_release.points_per_demo,
            baselines::SDSEF_NUMERICS
        ),
        MethodKind::SdsEf => format!(
            "{:?}; points_per_demo = {}; numerics = {}",
            settings.sdsef,
            settings.sdsef_points_per_demo,
            baselines::SDSEF_NUMERICS
        ),
        MethodKind::Dmp => format!("{:?}", settings.dmp),
    };
    format!("preprocessing = {}; {own}", pre.key())
}

/// The trial saved at `path` if it was run with `key` (unreadable or stale files give none:
/// they are recomputed), by [`same_settings`].
pub fn load_trial(path: &std::path::Path, key: &str) -> Option<Trial> {
    trial_from_json(&std::fs::read(path).ok()?, key)
}

/// The trial of a trial file's contents `json` if it was run with `key`, as [`load_trial`]
/// reads it (none for contents that are not a trial).
pub fn trial_from_json(json: &[u8], key: &str) -> Option<Trial> {
    let trial: Trial = serde_json::from_slice(json).ok()?;
    same_settings(trial.method, &trial.key, key).then_some(trial)
}

/// The preprocessing and the method's own part of a [`trial_key`].
fn key_parts(key: &str) -> Option<(&str, &str)> {
    key.strip_prefix("preprocessing = ")?.split_once("; ")
}

/// The ODE settings of a saved key's own part, read as a config file is (flat keys saved before
/// the settings had sections read as the same settings). A key saved before a setting had a
/// key of its own stands for what runs did then:
/// - no `trajectory.path_weight`: `0`. Those runs had no path part, and the weight 0 trains
///   them again bit for bit (checked on Sshape seed 0 of `results/compare3`: the same monitor
///   history to the last digit).
/// - no `optimiser.precision`: `f64`, the only precision there was.
///
/// # Errors
/// Text that is not settings.
pub fn saved_ode_settings(own: &str) -> Result<TrainSettings> {
    let mut settings = TrainSettings::from_toml(own)?;
    let saved = learn::settings::Overrides::from_toml(own)?;
    if saved.get("trajectory.path_weight")?.is_none() {
        settings.trajectory.path_weight = 0.0;
    }
    if saved.get("optimiser.precision")?.is_none() {
        settings.optimiser.precision = PrecisionKind::F64;
    }
    Ok(settings)
}

/// Whether a saved trial's key stands for the settings of `key` ([`load_trial`]): the same
/// preprocessing and, for the ODE method, the same settings as [`saved_ode_settings`] reads
/// them (so a key saved as flat TOML matches the sectioned key of the same settings); for the
/// others, the same text.
pub fn same_settings(method: MethodKind, saved: &str, key: &str) -> bool {
    if saved == key {
        return true;
    }
    if method != MethodKind::Ode {
        return false;
    }
    let (Some((saved_pre, saved_own)), Some((pre, own))) = (key_parts(saved), key_parts(key))
    else {
        return false;
    };
    match (saved_ode_settings(saved_own), TrainSettings::from_toml(own)) {
        (Ok(then), Ok(now)) => saved_pre == pre && then == now,
        _ => false,
    }
}

/// One method trained and scored on one shape, protocol and seed.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct MethodRun {
    /// Indices (in the file) of the scored demonstrations.
    pub eval_demos: Vec<usize>,
    /// Scores of each scored demonstration, in model units.
    pub per_demo: Vec<DemoMetrics>,
    /// Their mean.
    pub mean: DemoMetrics,
    /// Training (or fitting) wall-clock seconds, rollouts excluded.
    pub fit_seconds: f64,
    /// Loss of the returned parameters (none for DMP, which is a least-squares fit).
    pub final_loss: Option<f64>,
    /// SDS-EF only: the Adam step at which the loss became non-finite, if it did. Training then
    /// stopped and the parameters of the lowest loss so far were kept, as the release does.
    #[serde(default)]
    pub nonfinite_at: Option<usize>,
    /// ODE method only: how many attempts from new seeds (`attempts`, or restarts after a
    /// collapse) were trained before the kept one.
    #[serde(default)]
    pub restarts: usize,
    /// ODE method only: (Adam step, monitored criterion) at every evaluation of the kept
    /// attempt. With the default rollout monitor under the reproduction protocol, the
    /// criterion is the protocol's own mean MSE, so the history tells what a shorter run of
    /// the same settings would have scored.
    #[serde(default)]
    pub monitor_history: Vec<(usize, f64)>,
    /// The rollouts, one per scored demonstration (not serialised: see the rollout CSVs).
    #[serde(skip)]
    pub repros: Vec<Vec<[f64; 2]>>,
    /// ODE method only: the trained system the rollouts came from (not serialised;
    /// `Sweep::run_job` takes it out, and with `--save-models` writes it as a model file,
    /// [`BenchShape::saved_model`]).
    ///
    /// [`BenchShape::saved_model`]: crate::compare::BenchShape::saved_model
    #[serde(skip)]
    pub model: Option<DiffeoDs>,
}
