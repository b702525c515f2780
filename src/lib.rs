//! `odemorph`: learn provably stable motions as ODE-driven diffeomorphic dynamical systems.
//!
//! The library half of the command-line tool: training settings ([`settings`]), the LASA
//! pipeline ([`pipeline`]), the comparison with the baselines ([`compare`]), figures ([`plot`])
//! the progress bar ([`progress`]) and CSV output ([`csv_table`]). The subcommands in `src/cli/` compose these.

pub mod compare;
pub mod csv_table;
pub mod pipeline;
pub mod plot;
pub mod progress;
pub mod rng;
pub mod settings;
