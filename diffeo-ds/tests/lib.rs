//! Integration tests of `diffeo-ds`: one binary, one module per property.

mod arrays;
mod batch;
mod common;
mod equilibrium;
mod goal;
mod gradient;
mod invertibility;
mod jacobian;
mod model_file;
mod precision;
mod speed;
mod training;
mod trajectory;
