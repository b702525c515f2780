//! `odemorph`: learn provably stable motions as ODE-driven diffeomorphic dynamical systems.
//!
//! The library half of the command-line tool: training settings ([`settings`]), the LASA
//! pipeline ([`pipeline`]), the comparison with the baselines ([`compare`]), figures ([`plot`]),
//! the progress bar ([`progress`]), CSV output ([`csv_table`]) and one seeded generator
//! ([`rng`]). The subcommands in `src/cli/` compose these.
//!
//! ```
//! use odemorph::settings::TrainSettings;
//! // The keys of `config.toml`; missing ones take the defaults.
//! let s = TrainSettings::from_toml("iterations = 10\nwidth = 8").unwrap();
//! assert_eq!((s.iterations, s.width), (10, 8));
//! assert!(TrainSettings::from_toml("iters = 10").is_err()); // unknown keys are errors
//! ```

pub mod compare;
pub mod csv_table;
pub mod pipeline;
pub mod plot;
pub mod progress;
pub mod rng;
pub mod settings;
