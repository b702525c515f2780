//! Subcommand implementations.

pub mod ablate;
pub mod bench;
pub mod check;
pub mod eval;
pub mod field;
pub mod kin;
pub mod ode;
pub mod reach;
pub mod train;
pub mod upgrade;
