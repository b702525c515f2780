//! SDS-EF: stable dynamical systems by Euclideanizing flows (Rana, Li & Fox, L4DC 2020),
//! reimplemented from the paper and the documented defaults of its official release.
//!
//! **Diffeomorphism.** ψ: x ↦ y is a stack of `blocks` affine coupling blocks (RealNVP). Block k
//! has a binary mask m (mᵢ = (i + k) mod 2: block 0 keeps the odd coordinates, and the masks
//! alternate) and, with u = m ⊙ x,
//!
//!   ψ_k(x) = x ⊙ exp(s_k(u)) + t_k(u),  s_k(u) = (1 − m) ⊙ W_sᵀ cos(Ω_s u + b_s),
//!   t_k(u) = (1 − m) ⊙ W_tᵀ cos(Ω_t u + b_t),
//!
//! each of s and t a random-Fourier-feature layer: a fixed random projection Ω (`features × d`,
//! entries N(0, 1)/σ) and phase b (U(0, 2π)), cos, then a trainable bias-free linear layer W
//! (`features × d`) initialised to zero, so ψ starts as the identity. The kept coordinates pass
//! through, so the inverse is analytic: x = (y − t_k(u)) ⊙ exp(−s_k(u)) with u = m ⊙ y, and
//! the block Jacobian is triangular up to a permutation with det = Πᵢ exp(s_{k,i}) > 0.
//!
//! **Dynamics.** With y* = ψ(x*), the latent system is unit-speed descent of ‖y − y*‖,
//! ẏ = −(y − y*)/‖y − y*‖ (evaluated as −(y − y*)/√(‖y − y*‖² + ε²), ε = 1e-12), pulled back
//! and scaled by a learned positive speed:
//!
//!   f(x) = (exp(σ(x)) + ε) · J_ψ(x)⁻¹ ẏ(ψ(x)),
//!
//! σ an MLP ℝᵈ → ℝ (2 hidden layers of 100 by default), a [`neural_field::Network`] on `[x]`
//! with one output ([`SdsEf::speed_net`]). f(x*) = 0 exactly, and
//! V(x) = ‖ψ(x) − y*‖ decreases at unit rate along the continuous flow.
//!
//! **Training.** Smooth-L1 (Huber) loss on velocities, mean over all samples and coordinates;
//! Adam with learning rate 1e-4, L2 weight decay 1e-10 added to the gradient (as
//! `torch.optim.Adam(weight_decay=…)` does), gradient-norm clipping to 0.1, full batch, up to
//! 5000 epochs, early stop after 250 epochs without a lower loss, best parameters kept. The
//! loop is the workspace's one trainer (`neural_field::trainer`) with these semantics as its
//! configuration: the loss of every epoch selects (`StepLoss`), weight decay is
//! `WeightDecay::L2`, and a non-finite step ends training (`Stop`). An observer sees every
//! epoch and can stop training (Ctrl-C, a Python callback): the fit then reports it
//! ([`TrainReport::interrupted`]).
//!
//! **Gradients.** J_ψ(x) is carried as d forward tangents through every block on the tape
//! (the coupling nets' input Jacobians are analytic: d sin(z) = cos(z) dz), the pull-back is a
//! per-row d × d solve ([`neural_field::Tape::rows_solve`]), and one reverse sweep seeded with
//! the Huber derivative gives the parameter gradient (reverse over forward).
//!
//! Deviations from the release, all documented: the speed MLP uses ELU (the release's
//! LeakyReLU is not among `neural_field`'s activations; any [`Activation`] can be chosen);
//! F.normalize's y / max(‖y‖, ε) is replaced by the smooth y / √(‖y‖² + ε²) (they differ only
//! for ‖y‖ ≲ ε); training samples that coincide with x* are left out of the gradient (their
//! prediction f(x*) = 0 does not depend on the parameters; their constant loss is counted).

use std::f64::consts::{FRAC_PI_2, TAU};

use neural_field::{Activation, Architecture, Init, Network, NetworkSpec, Workspace};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::demo::{MotionModel, check_rollout_args};
use crate::error::BaselineError;

mod training;

pub use neural_field::trainer::TrainReport;
pub use training::fit_sdsef;

