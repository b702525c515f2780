//! `odemorph lasa-bench`: train and evaluate the ODE method and the baselines (SDS-EF, DMP) on
//! many shapes × seeds under the reproduction and generalisation protocols; CSV and Markdown
//! tables, the exported rollouts and Fig. 6-style box plots.

use std::sync::Mutex;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use lasa_bench::compare::{BenchShape, Interrupted, Job, Trial};
use lasa_bench::sweep::{Sweep, SweepArgs};
use learn::progress;
use rayon::prelude::*;

use super::train::prepare_out_dir;

/// Runs `odemorph lasa-bench`.
pub fn run(args: &SweepArgs) -> Result<()> {
    let sweep = args.sweep()?;
    prepare_out_dir(&sweep.out)?;
    sweep.write_config()?;
    if args.resume || args.report_only {
        // A trials archive that cannot be read fails the run here, not every job.
        sweep.read_archives()?;
    }
    progress::install_ctrlc();

    let benches: Vec<BenchShape> = sweep
        .shapes
        .iter()
        .map(|&s| BenchShape::load(s, sweep.preprocessing))
        .collect::<Result<_>>()?;
    let bench_of = |job: &Job| benches.iter().find(|b| b.shape == job.shape);
    let jobs = sweep.jobs();
    let total = jobs.len();
    let done = Mutex::new(0usize);
    let start = Instant::now();
    // Per job: the trial, or the job with no saved trial (report-only, or stopped by Ctrl-C),
    // or an error.
    let results: Vec<Result<std::result::Result<Trial, Job>>> = jobs
        .par_iter()
        .map(|job| {
            // Saved trials are read only when they may be reused.
            let found = (args.resume || args.report_only)
                .then(|| sweep.reusable(job))
                .transpose()?
                .flatten();
            let trial = match found {
                Some(trial) => trial,
                None if args.report_only || progress::interrupted() => return Ok(Err(*job)),
                None => {
                    let bench = bench_of(job).context("a shape outside the sweep")?;
                    match sweep.run_job(job, bench, &progress::interrupted) {
                        Ok(trial) => trial,
                        // Stopped by Ctrl-C: not run, like the jobs that had not started.
                        Err(e) if e.is::<Interrupted>() => return Ok(Err(*job)),
                        Err(e) => return Err(e),
                    }
                }
            };
            let mut d = done.lock().unwrap_or_else(|e| e.into_inner());
            *d += 1;
            eprintln!("[{}/{total}] {}", *d, Sweep::summary(job, &trial));
            Ok(Ok(trial))
        })
        .collect();
    // A failed job does not discard the others: the tables are written from what succeeded,
    // the failures are listed, and the command fails at the end.
    let mut trials = Vec::new();
    let mut failures = Vec::new();
    let mut not_run = Vec::new();
    for r in results {
        match r {
            Ok(Ok(t)) => trials.push(t),
            Ok(Err(job)) => not_run.push(job),
            Err(e) => failures.push(format!("{e:#}")),
        }
    }
    let wall = (!args.report_only).then(|| start.elapsed().as_secs_f64());
    let md = sweep.write_report(&trials, &failures, &not_run, wall)?;
    out!("{md}")?;
    outln!("wrote {}", args.out.display())?;
    // A Ctrl-C that came after the last job changes nothing.
    if progress::interrupted() && !not_run.is_empty() {
        bail!(
            "interrupted: {} of {total} jobs have a saved trial, {} not run{}; `--resume` goes on \
             from the saved ones",
            trials.len(),
            not_run.len(),
            if failures.is_empty() {
                String::new()
            } else {
                format!(", {} failed: {}", failures.len(), failures.join("; "))
            }
        );
    }
    if !failures.is_empty() {
        bail!(
            "{} of {total} jobs failed (the tables hold the others): {}",
            failures.len(),
            failures.join("; ")
        );
    }
    Ok(())
}
