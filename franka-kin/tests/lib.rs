//! Integration tests of `franka-kin` (one binary, several modules).

mod analytic_ik;
mod common;
mod errors;
mod fk;
mod jacobian;
mod position_ik;
mod simulator;
mod velocity_ik;
