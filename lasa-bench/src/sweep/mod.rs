//! A sweep: every job of shapes × protocols × seeds × methods, each trained once and saved as
//! one trial file, and the report over the trials. `odemorph lasa-bench` runs the jobs on one
//! machine; anything else that schedules them (a cluster) calls the same [`Sweep::run_job`]
//! per job and [`Sweep::write_report`] once, and gets the same files.
//!
//! Layout of the output directory: `config.toml` (every setting), `trials/<job>.json` (one per
//! job, written atomically, keyed by the settings that change its bits), `rollouts/<protocol>/
//! <shape>-<method>-seed<s>.csv`, and the report: `table.md`, `per_demo.csv`, `trials.json` and
//! one box plot per protocol. With [`save_models`](Sweep::save_models), `models/<job>.json`
//! beside each ODE trial: the trained model as `odemorph train` saves it.
//!
//! **Models and `--resume`.** A model file belongs to the trial file of the same name: a job
//! writes its model (when asked) before its trial, and a job trained without `save_models`
//! removes the model file of an earlier run of that job, so a model in `models/` is always
//! the one its trial in `trials/` scores. A saved trial is reused by a sweep that asks for
//! models only if its model is there too ([`Sweep::reusable`]): the bits of a model are not
//! in its trial, so training the job again (bit for bit the same trial) is the only way to
//! get it. A sweep that does not ask for models neither needs nor reads them.
//!
//! A directory whose trials are kept as one archive, `trials.tar.xz` with members
//! `trials/<job>.json` (as `results/` keeps them), is read in place: see [`Sweep::saved`].

mod archive;
mod args;

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use diffeo_ds::write_atomically;
use lasa_data::Shape;
use learn::pipeline;

use crate::compare::{
    self, BenchShape, CompareSettings, Job, MethodKind, Preprocessing, Protocol, Trial,
};
use crate::{plot, report};
use archive::Archives;

pub use args::{ShapeList, SweepArgs, parse_shape_list};

/// What every job of a sweep shares: the methods, protocols, shapes and seeds it runs, their
/// settings, and where the results go.
#[derive(Debug, Clone)]
pub struct Sweep {
    /// The output directory.
    pub out: PathBuf,
    /// The methods, in [`MethodKind::ALL`]'s order.
    pub methods: Vec<MethodKind>,
    /// The protocols, in [`Protocol::ALL`]'s order.
    pub protocols: Vec<Protocol>,
    /// The shapes.
    pub shapes: Vec<Shape>,
    /// Seeds per shape: `settings.ode.seed`, … + `trials` − 1.
    pub trials: usize,
    /// The data every method trains on.
    pub preprocessing: Preprocessing,
    /// Every method's settings.
    pub settings: CompareSettings,
    /// Other output directories whose trials with the same key are reused, read-only.
    pub reuse_from: Vec<PathBuf>,
    /// Write each ODE job's trained model to [`model_path`](Self::model_path) (not part of
    /// the trial key; see the module's notes on `--resume`).
    pub save_models: bool,
    /// The `trials.tar.xz` of the output and reuse directories, each read once.
    archives: Archives,
}

impl Sweep {
    /// The sweep of these methods and protocols (each kept once, in its canonical order) on
    /// `shapes`, with `trials` seeds per shape.
    ///
    /// # Errors
    /// No seeds, no shapes, no methods or no protocols; invalid ODE settings.
    pub fn new(
        out: PathBuf,
        methods: &[MethodKind],
        protocols: &[Protocol],
        shapes: Vec<Shape>,
        trials: usize,
        preprocessing: Preprocessing,
        settings: CompareSettings,
    ) -> Result<Self> {
        if trials == 0 {
            bail!("--trials must be at least 1");
        }
        let methods = in_order(methods, &MethodKind::ALL);
        let protocols = in_order(protocols, &Protocol::ALL);
        if methods.is_empty() || protocols.is_empty() || shapes.is_empty() {
            bail!("a sweep needs at least one method, one protocol and one shape");
        }
        settings.ode.validate()?;
        Ok(Self {
            out,
            methods,
            protocols,
            shapes,
            trials,
            preprocessing,
            settings,
            reuse_from: Vec::new(),
            save_models: false,
            archives: Archives::default(),
        })
    }

    /// Every job, protocol by protocol, then shape, seed and method.
    pub fn jobs(&self) -> Vec<Job> {
        let mut jobs = Vec::new();
        for &protocol in &self.protocols {
            for &shape in &self.shapes {
                for t in 0..self.trials as u64 {
                    for &method in &self.methods {
                        let seed = self.settings.ode.seed + t;
                        jobs.push(Job {
                            protocol,
                            method,
                            shape,
                            seed,
                        });
                    }
                }
            }
        }
        jobs
    }

