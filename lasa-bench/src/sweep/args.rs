//! The flags of a sweep, parsed by clap, and the [`Sweep`] they give.

use std::path::PathBuf;

use anyhow::Result;
use baselines::{DmpConfig, SdsEfConfig};
use clap::Args;
use lasa_data::Shape;
use learn::names::NameParser;
use learn::settings::TrainFlags;

use super::Sweep;
use crate::compare::{
    CompareSettings, DmpScalingName, MethodKind, Preprocessing, Protocol, SdsEfRelease,
};

/// The shapes of `--shapes`, parsed with the command line: `all`, or names separated by commas.
#[derive(Debug, Clone)]
pub struct ShapeList(pub Vec<Shape>);

/// The flags of a sweep: `odemorph lasa-bench`'s, and `python -m odemorph.bench`'s besides
/// `--ray`.
#[derive(Debug, Args)]
pub struct SweepArgs {
    /// `all` or a comma-separated list of shape names.
    #[arg(long, default_value = "all", value_parser = |text: &str| parse_shape_list(text).map(ShapeList))]
    pub shapes: ShapeList,
    /// Seeds per shape (seed, seed + 1, …).
    #[arg(long, default_value_t = 1)]
    pub trials: usize,
    /// Methods to compare, comma-separated: any of `ode`, `sdsef-release` (SDS-EF with the
    /// release's data density and schedule), `sdsef` (SDS-EF with the `--sdsef-*` settings
    /// below), `dmp`.
    #[arg(long, value_delimiter = ',', default_value = "ode",
          value_parser = NameParser::<MethodKind>::new())]
    pub methods: Vec<MethodKind>,
    /// Protocols, comma-separated: any of `reproduction`, `generalisation`.
    #[arg(long, value_delimiter = ',', default_value = "reproduction,generalisation",
          value_parser = NameParser::<Protocol>::new())]
    pub protocols: Vec<Protocol>,
    /// Data preprocessing for every method: `project` (the project's normalisation) or
    /// `official` (the SDS-EF release's pipeline).
    #[arg(long, default_value = "project", value_parser = NameParser::<Preprocessing>::new())]
    pub preprocessing: Preprocessing,
    /// SDS-EF: maximum Adam steps (the release allows 5000; see docs/benchmark.md for the schedule).
    #[arg(long, default_value_t = 1000)]
    pub sdsef_epochs: usize,
    /// SDS-EF: Adam learning rate (the release's is 1e-4 over 5000 steps; 1e-3 suits the
    /// shorter default schedule, see docs/benchmark.md).
    #[arg(long, allow_negative_numbers = true, default_value_t = 1e-3)]
    pub sdsef_lr: f64,
    /// SDS-EF: evenly spaced training pairs per demonstration (the release's density ≈ 250).
    #[arg(long, default_value_t = 250)]
    pub sdsef_points_per_demo: usize,
    /// SDS-EF: stop after this many steps without improvement.
    #[arg(long, default_value_t = 250)]
    pub sdsef_patience: usize,
    /// SDS-EF: wall-clock training budget, e.g. `90s` (the equal-time variant); none by default.
    #[arg(long, value_parser = learn::settings::parse_seconds)]
    pub sdsef_budget: Option<f64>,
    /// DMP: forcing-term scaling of re-targeted rollouts (generalisation): `per-axis`
    /// (Ijspeert et al.) or `unscaled`.
    #[arg(long, default_value = "per-axis", value_parser = NameParser::<DmpScalingName>::new())]
    pub dmp_scaling: DmpScalingName,
    /// Output directory.
    #[arg(long, default_value = "runs/lasa-bench")]
    pub out: PathBuf,
    /// Reuse the trials already saved in `OUT/trials/` (or `OUT/trials.tar.xz`) that were run
    /// with the same settings (an interrupted or partly failed benchmark goes on where it
    /// stopped).
    #[arg(long)]
    pub resume: bool,
    /// Train nothing: write the tables and plots from the trials saved in `OUT/trials/` with
    /// the same settings, and list the jobs that have none as not run (a report over runs
    /// made in several sittings or output directories; implies `--resume`).
    #[arg(long)]
    pub report_only: bool,
    /// Other output directories whose saved trials (`DIR/trials/`, or else the archive
    /// `DIR/trials.tar.xz`, read in place) are reused, read-only, for jobs that have none in
    /// `OUT/trials/` with the same settings: e.g. the ODE method's seeds from one run beside a
    /// baseline run in another (`--reuse-from results/compare3`, no unpacking needed).
    #[arg(long, value_delimiter = ',')]
    pub reuse_from: Vec<PathBuf>,
    /// Write each ODE job's trained model to `OUT/models/<job>.json` (the model file of
    /// `odemorph train`, with its data record and normalisation), atomically, before its
    /// trial. Not part of the trial key: with `--resume`, a saved trial whose model file is
    /// missing from `OUT/models/` is trained again (bit for bit the same trial) to get its
    /// model; without this flag the model files are neither needed nor read, and a job
    /// trained again removes its old model file.
    #[arg(long, conflicts_with = "report_only")]
    pub save_models: bool,
    /// The ODE method's training settings (`odemorph train`'s flags).
    #[command(flatten)]
    pub flags: TrainFlags,
}

impl SweepArgs {
    /// The sweep these flags describe.
    ///
    /// # Errors
    /// Invalid settings (no seeds, an ODE setting out of range, a bad `--config` file).
    pub fn sweep(&self) -> Result<Sweep> {
        let settings = CompareSettings {
            sdsef: SdsEfConfig {
                epochs: self.sdsef_epochs,
                lr: self.sdsef_lr,
                patience: self.sdsef_patience,
                budget_seconds: self.sdsef_budget.filter(|b| *b > 0.0),
                ..SdsEfConfig::default()
            },
            dmp: DmpConfig {
                scaling: self.dmp_scaling.into(),
                ..DmpConfig::default()
            },
            ode: self.flags.resolve()?,
            sdsef_points_per_demo: self.sdsef_points_per_demo,
            sdsef_release: SdsEfRelease::default(),
        };
        Ok(Sweep {
            reuse_from: self.reuse_from.clone(),
            save_models: self.save_models,
            ..Sweep::new(
                self.out.clone(),
                &self.methods,
                &self.protocols,
                self.shapes.0.clone(),
                self.trials,
                self.preprocessing,
                settings,
            )?
        })
    }
}

/// The shapes of `--shapes`: `all`, or a comma-separated list of names.
///
/// # Errors
/// An unknown name (the message lists the valid ones).
pub fn parse_shape_list(text: &str) -> Result<Vec<Shape>> {
    if text.trim().eq_ignore_ascii_case("all") {
        return Ok(Shape::ALL.to_vec());
    }
    text.split(',')
        .map(|name| name.parse::<Shape>().map_err(|e| anyhow::anyhow!("{e}")))
        .collect()
}
