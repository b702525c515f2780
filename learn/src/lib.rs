#![doc = include_str!("../README.md")]

pub mod csv_table;
pub mod demos;
pub mod names;
pub mod pipeline;
pub mod progress;
pub mod rng;
pub mod settings;
