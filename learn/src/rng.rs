//! SplitMix64 (Steele, Lea & Flood 2014): the one small deterministic generator the CLI uses
//! for query points, trial starts and check starts, so a seed reproduces a run bit for bit.

/// The SplitMix64 increment (the golden ratio in 64-bit fixed point).
pub const GOLDEN: u64 = 0x9E37_79B9_7F4A_7C15;

/// A SplitMix64 stream.
#[derive(Debug, Clone)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// A stream starting from `state`.
    pub fn new(state: u64) -> Self {
        Self(state)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(GOLDEN);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1) with 53 random bits.
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [−1, 1).
    ///
    /// ```
    /// let mut r = learn::rng::SplitMix64::new(7);
    /// let v: Vec<f64> = (0..1000).map(|_| r.symmetric()).collect();
    /// assert!(v.iter().all(|x| (-1.0..1.0).contains(x)));
    /// assert!(v.iter().any(|x| *x < -0.9) && v.iter().any(|x| *x > 0.9));
    /// ```
    pub fn symmetric(&mut self) -> f64 {
        2.0 * self.unit() - 1.0
    }
}