/// Revision of SDS-EF's arithmetic, bumped by every change that moves its results in the last
/// bits (not by changes of speed alone), so that saved benchmark trials of an older revision
/// are recomputed rather than mixed with new ones. 1: libm's sin/cos and unfused coupling nets
/// (to 2026-12-17); 2: the polynomial sin/cos and the fused hidden layer
/// ([`neural_field::Tape::hidden_layer_jvp`]) (to 2026-12-21); 3: the speed MLP is a
/// [`neural_field::Network`], whose tape-free path (used by [`SdsEf::speed`] and so by every
/// rollout) adds the bias after fused multiply-adds. Training's arithmetic is that of 2, bit
/// for bit (the same tape ops); rollouts move in the last bits.
pub const SDSEF_NUMERICS: u32 = 3;

/// Architecture and training settings of SDS-EF. The defaults are the official release's.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SdsEfConfig {
    /// Number of coupling blocks (10).
    pub blocks: usize,
    /// Random Fourier features per scale or translation net (200).
    pub features: usize,
    /// Length scale σ of the random projection (0.45).
    pub length_scale: f64,
    /// Hidden layers of the speed MLP (2).
    pub speed_hidden_layers: usize,
    /// Width of the speed MLP (100).
    pub speed_width: usize,
    /// Activation of the speed MLP (ELU; the release uses LeakyReLU).
    pub speed_activation: Activation,
    /// Maximum number of epochs (full-batch Adam steps) (5000).
    pub epochs: usize,
    /// Adam learning rate (1e-4).
    pub lr: f64,
    /// L2 weight decay added to the gradient (1e-10).
    pub weight_decay: f64,
    /// Gradient-norm clip (0.1).
    pub grad_clip: f64,
    /// Early stop after this many epochs without a lower loss (250).
    pub patience: usize,
    /// Huber threshold β of the smooth-L1 loss (1, PyTorch's default).
    pub huber_beta: f64,
    /// ε of the normalisation and of the speed (1e-12).
    pub eps: f64,
    /// Rows per tape during training (bounds memory; the gradient is the full-batch one) (512).
    pub chunk_rows: usize,
    /// Seed of the random projections and of the speed net's initialisation.
    pub seed: u64,
    /// Wall-clock budget in seconds: stop after the step that exceeds it, keeping the best
    /// parameters evaluated so far (`None`: the epoch count and patience decide). For
    /// comparisons at equal training time; not in the release.
    #[serde(default)]
    pub budget_seconds: Option<f64>,
}

impl Default for SdsEfConfig {
    fn default() -> Self {
        Self {
            blocks: 10,
            features: 200,
            length_scale: 0.45,
            speed_hidden_layers: 2,
            speed_width: 100,
            speed_activation: Activation::Elu,
            epochs: 5000,
            lr: 1e-4,
            weight_decay: 1e-10,
            grad_clip: 0.1,
            patience: 250,
            huber_beta: 1.0,
            eps: 1e-12,
            chunk_rows: 512,
            seed: 0,
            budget_seconds: None,
        }
    }
}

impl SdsEfConfig {
    fn check(&self) -> Result<(), BaselineError> {
        let bad = |m: &str| Err(BaselineError::InvalidConfig(m.into()));
        let pos = |v: f64| v.is_finite() && v > 0.0;
        if self.blocks == 0
            || self.features == 0
            || self.speed_hidden_layers == 0
            || self.speed_width == 0
        {
            return bad("blocks, features and the speed net's layers and width must be at least 1");
        }
        if !(pos(self.length_scale)
            && pos(self.lr)
            && pos(self.grad_clip)
            && pos(self.huber_beta)
            && pos(self.eps))
        {
            return bad("length_scale, lr, grad_clip, huber_beta and eps must be positive");
        }
        if !(self.weight_decay.is_finite() && self.weight_decay >= 0.0) {
            return bad("weight_decay must be non-negative");
        }
        if self.chunk_rows == 0 || self.patience == 0 {
            return bad("chunk_rows and patience must be at least 1");
        }
        if self.budget_seconds.is_some_and(|b| !pos(b)) {
            return bad("budget_seconds must be positive");
        }
        Ok(())
    }
}

