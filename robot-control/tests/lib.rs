//! Integration tests of `robot-control`: the controller against a kinematic simulation of the
//! arm, its stop ramp, and its refusals; the simulation itself and its reach trials.

mod common;
mod errors;
mod model_file;
mod sim;
mod simulation;
