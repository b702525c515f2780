#![doc = include_str!("../README.md")]

pub mod ablation;
pub mod compare;
pub mod fields;
pub mod plot;
pub mod report;
pub mod stats;
pub mod streamlines;
pub mod sweep;
pub mod trial;