/// A trained (or freshly initialised) SDS-EF model.
///
/// It serialises as its config, dimension, goal, random projections and flat parameters, and
/// deserialising checks all of them (lengths, finiteness, the config).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(try_from = "SavedSdsEf", into = "SavedSdsEf")]
pub struct SdsEf {
    config: SdsEfConfig,
    dim: usize,
    goal: Vec<f64>,
    /// Per net (scale of block k at 2k, translation at 2k + 1): Ω, `features × d` row-major.
    omega: Vec<Vec<f64>>,
    /// Per net: the phases b + π/2 (cos z = sin(z + π/2), which lets the tape use its fused
    /// sin-with-tangents node).
    phase: Vec<Vec<f64>>,
    /// The coupling nets' weights W, net after net, each `features × d` row-major.
    coupling: Vec<f64>,
    /// The speed MLP σ: ℝᵈ → ℝ, an MLP on `[x]` (no time input) with one output.
    speed: Network,
    /// ψ(x*), kept in step with the parameters.
    latent_goal: Vec<f64>,
}

/// What a saved [`SdsEf`] holds: everything but what follows from it (the speed net's
/// layout, ψ(x*)).
#[derive(Clone, Debug, Serialize, Deserialize)]
struct SavedSdsEf {
    config: SdsEfConfig,
    dim: usize,
    goal: Vec<f64>,
    omega: Vec<Vec<f64>>,
    phase: Vec<Vec<f64>>,
    params: Vec<f64>,
}

impl From<SdsEf> for SavedSdsEf {
    fn from(m: SdsEf) -> Self {
        let params = m.params();
        Self {
            config: m.config,
            dim: m.dim,
            goal: m.goal,
            omega: m.omega,
            phase: m.phase,
            params,
        }
    }
}

impl TryFrom<SavedSdsEf> for SdsEf {
    type Error = BaselineError;

    fn try_from(s: SavedSdsEf) -> Result<Self, BaselineError> {
        let (d, f) = (s.dim, s.config.features);
        let nets = 2 * s.config.blocks;
        if s.omega.len() != nets
            || s.phase.len() != nets
            || s.omega.iter().any(|o| o.len() != f * d)
            || s.phase.iter().any(|p| p.len() != f)
            || s.omega
                .iter()
                .chain(&s.phase)
                .flatten()
                .any(|v| !v.is_finite())
        {
            return Err(BaselineError::InvalidArgument(
                "the random projections do not match the config".into(),
            ));
        }
        Self::assemble(s.config, s.dim, &s.goal, s.omega, s.phase, &s.params)
    }
}

impl PartialEq for SdsEf {
    fn eq(&self, other: &Self) -> bool {
        self.config == other.config
            && self.dim == other.dim
            && self.goal == other.goal
            && self.omega == other.omega
            && self.phase == other.phase
            && self.coupling == other.coupling
            && self.speed.params() == other.speed.params()
    }
}

/// Box–Muller standard normal.
fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (TAU * u2).cos()
}

impl SdsEf {
    /// A fresh model in ℝ^`dim` with target `goal`: ψ = identity (zero coupling weights), random
    /// projections and speed net drawn from `config.seed`.
    ///
    /// # Errors
    /// [`BaselineError::InvalidConfig`] for a bad config or `dim` = 0;
    /// [`BaselineError::InvalidArgument`] for a bad goal.
    pub fn new(dim: usize, goal: &[f64], config: &SdsEfConfig) -> Result<Self, BaselineError> {
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
        let f = config.features;
        let (mut omega, mut phase) = (Vec::new(), Vec::new());
        for _ in 0..2 * config.blocks {
            omega.push(
                (0..f * dim)
                    .map(|_| normal(&mut rng) / config.length_scale)
                    .collect(),
            );
            phase.push(
                (0..f)
                    .map(|_| TAU * rng.random::<f64>() + FRAC_PI_2)
                    .collect(),
            );
        }
        // The speed net's initial weights come from this stream too, each U(−1/√fan_in,
        // 1/√fan_in), layer by layer (weight, then bias), as the release's PyTorch layers.
        let mut params = vec![0.0; 2 * config.blocks * f * dim];
        for (fan_in, fan_out) in speed_layers(dim, config) {
            let bound = 1.0 / (fan_in as f64).sqrt();
            params.extend(
                (0..fan_in * fan_out + fan_out).map(|_| bound * (2.0 * rng.random::<f64>() - 1.0)),
            );
        }
        Self::assemble(*config, dim, goal, omega, phase, &params)
    }

