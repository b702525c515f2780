#![doc = include_str!("../README.md")]
#![deny(clippy::float_cmp)]

mod error;
mod options;
pub mod problems;
mod slice;
mod solve;
pub mod state;
mod stepper;
mod tableau;

pub use error::SolveError;
pub use options::{AdaptiveOptions, Controller, FixedSteps, Stats, StepGrid};
pub use slice::{AdaptiveSolver, FixedStepper};
pub use solve::{Solution, Trajectory, rk_step, solve_adaptive, solve_adaptive_at, solve_fixed};
pub use state::{ErrorNorm, State, VectorSpace};
pub use tableau::method::{Method, UnknownMethod};
pub use tableau::{Interpolant, TABLEAU_TOLERANCE, Tableau, TableauError};
