//! `odemorph`: learn provably stable motions as ODE-driven diffeomorphic dynamical systems.
//!
//! The library half of the command-line tool: training settings ([`settings`]), the LASA
//! pipeline ([`pipeline`]), the comparison with the baselines ([`compare`]), figures ([`plot`])
//! and the progress bar ([`progress`]). The subcommands in `src/cli/` compose these.

pub mod compare;
pub mod pipeline;
pub mod plot;
pub mod progress;
pub mod settings;