    /// A model from its parts, checked: `params` are the coupling weights, then the speed
    /// net's.
    fn assemble(
        config: SdsEfConfig,
        dim: usize,
        goal: &[f64],
        omega: Vec<Vec<f64>>,
        phase: Vec<Vec<f64>>,
        params: &[f64],
    ) -> Result<Self, BaselineError> {
        config.check()?;
        if dim == 0 {
            return Err(BaselineError::InvalidConfig(
                "the dimension must be at least 1".into(),
            ));
        }
        check_rollout_args(dim, goal, 1.0)?;
        let speed = Network::new(speed_spec(dim, &config))
            .map_err(|e| BaselineError::InvalidConfig(e.to_string()))?;
        let n_coupling = 2 * config.blocks * config.features * dim;
        if params.len() != n_coupling + speed.num_params() {
            return Err(BaselineError::InvalidArgument(format!(
                "{} parameters for a model with {}",
                params.len(),
                n_coupling + speed.num_params()
            )));
        }
        let mut model = Self {
            config,
            dim,
            goal: goal.to_vec(),
            omega,
            phase,
            coupling: vec![0.0; n_coupling],
            speed,
            latent_goal: Vec::new(),
        };
        model.set_params(params)?;
        Ok(model)
    }

    /// State dimension d.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The target x*.
    pub fn goal(&self) -> &[f64] {
        &self.goal
    }

    /// The configuration.
    pub fn config(&self) -> &SdsEfConfig {
        &self.config
    }

    /// Number of trainable parameters (coupling weights, then the speed MLP's layers, each
    /// weight `fan_in × fan_out` row-major followed by its bias).
    pub fn num_params(&self) -> usize {
        self.coupling.len() + self.speed.num_params()
    }

    /// The flat trainable parameters (a copy, in the order of [`SdsEf::num_params`]).
    pub fn params(&self) -> Vec<f64> {
        let mut p = self.coupling.clone();
        p.extend_from_slice(self.speed.params());
        p
    }

    /// The speed MLP σ (input `[x]`, one output).
    pub fn speed_net(&self) -> &Network {
        &self.speed
    }

    /// Replaces the parameters.
    ///
    /// # Errors
    /// [`BaselineError::InvalidArgument`] for a wrong length or a non-finite value.
    pub fn set_params(&mut self, params: &[f64]) -> Result<(), BaselineError> {
        if params.len() != self.num_params() {
            return Err(BaselineError::InvalidArgument(format!(
                "{} parameters for a model with {}",
                params.len(),
                self.num_params()
            )));
        }
        if params.iter().any(|p| !p.is_finite()) {
            return Err(BaselineError::InvalidArgument(
                "a parameter is not finite".into(),
            ));
        }
        let (coupling, speed) = params.split_at(self.coupling.len());
        self.coupling.copy_from_slice(coupling);
        self.speed.set_params(speed);
        self.latent_goal = self.psi(&self.goal);
        Ok(())
    }

    fn mask(&self, block: usize, i: usize) -> f64 {
        ((i + block) % 2) as f64
    }

    fn coupling_weights(&self, net: usize) -> &[f64] {
        let n = self.config.features * self.dim;
        &self.coupling[net * n..(net + 1) * n]
    }

    /// One coupling net at u: out = (1 − m) ⊙ Wᵀ cos(Ω u + b) and, if asked, ∂out/∂u (d × d).
    fn coupling_net(
        &self,
        block: usize,
        net: usize,
        u: &[f64],
        out: &mut [f64],
        mut jac: Option<&mut [f64]>,
    ) {
        let (d, f) = (self.dim, self.config.features);
        let (om, ph, w) = (
            &self.omega[net],
            &self.phase[net],
            self.coupling_weights(net),
        );
        out.fill(0.0);
        if let Some(j) = jac.as_deref_mut() {
            j.fill(0.0);
        }
        for q in 0..f {
            let z: f64 = ph[q] + (0..d).map(|j| om[q * d + j] * u[j]).sum::<f64>();
            let (a, da) = Activation::Sin.value_d1(z);
            for i in 0..d {
                let wi = w[q * d + i] * (1.0 - self.mask(block, i));
                out[i] += wi * a;
                if let Some(jm) = jac.as_deref_mut() {
                    for j in 0..d {
                        jm[i * d + j] += wi * da * om[q * d + j];
                    }
                }
            }
        }
    }

