#![doc = include_str!("../README.md")]
#![deny(clippy::float_cmp)]

mod config;
mod controller;
mod error;
mod limiter;
pub mod sim;

pub use config::{CommandMode, ControllerConfig, LimitMargins};
pub use controller::{Command, Controller};
pub use error::ControlError;

/// Re-exported: the model file and its frame.
pub use diffeo_ds;
/// Re-exported: the arm, its tools and limits.
pub use franka_kin;
