#![doc = include_str!("../README.md")]

mod data;
mod demos;
mod error;
mod files;
mod mat5;
mod preprocess;
mod shape;

pub use data::{
    Demo, LASA_DIR_ENV, ShapeData, bundled_bytes, bundled_path, load, load_all, load_file,
    load_from, parse_mat,
};
pub use demos::{
    DemoError, DemoSet, DemoSource, EndTolerance, INITIAL_REST_FRACTION, Layout, MAX_DIM, MIN_DIM,
    MIN_SAMPLES, NormalizedSet, Place, QUATERNION_NORM_TOLERANCE, Trajectory,
    UNIFORM_STEP_TOLERANCE, sha256_of_files,
};
pub use error::LasaError;
pub use files::{
    DemoFile, DemoFiles, expand_paths, npy_bytes, parse_csv, parse_npy, read_demo_files,
};
pub use preprocess::{DemoSplit, Normalized, Split, StartTransient};
pub use shape::{ParseShapeError, Shape};