    /// Block k's scale s and translation t at the point `cur`: both coupling nets at
    /// u = m_k ⊙ cur (written into the caller's buffer `u`), with their Jacobians ∂s/∂u and
    /// ∂t/∂u (d × d) if asked.
    fn block_nets(
        &self,
        k: usize,
        cur: &[f64],
        [u, s, t]: [&mut [f64]; 3],
        jacs: Option<(&mut [f64], &mut [f64])>,
    ) {
        for (i, (ui, c)) in u.iter_mut().zip(cur).enumerate() {
            *ui = self.mask(k, i) * c;
        }
        let (ds, dt) = jacs.unzip();
        self.coupling_net(k, 2 * k, u, s, ds);
        self.coupling_net(k, 2 * k + 1, u, t, dt);
    }

    /// ψ(x), ln det J_ψ(x) = Σ_k Σᵢ s_{k,i} and, if asked, J_ψ(x) (d × d row-major), block by
    /// block (chain rule).
    fn psi_impl(&self, x: &[f64], mut jac: Option<&mut [f64]>) -> (Vec<f64>, f64) {
        let d = self.dim;
        let mut cur = x.to_vec();
        let (mut s, mut t, mut u) = (vec![0.0; d], vec![0.0; d], vec![0.0; d]);
        let (mut ds, mut dt) = (vec![0.0; d * d], vec![0.0; d * d]);
        if let Some(j) = jac.as_deref_mut() {
            j.fill(0.0);
            (0..d).for_each(|i| j[i * d + i] = 1.0);
        }
        let mut jb = vec![0.0; d * d];
        let mut log_det = 0.0;
        for k in 0..self.config.blocks {
            let jacs = jac.is_some().then_some((&mut ds[..], &mut dt[..]));
            self.block_nets(k, &cur, [&mut u, &mut s, &mut t], jacs);
            if let Some(j) = jac.as_deref_mut() {
                for i in 0..d {
                    let e = s[i].exp();
                    for c in 0..d {
                        let m = self.mask(k, c);
                        jb[i * d + c] = if i == c { e } else { 0.0 }
                            + m * (cur[i] * e * ds[i * d + c] + dt[i * d + c]);
                    }
                }
                let prev = j.to_vec();
                for i in 0..d {
                    for c in 0..d {
                        j[i * d + c] = (0..d).map(|l| jb[i * d + l] * prev[l * d + c]).sum();
                    }
                }
            }
            log_det += s.iter().sum::<f64>();
            for i in 0..d {
                cur[i] = cur[i] * s[i].exp() + t[i];
            }
        }
        (cur, log_det)
    }

    /// ψ(x).
    ///
    /// # Panics
    /// If `x.len() != dim`.
    #[track_caller]
    pub fn psi(&self, x: &[f64]) -> Vec<f64> {
        assert_eq!(x.len(), self.dim, "psi: wrong dimension");
        self.psi_impl(x, None).0
    }

    /// ψ(x) and its Jacobian J_ψ(x) (d × d row-major).
    ///
    /// # Panics
    /// If `x.len() != dim`.
    #[track_caller]
    pub fn psi_with_jacobian(&self, x: &[f64]) -> (Vec<f64>, Vec<f64>) {
        assert_eq!(x.len(), self.dim, "psi_with_jacobian: wrong dimension");
        let mut j = vec![0.0; self.dim * self.dim];
        let (y, _) = self.psi_impl(x, Some(&mut j));
        (y, j)
    }

    /// ln det J_ψ(x) = Σ_k Σᵢ s_{k,i}: analytic, from the coupling structure alone.
    ///
    /// # Panics
    /// If `x.len() != dim`.
    #[track_caller]
    pub fn log_det_jacobian(&self, x: &[f64]) -> f64 {
        assert_eq!(x.len(), self.dim, "log_det_jacobian: wrong dimension");
        self.psi_impl(x, None).1
    }

