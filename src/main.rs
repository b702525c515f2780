//! `odemorph`: learn provably stable motions as ODE-driven diffeomorphic dynamical systems.
//!
//! The command-line entry point; each subcommand lives in its own module under `cli/`.

mod cli;

use clap::error::ErrorKind;
use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// mimalloc keeps freed pages for reuse: training allocates and frees a tape per solver step,
/// which the system allocator returned to the OS and page-faulted back in every step.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// Command-line interface.
#[derive(Debug, Parser)]
#[command(name = "odemorph", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
enum Command {
    /// Run one ODE solver on a canonical test problem and print the result as JSON.
    Ode(cli::ode::OdeArgs),
    /// Train on a LASA shape or recorded demonstrations; write model, config, metrics, rollouts
    /// and the field figure.
    Train(cli::train::TrainArgs),
    /// Metrics (MSE, SEA, DTW, endpoint error) of a saved model on the data it records.
    Eval(cli::eval::EvalArgs),
    /// The learned velocity f(x) of a saved model at one point, as JSON.
    Field(cli::field::FieldArgs),
    /// Train and evaluate many LASA shapes × seeds; tables and a box plot.
    LasaBench(lasa_bench::sweep::SweepArgs),
    /// The learned fields of many LASA shapes in one PNG, from `lasa-bench --save-models`.
    FieldsGrid(cli::fields_grid::FieldsGridArgs),
    /// The paper's ablations: solvers, architectures, Jacobian computation.
    Ablate(cli::ablate::AblateArgs),
    /// Franka (Panda or FR3) forward kinematics: pose (row-major 4×4) and 6×7 Jacobian as JSON.
    Fk(cli::kin::FkArgs),
    /// Franka (Panda or FR3) inverse kinematics: a joint vector within limits as JSON.
    Ik(cli::kin::IkArgs),
    /// Learn a 3-D Cartesian DS from one demonstration and run it on a kinematically simulated Franka at 1 kHz.
    Reach(cli::reach::ReachArgs),
    /// Convergence and Lyapunov check of a saved model from random and far-away starts (JSON).
    Check(cli::check::CheckArgs),
    /// Re-save a version-1 model file (no checksum) as version 2, with a checksum.
    UpgradeModel(cli::upgrade::UpgradeArgs),
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        // A value outside a fixed set of names is one line, like every other input error:
        // clap's first line names the flag, the value and the valid names.
        Err(e) if e.kind() == ErrorKind::ValueValidation => {
            let text = e.render().to_string();
            eprintln!("{}", text.lines().next().unwrap_or_default());
            return ExitCode::from(2);
        }
        Err(e) => e.exit(),
    };
    let result = match &cli.command {
        Command::Ode(args) => cli::ode::run(args),
        Command::Train(args) => cli::train::run(args),
        Command::Eval(args) => cli::eval::run(args),
        Command::Field(args) => cli::field::run(args),
        Command::LasaBench(args) => cli::bench::run(args),
        Command::FieldsGrid(args) => cli::fields_grid::run(args),
        Command::Ablate(args) => cli::ablate::run(args),
        Command::Fk(args) => cli::kin::run_fk(args),
        Command::Ik(args) => cli::kin::run_ik(args),
        Command::Reach(args) => cli::reach::run(args),
        Command::Check(args) => cli::check::run(args),
        Command::UpgradeModel(args) => cli::upgrade::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        // The reader closed the pipe (`odemorph … | head`): it has what it wanted.
        Err(e) if is_broken_pipe(&e) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            // A command that Ctrl-C kept from finishing exits as one stopped by SIGINT does.
            if learn::progress::interrupted() {
                ExitCode::from(130)
            } else {
                ExitCode::FAILURE
            }
        }
    }
}

/// Whether an error comes from writing into a pipe whose reader has gone.
fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|cause| {
        cause
            .downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}
