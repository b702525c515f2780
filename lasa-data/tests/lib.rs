//! Integration tests of `lasa-data` (one binary; submodules by topic).

mod corrupt;
mod demos;
mod load;
mod preprocess;
mod shapes;
mod uncompressed;
