#![doc = include_str!("../README.md")]

mod data;
mod demos;
mod error;
mod files;
mod load;
mod mat5;
mod preprocess;
mod shape;
mod training_data;

pub use data::{Demo, ShapeData};
pub use demos::{
    DemoError, DemoSet, DemoSource, EndTolerance, INITIAL_REST_FRACTION, Layout, MAX_DIM, MIN_DIM,
    MIN_SAMPLES, NormalizedSet, Place, QUATERNION_NORM_TOLERANCE, Trajectory,
    UNIFORM_STEP_TOLERANCE, sha256_of_files,
};
pub use error::LasaError;
pub use files::{
    DemoFile, DemoFiles, expand_paths, npy_bytes, parse_csv, parse_npy, read_demo_files,
};
pub use load::{LASA_DIR_ENV, load_file, load_from, parse_mat};
#[cfg(feature = "bundled")]
pub use load::{bundled_bytes, bundled_path, load, load_all};
pub use preprocess::{DemoSplit, Normalized, Split, StartTransient};
pub use shape::{ParseShapeError, Shape};
pub use training_data::{DataError, DemoSpan, TrainingData};
#[cfg(feature = "ndarray")]
pub use training_data::{DemoArrays, row_major};
