#![doc = include_str!("../README.md")]

mod arrays;
mod autograd;
mod ds;
mod error;
mod flow;
mod goal;
mod integration;
mod model_file;
pub mod pose;
mod rollout;
mod speed;
mod stability;
mod tape_flow;
mod train;
mod trajectory;

pub use autograd::inverse_flow_with_jacobian;
pub use ds::{BATCH_CHUNK, DiffeoDs, JacobianMode, LatentDynamics};
pub use error::DsError;
pub use flow::{Flow, FlowJacobian, FlowWorkspace};
pub use goal::MovedGoal;
pub use integration::Integration;
pub use lasa_data::{DataError, DemoArrays, DemoSpan, TrainingData};
pub use model_file::{
    DataRecord, DataSource, Frame, MODEL_FORMAT, MODEL_VERSION, Normalization, SavedModel,
    write_atomically,
};
pub use rollout::{Rollout, RolloutConfig, TimeStepper};
pub use speed::speed_network;
pub use stability::{PathCheck, PathOutcome, check_paths, error_chain};
pub use train::{
    LrSchedule, Minibatch, Monitor, Precision, Progress, Session, TerminationReason, TrainConfig,
    TrainReport, loss, loss_and_gradient, loss_and_gradient_sharded, loss_and_gradient_sharded_in,
    rollout_area, rollout_error, rollout_error_and_area, train,
};
pub use trajectory::{
    SOLUTION_TIMES, TrajectoryLoss, solution_error, trajectory_loss, trajectory_loss_and_gradient,
    trajectory_loss_and_gradient_in,
};

/// Re-exported for the array APIs.
pub use ndarray;
/// Re-exported so users can build fields and pick solvers without naming the leaf crates.
pub use neural_field;
/// Re-exported so users can pick solvers without naming the leaf crate.
pub use ode_solvers;
