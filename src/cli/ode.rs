//! `odemorph ode`: one solver on one canonical problem, JSON on stdout.
//!
//! ```text
//! odemorph ode --method NAME --problem NAME [--steps N | --rtol R --atol A] [--t-end T]
//! ```
//!
//! Fixed-step methods need `--steps`; adaptive methods use `--rtol`/`--atol` (defaults 1e-6 and
//! 1e-9) unless `--steps` asks for a fixed-step run of the same tableau.

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use ode_solvers::problems::Problem;
use ode_solvers::{
    AdaptiveOptions, AdaptiveSolver, Controller, FixedStepper, FixedSteps, Method, Stats,
};
use serde::Serialize;

/// Arguments of `odemorph ode`.
#[derive(Debug, Args)]
pub struct OdeArgs {
    /// Method: euler, midpoint, heun2, heun3, rk4 (Kutta's 3/8 rule, as torchdiffeq's `rk4`;
    /// alias rk4-38), rk4-classic (the classic RK4), adaptive-heun, fehlberg2, bosh3, dopri5,
    /// dopri8.
    #[arg(long)]
    method: Method,
    /// Problem: linear, exponential, arenstorf, lorenz, vanderpol, brusselator, kepler.
    #[arg(long, value_parser = |name: &str| Problem::by_name(name))]
    problem: Problem,
    /// Number of fixed steps (required for fixed-step methods).
    #[arg(long)]
    steps: Option<usize>,
    /// Relative tolerance (adaptive methods; default 1e-6).
    #[arg(long, allow_negative_numbers = true)]
    rtol: Option<f64>,
    /// Absolute tolerance (adaptive methods; default 1e-9).
    #[arg(long, allow_negative_numbers = true)]
    atol: Option<f64>,
    /// End time (default: the problem's span).
    #[arg(long, allow_negative_numbers = true)]
    t_end: Option<f64>,
    /// Initial step size (adaptive; default: Hairer's initial-step algorithm).
    #[arg(long, allow_negative_numbers = true)]
    h0: Option<f64>,
    /// Step-size controller (adaptive).
    #[arg(long, value_enum, default_value_t = ControllerArg::I)]
    controller: ControllerArg,
}

/// Controller choice on the command line.
#[derive(Debug, Clone, Copy, ValueEnum)]
enum ControllerArg {
    /// Integral controller.
    I,
    /// Hairer's PI controller (β = 0.04).
    Pi,
}

/// The JSON printed on success.
#[derive(Debug, Serialize)]
struct OdeReport {
    method: &'static str,
    problem: &'static str,
    t_end: f64,
    y_end: Vec<f64>,
    nfev: usize,
    steps: usize,
    accepted: usize,
    rejected: usize,
}

/// Runs the subcommand and prints its JSON report.
///
/// # Errors
/// Unknown method or problem names (listing the valid ones), inconsistent options, or a failed
/// solve.
pub fn run(args: &OdeArgs) -> Result<()> {
    let report = solve(args)?;
    outln!("{}", serde_json::to_string_pretty(&report)?)?;
    Ok(())
}

fn solve(args: &OdeArgs) -> Result<OdeReport> {
    let method = args.method;
    let problem = args.problem.clone();
    let t_end = args.t_end.unwrap_or(problem.t1);
    if !t_end.is_finite() {
        bail!("--t-end must be finite, got {t_end}");
    }
    let tolerances = args.rtol.is_some() || args.atol.is_some() || args.h0.is_some();
    let mut y = problem.y0.clone();
    let stats: Stats = match args.steps {
        Some(_) if tolerances => bail!("--steps cannot be combined with --rtol/--atol/--h0"),
        Some(n) => FixedStepper::new(method.tableau(), problem.dim())
            .solve(
                problem.rhs_fn(),
                problem.t0,
                t_end,
                &mut y,
                FixedSteps::Count(n),
            )
            .with_context(|| format!("{method} on {}", problem.name))?,
        None if !method.is_adaptive() => {
            bail!("`{method}` is a fixed-step method: give --steps N")
        }
        None => {
            let defaults = AdaptiveOptions::default();
            let opts = AdaptiveOptions {
                rtol: args.rtol.unwrap_or(defaults.rtol),
                atol: args.atol.unwrap_or(defaults.atol),
                h0: args.h0,
                controller: match args.controller {
                    ControllerArg::I => Controller::Integral,
                    ControllerArg::Pi => Controller::hairer_pi(),
                },
                ..defaults
            };
            AdaptiveSolver::new(method.tableau(), problem.dim(), opts)?
                .solve(problem.rhs_fn(), problem.t0, t_end, &mut y)
                .with_context(|| format!("{method} on {}", problem.name))?
        }
    };
    Ok(OdeReport {
        method: method.name(),
        problem: problem.name,
        t_end,
        y_end: y,
        nfev: stats.nfev,
        steps: stats.steps,
        accepted: stats.accepted,
        rejected: stats.rejected,
    })
}
