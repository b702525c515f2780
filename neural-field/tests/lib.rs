//! Integration tests of `neural-field` (one binary).

mod common;
mod f32_tape;
mod network_grads;
mod ops_grad;
mod paths;
mod safety;
mod trainer;
mod training;
