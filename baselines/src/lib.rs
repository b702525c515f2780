#![doc = include_str!("../README.md")]

pub mod demo;
pub mod dmp;
pub mod error;

pub use demo::{Demonstration, MotionModel, training_data};
pub use dmp::{Dmp, DmpConfig, DmpScaling, DmpSet, fit_dmps};
pub use error::BaselineError;
/// The training data of every trained model of the workspace (SDS-EF here).
pub use lasa_data::TrainingData;
pub mod sdsef;
/// What SDS-EF's training observer sees after every epoch, why training stopped, and what it
/// did (the workspace's one training report, the ODE method's too).
pub use neural_field::trainer::{Progress, TerminationReason, TrainReport};
pub use sdsef::{SDSEF_NUMERICS, SdsEf, SdsEfConfig, fit_sdsef};
pub mod preprocess;
pub use preprocess::{
    OfficialPreprocessing, Preprocessed, official_lasa_preprocessing, savitzky_golay,
};
