//! Integration tests of `ode-solvers` (one test binary, submodules by topic).

mod adaptive;
mod convergence;
mod errors;
mod grid;
mod properties;
mod states;
mod tableaus;

/// Max-norm distance of two equally long slices.
pub fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}
