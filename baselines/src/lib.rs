#![doc = include_str!("../README.md")]

pub mod demo;
pub mod dmp;
pub mod error;

pub use demo::{Demonstration, MotionModel};
pub use dmp::{Dmp, DmpConfig, DmpScaling, DmpSet, fit_dmps};
pub use error::BaselineError;
pub mod sdsef;
pub use sdsef::{FitReport, SDSEF_NUMERICS, SdsEf, SdsEfConfig, TrainingData, fit_sdsef};
pub mod preprocess;
pub use preprocess::{
    OfficialPreprocessing, Preprocessed, official_lasa_preprocessing, savitzky_golay,
};
