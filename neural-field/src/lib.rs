#![doc = include_str!("../README.md")]

pub mod activation;
pub mod dense;
mod few_rows;
mod fma;
pub mod io;
pub mod matrix;
pub mod network;
pub mod optim;
mod pool;
mod real;
pub mod tape;
pub mod trainer;

pub use activation::{Activation, UnknownActivation};
pub use few_rows::on_worker;
pub use io::{FORMAT_VERSION, SaveError, SavedNetwork};
pub use matrix::Matrix;
pub use network::{
    Architecture, Init, LAYER_NORM_EPS, NetParams, Network, NetworkError, NetworkSpec,
    SpectralNorm, Workspace,
};
pub use optim::{Adam, AdamConfig, LrSchedule, clip_grad_norm};
pub use real::Real;
pub use tape::{Gradients, Tape, TapeError, Var};