    /// The threads `job` trains on, and so the CPUs a scheduler gives it: the ODE method's
    /// ([`pipeline::threads_in_use`]), one for the baselines.
    pub fn threads(&self, job: &Job) -> usize {
        match job.method {
            MethodKind::Ode => pipeline::threads_in_use(&self.settings.ode),
            MethodKind::SdsEfRelease | MethodKind::SdsEf | MethodKind::Dmp => 1,
        }
    }

    /// The line that reports a finished job: its name, MSE, SEA and training time.
    pub fn summary(job: &Job, trial: &Trial) -> String {
        let m = &trial.run.mean;
        format!(
            "{}: MSE {:.3e} SEA {:.3e} ({:.1} s)",
            job.name(),
            m.mse,
            m.sea,
            trial.run.fit_seconds
        )
    }

    /// Writes `config.toml` (every setting, the ODE method's as the TOML `train --config`
    /// reads) and creates `trials/`.
    ///
    /// # Errors
    /// A directory or file that cannot be written.
    pub fn write_config(&self) -> Result<()> {
        let names = |items: Vec<&str>| items.join(",");
        let s = &self.settings;
        let config = format!(
            "# lasa-bench: methods {}, protocols {}, preprocessing {}, {} trial(s) from seed {}\n\
             # SDS-EF: {:?}\n# DMP: {:?}\n# ODE method:\n{}",
            names(self.methods.iter().map(|m| m.name()).collect()),
            names(self.protocols.iter().map(|p| p.name()).collect()),
            self.preprocessing.name(),
            self.trials,
            s.ode.seed,
            s.sdsef,
            s.dmp,
            s.ode.to_toml()
        );
        std::fs::create_dir_all(self.trial_dir())
            .with_context(|| format!("cannot create {}", self.trial_dir().display()))?;
        write_atomically(&self.out.join("config.toml"), config.as_bytes())?;
        Ok(())
    }

    /// The directory of the trial files.
    pub fn trial_dir(&self) -> PathBuf {
        self.out.join("trials")
    }

    /// The job's trial file in this sweep's output directory.
    pub fn trial_path(&self, job: &Job) -> PathBuf {
        self.trial_dir().join(format!("{}.json", job.name()))
    }

    /// The job's model file in this sweep's output directory: `models/<job>.json`.
    pub fn model_path(&self, job: &Job) -> PathBuf {
        self.out.join("models").join(format!("{}.json", job.name()))
    }

    /// Whether this sweep writes a model file for `job`: an ODE job of a sweep with
    /// [`save_models`](Self::save_models).
    pub fn saves_model(&self, job: &Job) -> bool {
        self.save_models && job.method == MethodKind::Ode
    }

    /// The saved trial that spares `job` its training: [`saved`](Self::saved)'s, unless this
    /// sweep [saves the job's model](Self::saves_model) and the output directory has no model
    /// file for it (then the job must be trained again to get one).
    ///
    /// # Errors
    /// As [`saved`](Self::saved).
    pub fn reusable(&self, job: &Job) -> Result<Option<Trial>> {
        if self.saves_model(job) && !self.model_path(job).is_file() {
            return Ok(None);
        }
        self.saved(job)
    }

    /// The key a trial of `job` must carry to be reused: every setting of its method that
    /// changes its bits.
    pub fn trial_key(&self, job: &Job) -> String {
        compare::trial_key(job.method, &self.settings, self.preprocessing)
    }

    /// The job's saved trial with this sweep's key, from the output directory or else from the
    /// [`reuse_from`](Self::reuse_from) directories; none if none holds one. In each directory
    /// the trial is the file `trials/<job>.json` or, if there is no such file, the member of
    /// that name of the archive `trials.tar.xz` (read on first use, once per sweep), or else
    /// the member `<run>/trials/<job>.json` of the archive of the directory above, the
    /// directory being `<above>/<run>` (several runs in one archive, as `results/levers-36`).
    ///
    /// # Errors
    /// An archive consulted that exists but cannot be read (not xz, truncated, not tar).
    pub fn saved(&self, job: &Job) -> Result<Option<Trial>> {
        let key = self.trial_key(job);
        let file = format!("{}.json", job.name());
        for dir in std::iter::once(&self.out).chain(&self.reuse_from) {
            let path = dir.join("trials").join(&file);
            let trial = if path.exists() {
                compare::load_trial(&path, &key)
            } else {
                self.archives
                    .member(dir, &file)?
                    .and_then(|json| compare::trial_from_json(&json, &key))
            };
            if trial.is_some() {
                return Ok(trial);
            }
        }
        Ok(None)
    }

