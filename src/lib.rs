//! `odemorph`: learn provably stable motions as ODE-driven diffeomorphic dynamical systems.
//!
//! The library half of the command-line tool: training settings ([`settings`]) and the fixed
//! sets of names they and the flags take ([`names`]), the demonstrations a model trains on and
//! records, from LASA or recorded files ([`demos`]), the training and scoring pipeline
//! ([`pipeline`]), the
//! comparison with the baselines ([`compare`]) and its report ([`report`]), the ablations
//! ([`ablation`]), summary statistics ([`stats`]), figures ([`plot`]) and their streamlines
//! ([`streamlines`]), the progress bar ([`progress`]), CSV output ([`csv_table`]) and one
//! seeded generator ([`rng`]). The subcommands in `src/cli/` parse arguments, call these and
//! write what they return.
//!
//! ```
//! use odemorph::settings::TrainSettings;
//! // The keys of `config.toml`; missing ones take the defaults.
//! let s = TrainSettings::from_toml("iterations = 10\nwidth = 8").unwrap();
//! assert_eq!((s.iterations, s.width), (10, 8));
//! assert!(TrainSettings::from_toml("iters = 10").is_err()); // unknown keys are errors
//! ```

pub mod ablation;
pub mod compare;
pub mod csv_table;
pub mod demos;
pub mod names;
pub mod pipeline;
pub mod plot;
pub mod progress;
pub mod report;
pub mod rng;
pub mod settings;
pub mod stats;
pub mod streamlines;
