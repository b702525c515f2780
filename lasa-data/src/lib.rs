#![doc = include_str!("../README.md")]

mod data;
mod error;
mod mat5;
mod preprocess;
mod shape;

pub use data::{
    Demo, LASA_DIR_ENV, ShapeData, bundled_bytes, bundled_path, load, load_all, load_file,
    load_from, parse_mat,
};
pub use error::LasaError;
pub use preprocess::{DemoSplit, Normalized, Split, StartTransient};
pub use shape::{ParseShapeError, Shape};
