//! Adam, gradient-norm clipping and learning-rate schedules.

use serde::{Deserialize, Serialize};

/// Adam's hyper-parameters (Kingma & Ba 2015); `weight_decay` is decoupled (AdamW style):
/// θ ← θ − lr · (m̂ / (√v̂ + ε) + λ θ).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct AdamConfig {
    /// Learning rate.
    pub lr: f64,
    /// First-moment decay β₁.
    pub beta1: f64,
    /// Second-moment decay β₂.
    pub beta2: f64,
    /// ε in the denominator.
    pub eps: f64,
    /// Decoupled weight decay λ (0 disables it).
    pub weight_decay: f64,
}

impl Default for AdamConfig {
    /// lr 1e-3, β₁ 0.9, β₂ 0.999, ε 1e-8, no weight decay.
    fn default() -> Self {
        Self {
            lr: 1e-3,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            weight_decay: 0.0,
        }
    }
}

/// The Adam optimiser's state (moment estimates and step count).
#[derive(Clone, Debug)]
pub struct Adam {
    /// Hyper-parameters; `config.lr` may be changed between steps (see [`LrSchedule`]).
    pub config: AdamConfig,
    m: Vec<f64>,
    v: Vec<f64>,
    t: u64,
}

impl Adam {
    /// A fresh optimiser (moments sized on the first step).
    pub fn new(config: AdamConfig) -> Self {
        Self {
            config,
            m: Vec::new(),
            v: Vec::new(),
            t: 0,
        }
    }

    /// Number of steps taken.
    pub fn steps(&self) -> u64 {
        self.t
    }

    /// One update of `params` with gradient `grad`:
    /// m ← β₁m + (1−β₁)g, v ← β₂v + (1−β₂)g², θ ← θ − lr (m/(1−β₁ᵗ)) / (√(v/(1−β₂ᵗ)) + ε) − lr λ θ.
    ///
    /// # Panics
    /// If `grad.len() != params.len()` or the length changes between steps.
    #[track_caller]
    pub fn step(&mut self, params: &mut [f64], grad: &[f64]) {
        assert_eq!(
            params.len(),
            grad.len(),
            "Adam::step: params and grad lengths differ"
        );
        if self.m.is_empty() {
            self.m = vec![0.0; params.len()];
            self.v = vec![0.0; params.len()];
        }
        assert_eq!(
            self.m.len(),
            params.len(),
            "Adam::step: parameter count changed"
        );
        self.t += 1;
        let c = self.config;
        let bc1 = 1.0 - c.beta1.powi(self.t as i32);
        let bc2 = 1.0 - c.beta2.powi(self.t as i32);
        for (((p, &g), m), v) in params
            .iter_mut()
            .zip(grad)
            .zip(&mut self.m)
            .zip(&mut self.v)
        {
            *m = c.beta1 * *m + (1.0 - c.beta1) * g;
            *v = c.beta2 * *v + (1.0 - c.beta2) * g * g;
            let mh = *m / bc1;
            let vh = *v / bc2;
            *p -= c.lr * (mh / (vh.sqrt() + c.eps) + c.weight_decay * *p);
        }
    }

    /// Forgets the moments and the step count.
    pub fn reset(&mut self) {
        self.m.clear();
        self.v.clear();
        self.t = 0;
    }
}

/// Scales `grad` in place so its Euclidean norm is at most `max_norm`; returns the norm before
/// clipping. A non-finite norm leaves `grad` untouched (the caller should reject the step).
pub fn clip_grad_norm(grad: &mut [f64], max_norm: f64) -> f64 {
    let norm = grad.iter().map(|g| g * g).sum::<f64>().sqrt();
    if norm.is_finite() && norm > max_norm && norm > 0.0 {
        let s = max_norm / norm;
        grad.iter_mut().for_each(|g| *g *= s);
    }
    norm
}

/// A learning-rate schedule over a run of `total` steps (counted from 0), as a multiple of the
/// base rate, so that one schedule serves runs of any length. The one schedule type of the
/// workspace: the ODE trainer and SDS-EF both use it.
///
/// ```
/// use neural_field::LrSchedule;
/// let cosine = LrSchedule::Cosine { final_fraction: 0.1 };
/// assert_eq!(cosine.lr(1e-2, 0, 101), 1e-2);
/// assert!((cosine.lr(1e-2, 100, 101) - 1e-3).abs() < 1e-18); // the last step
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum LrSchedule {
    /// The base rate throughout.
    Constant,
    /// Multiply by `factor` every `every` steps: base · factor^⌊k / every⌋.
    Step {
        /// Steps between decays (≥ 1).
        every: usize,
        /// Multiplier per decay.
        factor: f64,
    },
    /// Cosine decay from the base rate to `final_fraction` × base at the last step:
    /// f + (1 − f) (1 + cos(π min(k, T) / T)) / 2 times base, T = total − 1.
    Cosine {
        /// Fraction of the base rate reached at the end.
        final_fraction: f64,
    },
}

impl LrSchedule {
    /// The multiplier of the base rate at `step` of a run of `total` steps.
    pub fn factor(&self, step: usize, total: usize) -> f64 {
        match *self {
            Self::Constant => 1.0,
            Self::Step { every, factor } => factor.powi((step / every.max(1)) as i32),
            Self::Cosine { final_fraction } => {
                let t = total.saturating_sub(1).max(1);
                let x = step.min(t) as f64 / t as f64;
                final_fraction
                    + (1.0 - final_fraction) * 0.5 * (1.0 + (std::f64::consts::PI * x).cos())
            }
        }
    }

    /// The learning rate at `step` of a run of `total` steps for base rate `base`.
    pub fn lr(&self, base: f64, step: usize, total: usize) -> f64 {
        base * self.factor(step, total)
    }
}
