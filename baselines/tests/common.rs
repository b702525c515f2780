//! Shared helpers: LASA shapes as flat row-major demonstrations.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use baselines::Demonstration;
use lasa_data::Shape;

/// A shape normalised with the project's normalisation, as flat (positions, velocities) per
/// demo, and its dt per demo.
pub struct FlatShape {
    pub demos: Vec<(Vec<f64>, Vec<f64>, f64)>,
}

impl FlatShape {
    pub fn load(shape: Shape, subsample: Option<usize>) -> Self {
        let mut data = lasa_data::load(shape).expect("LASA shape loads");
        if let Some(n) = subsample {
            data = data.subsample_to(n).expect("subsample");
        }
        let norm = data.normalize().expect("normalise");
        let demos = norm
            .data
            .demos
            .iter()
            .map(|d| (d.pos_flat(), d.vel_flat(), d.dt))
            .collect();
        Self { demos }
    }

    pub fn demonstrations(&self) -> Vec<Demonstration<'_>> {
        self.demos
            .iter()
            .map(|(p, v, dt)| Demonstration::new(p, v, *dt))
            .collect()
    }
}

/// A deterministic pseudo-random stream in [−1, 1), from the seeded ChaCha8 generator the
/// crate itself uses.
pub struct Stream(ChaCha8Rng);

impl Stream {
    /// The stream of `seed`.
    pub fn new(seed: u64) -> Self {
        Self(ChaCha8Rng::seed_from_u64(seed))
    }

    pub fn next(&mut self) -> f64 {
        self.0.random_range(-1.0..1.0)
    }
}