    /// ψ⁻¹(y), analytic: blocks in reverse, x = (y − t(u)) ⊙ exp(−s(u)), u = m ⊙ y.
    ///
    /// # Panics
    /// If `y.len() != dim`.
    #[track_caller]
    pub fn psi_inverse(&self, y: &[f64]) -> Vec<f64> {
        assert_eq!(y.len(), self.dim, "psi_inverse: wrong dimension");
        let d = self.dim;
        let mut cur = y.to_vec();
        let (mut s, mut t, mut u) = (vec![0.0; d], vec![0.0; d], vec![0.0; d]);
        for k in (0..self.config.blocks).rev() {
            self.block_nets(k, &cur, [&mut u, &mut s, &mut t], None);
            for i in 0..d {
                cur[i] = (cur[i] - t[i]) * (-s[i]).exp();
            }
        }
        cur
    }

    /// The learned speed exp(σ(x)) + ε > 0.
    ///
    /// # Panics
    /// If `x.len() != dim`.
    #[track_caller]
    pub fn speed(&self, x: &[f64]) -> f64 {
        assert_eq!(x.len(), self.dim, "speed: wrong dimension");
        let mut sigma = [0.0];
        self.speed
            .eval(x, 0.0, &mut sigma, &mut Workspace::new(&self.speed));
        sigma[0].exp() + self.config.eps
    }

    /// The velocity f(x) = (exp(σ(x)) + ε) J_ψ(x)⁻¹ ẏ, ẏ = −(y − y*)/√(‖y − y*‖² + ε²).
    ///
    /// # Errors
    /// [`BaselineError::InvalidArgument`] for a bad x; [`BaselineError::Numerical`] if J_ψ is
    /// numerically singular or the result is not finite.
    pub fn velocity(&self, x: &[f64]) -> Result<Vec<f64>, BaselineError> {
        check_rollout_args(self.dim, x, 1.0)?;
        let (y, j) = self.psi_with_jacobian(x);
        let mut yd: Vec<f64> = y
            .iter()
            .zip(&self.latent_goal)
            .map(|(a, b)| a - b)
            .collect();
        let n = (yd.iter().map(|v| v * v).sum::<f64>() + self.config.eps * self.config.eps).sqrt();
        yd.iter_mut().for_each(|v| *v = -*v / n);
        if neural_field::dense::solve(&j, &mut yd, self.dim).is_none() {
            return Err(BaselineError::Numerical("J_ψ is singular".into()));
        }
        let sp = self.speed(x);
        yd.iter_mut().for_each(|v| *v *= sp);
        if yd.iter().any(|v| !v.is_finite()) {
            return Err(BaselineError::Numerical("velocity is not finite".into()));
        }
        Ok(yd)
    }
}

/// The speed MLP's spec: `speed_hidden_layers` × `speed_width` on `[x]`, one output. Its
/// initial parameters are drawn by [`SdsEf::new`], so the spec's own seed and init are unused.
fn speed_spec(dim: usize, c: &SdsEfConfig) -> NetworkSpec {
    NetworkSpec {
        architecture: Architecture::Mlp {
            hidden_layers: c.speed_hidden_layers,
            width: c.speed_width,
        },
        activation: c.speed_activation,
        input_dim: dim,
        seed: c.seed,
        init: Init::Default,
        spectral_norm: None,
        output_dim: Some(1),
        time_input: false,
    }
}

/// (fan_in, fan_out) of each speed layer: d → width → … → width → 1.
fn speed_layers(dim: usize, c: &SdsEfConfig) -> Vec<(usize, usize)> {
    let mut v = vec![(dim, c.speed_width)];
    v.extend((1..c.speed_hidden_layers).map(|_| (c.speed_width, c.speed_width)));
    v.push((c.speed_width, 1));
    v
}

impl MotionModel for SdsEf {
    fn dim(&self) -> usize {
        self.dim
    }

    /// State feedback: explicit Euler x ← x + dt f(x) from `start`.
    fn rollout(&self, start: &[f64], dt: f64, steps: usize) -> Result<Vec<f64>, BaselineError> {
        check_rollout_args(self.dim, start, dt)?;
        let d = self.dim;
        let mut out = Vec::with_capacity((steps + 1) * d);
        out.extend_from_slice(start);
        let mut x = start.to_vec();
        for _ in 0..steps {
            let v = self.velocity(&x)?;
            x.iter_mut().zip(&v).for_each(|(a, b)| *a += dt * b);
            out.extend_from_slice(&x);
        }
        Ok(out)
    }
}
