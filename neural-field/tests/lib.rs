//! Integration tests of `neural-field` (one binary).

mod common;
mod network_grads;
mod ops_grad;
mod paths;
mod safety;
mod trainer;
mod training;
