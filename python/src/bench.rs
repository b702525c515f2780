//! `odemorph.bench` (its native half): a LASA sweep with `lasa-bench`'s flags, job by job, so
//! that a scheduler written in Python (Ray) runs each job where it likes and gets the files
//! `lasa-bench` writes. A job crosses processes as a plain tuple
//! `(protocol, method, shape, seed)`.

use clap::Parser;
use lasa_bench::compare::{BenchShape, Job, MethodKind, Protocol, Trial};
use lasa_bench::sweep::{Sweep as Plan, SweepArgs};
use lasa_data::Shape;
use learn::names;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors;

/// A job as it crosses processes: `(protocol, method, shape, seed)`.
type JobTuple = (String, String, String, u64);

/// `lasa-bench`'s command line, as `python -m odemorph.bench` takes it besides `--ray`.
#[derive(Debug, Parser)]
#[command(
    name = "python -m odemorph.bench",
    bin_name = "python -m odemorph.bench"
)]
struct Cli {
    #[command(flatten)]
    args: SweepArgs,
}

/// A sweep: its jobs, their saved trials, one job's run and the report.
#[pyclass(module = "odemorph.bench", frozen)]
pub struct Sweep {
    plan: Plan,
    resume: bool,
    report_only: bool,
}

impl Sweep {
    /// The job of a tuple.
    fn job(&self, job: &JobTuple) -> PyResult<Job> {
        let (protocol, method, shape, seed) = job;
        let value = |e: &dyn std::fmt::Display| PyValueError::new_err(e.to_string());
        let job = Job {
            protocol: names::parse::<Protocol>(protocol).map_err(|e| value(&e))?,
            method: names::parse::<MethodKind>(method).map_err(|e| value(&e))?,
            shape: shape.parse::<Shape>().map_err(|e| value(&e))?,
            seed: *seed,
        };
        if !self.plan.jobs().contains(&job) {
            return Err(PyValueError::new_err(format!(
                "{} is not a job of this sweep",
                job.name()
            )));
        }
        Ok(job)
    }
}

/// A trial's figures as a dict: `name`, `mse`, `sea`, `fit_seconds`, and `summary`, the line
/// `lasa-bench` prints for the job.
fn figures<'py>(py: Python<'py>, job: &Job, trial: &Trial) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("name", job.name())?;
    d.set_item("summary", Plan::summary(job, trial))?;
    d.set_item("mse", trial.run.mean.mse)?;
    d.set_item("sea", trial.run.mean.sea)?;
    d.set_item("fit_seconds", trial.run.fit_seconds)?;
    Ok(d)
}

#[pymethods]
impl Sweep {
    /// The sweep of `lasa-bench`'s flags (`["--shapes", "Angle", "--methods", "ode,dmp"]`).
    /// Raises `ValueError` with the flag's message for a bad flag or setting.
    #[new]
    fn new(argv: Vec<String>) -> PyResult<Self> {
        let cli = Cli::try_parse_from(std::iter::once("bench".to_string()).chain(argv))
            .map_err(|e| PyValueError::new_err(e.render().to_string()))?;
        let plan = cli.args.sweep().map_err(errors::pipeline)?;
        Ok(Self {
            plan,
            resume: cli.args.resume,
            report_only: cli.args.report_only,
        })
    }

    /// The help text of the flags.
    #[staticmethod]
    fn help() -> String {
        use clap::CommandFactory;
        Cli::command().render_help().to_string()
    }

    /// The output directory.
    #[getter]
    fn out(&self) -> String {
        self.plan.out.display().to_string()
    }

    /// `--resume`: reuse the saved trials of the same settings.
    #[getter]
    fn resume(&self) -> bool {
        self.resume
    }

    /// `--report-only`: train nothing, report the saved trials.
    #[getter]
    fn report_only(&self) -> bool {
        self.report_only
    }

    /// Every job, in `lasa-bench`'s order.
    fn jobs(&self) -> Vec<JobTuple> {
        self.plan
            .jobs()
            .iter()
            .map(|j| {
                let names = (j.protocol.name(), j.method.name(), j.shape.name());
                (names.0.into(), names.1.into(), names.2.into(), j.seed)
            })
            .collect()
    }

    /// The job's name (its trial file's stem).
    fn name(&self, job: JobTuple) -> PyResult<String> {
        Ok(self.job(&job)?.name())
    }

    /// The CPUs (threads) the job trains on.
    fn threads(&self, job: JobTuple) -> PyResult<usize> {
        Ok(self.plan.threads(&self.job(&job)?))
    }

    /// Writes `config.toml` and creates `trials/`.
    fn write_config(&self, py: Python<'_>) -> PyResult<()> {
        py.detach(|| self.plan.write_config())
            .map_err(errors::pipeline)
    }

    /// The job's saved trial with this sweep's settings, as its figures, or `None`; from
    /// `trials/` or `trials.tar.xz`. With `--save-models`, an ODE job's trial counts only if
    /// its model file is in `OUT/models/` too (else the job must run again to get its model).
    /// Raises `ValueError` for an archive that cannot be read.
    fn saved<'py>(&self, py: Python<'py>, job: JobTuple) -> PyResult<Option<Bound<'py, PyDict>>> {
        let job = self.job(&job)?;
        py.detach(|| self.plan.reusable(&job))
            .map_err(errors::pipeline)?
            .map(|trial| figures(py, &job, &trial))
            .transpose()
    }

    /// Trains and scores the job on its own thread pool of [`threads`](Self::threads)
    /// workers, writes its rollouts and its trial file (atomically, last), and returns its
    /// figures. The GIL is released meanwhile. Raises `RuntimeError` for a diverged training,
    /// `ValueError` for bad data or settings, `OSError` for a file that cannot be written.
    fn run_job<'py>(&self, py: Python<'py>, job: JobTuple) -> PyResult<Bound<'py, PyDict>> {
        let job = self.job(&job)?;
        let trial = py
            .detach(|| -> anyhow::Result<Trial> {
                let bench = BenchShape::load(job.shape, self.plan.preprocessing)?;
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(self.plan.threads(&job))
                    .build()?;
                pool.install(|| self.plan.run_job(&job, &bench, &|| false))
            })
            .map_err(errors::pipeline)?;
        figures(py, &job, &trial)
    }

    /// Writes the report over every job's saved trial (`table.md`, `per_demo.csv`,
    /// `trials.json`, the box plots) as `lasa-bench` does, with the `failures` (messages),
    /// the jobs `not_run` and the `wall` time in seconds (`None` for a report-only run) in its
    /// notes. Returns the Markdown.
    #[pyo3(signature = (failures, not_run, wall = None))]
    fn write_report(
        &self,
        py: Python<'_>,
        failures: Vec<String>,
        not_run: Vec<JobTuple>,
        wall: Option<f64>,
    ) -> PyResult<String> {
        let not_run: Vec<Job> = not_run
            .iter()
            .map(|j| self.job(j))
            .collect::<PyResult<_>>()?;
        py.detach(|| {
            let trials: Vec<Trial> = self
                .plan
                .jobs()
                .iter()
                .filter(|j| !not_run.contains(j))
                .filter_map(|j| self.plan.saved(j).transpose())
                .collect::<anyhow::Result<_>>()?;
            self.plan.write_report(&trials, &failures, &not_run, wall)
        })
        .map_err(errors::pipeline)
    }

    fn __repr__(&self) -> String {
        format!(
            "Sweep(out={:?}, jobs={})",
            self.plan.out.display().to_string(),
            self.plan.jobs().len()
        )
    }
}

/// Registers `odemorph.bench`'s native half.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Sweep>()?;
    Ok(())
}