    /// Reads the archives [`saved`](Self::saved) may consult now, so that one that cannot be
    /// read fails before any job rather than every job.
    ///
    /// # Errors
    /// An archive that exists but cannot be read.
    pub fn read_archives(&self) -> Result<()> {
        for dir in std::iter::once(&self.out).chain(&self.reuse_from) {
            self.archives.load(dir)?;
        }
        Ok(())
    }

    /// Trains and scores `job` on `bench` (its shape, loaded with this sweep's
    /// [`preprocessing`](Self::preprocessing)), then writes its rollouts, its model file (if
    /// [asked for](Self::saves_model); else an earlier run's model file of the job is
    /// removed) and its trial file, the trial last and atomically: a job stopped before the
    /// end leaves no trial. `stop` is polled between training steps; true stops the job with
    /// an error.
    ///
    /// # Errors
    /// The job's own failure (invalid data, divergent training, a stop), named by the job; a
    /// file that cannot be written.
    pub fn run_job(
        &self,
        job: &Job,
        bench: &BenchShape,
        stop: &(dyn Fn() -> bool + Sync),
    ) -> Result<Trial> {
        self.train_and_save(job, bench, stop)
            .with_context(|| job.name())
    }

    /// [`run_job`](Self::run_job) without the job's name on its errors.
    fn train_and_save(
        &self,
        job: &Job,
        bench: &BenchShape,
        stop: &(dyn Fn() -> bool + Sync),
    ) -> Result<Trial> {
        if bench.shape != job.shape {
            bail!("the data given is {}'s", bench.shape);
        }
        let run = compare::run_method(
            bench,
            job.method,
            job.protocol,
            job.seed,
            &self.settings,
            stop,
        )?;
        let mut trial = Trial {
            protocol: job.protocol,
            method: job.method,
            shape: job.shape.name().into(),
            seed: job.seed,
            key: self.trial_key(job),
            run,
        };
        let dir = self.out.join("rollouts").join(job.protocol.name());
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("cannot create {}", dir.display()))?;
        let eval = job.protocol.split(&bench.data)?.1;
        let demos: Vec<Vec<[f64; 2]>> = eval.demos.iter().map(|d| d.pos.clone()).collect();
        pipeline::rollouts_csv_of(&trial.run.eval_demos, &demos, &trial.run.repros).write(
            &dir.join(format!(
                "{}-{}-seed{}.csv",
                trial.shape,
                job.method.name(),
                job.seed
            )),
        )?;
        let model_path = self.model_path(job);
        // The model leaves the trial either way: the report over a sweep's trials needs none.
        let model = trial.run.model.take();
        if self.saves_model(job) {
            let ds = model.context("the ODE method returned no model")?;
            std::fs::create_dir_all(self.out.join("models"))
                .with_context(|| format!("cannot create {}", self.out.join("models").display()))?;
            bench.saved_model(ds).save(&model_path)?;
        } else {
            match std::fs::remove_file(&model_path) {
                Ok(()) => {}
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                Err(e) => {
                    return Err(e).with_context(|| {
                        format!("cannot remove the stale model {}", model_path.display())
                    });
                }
            }
        }
        write_atomically(
            &self.trial_path(job),
            serde_json::to_string_pretty(&trial)?.as_bytes(),
        )?;
        Ok(trial)
    }

    /// Writes the report over `trials` (in [`jobs`](Self::jobs)' order): `table.md` with one
    /// table per protocol and the notes (the `failures`, the jobs `not_run`, the `wall` time),
    /// a box plot per protocol, `per_demo.csv` and `trials.json`. Returns the Markdown.
    ///
    /// # Errors
    /// A file that cannot be written.
    pub fn write_report(
        &self,
        trials: &[Trial],
        failures: &[String],
        not_run: &[Job],
        wall: Option<f64>,
    ) -> Result<String> {
        let out = &self.out;
        let mut md = report::introduction(self.preprocessing, self.trials, self.settings.ode.seed);
        for &protocol in &self.protocols {
            md.push_str(&report::protocol_table(
                protocol,
                &self.shapes,
                &self.methods,
                trials,
            ));
            plot::write_figure(
                &out.join(format!("boxplot-{}", protocol.name())),
                (900, 900),
                &report::box_figure(protocol, &self.methods, trials),
            )?;
        }
        md.push_str(&report::closing_notes(
            trials,
            failures,
            not_run,
            self.shapes.len(),
            wall,
        ));
        report::per_demo_csv(trials).write(&out.join("per_demo.csv"))?;
        write_atomically(&out.join("table.md"), md.as_bytes())?;
        write_atomically(
            &out.join("trials.json"),
            serde_json::to_string_pretty(trials)?.as_bytes(),
        )?;
        Ok(md)
    }
}

/// The items of `given` in the order of `all`, without repeats.
fn in_order<T: Copy + PartialEq>(given: &[T], all: &[T]) -> Vec<T> {
    all.iter().copied().filter(|t| given.contains(t)).collect()
}
