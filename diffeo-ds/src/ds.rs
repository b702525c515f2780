//! The task-space dynamical system f(x) = J_1(y) f0(y), y = φ_1⁻¹(x), pushed forward from the
//! stable latent system ẏ = f0(y) = −K (y − y*), y* = φ_1⁻¹(x*).

use std::fmt;
use std::str::FromStr;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::flow::{Flow, FlowWorkspace, check_batch};
use crate::integration::Direction;
use crate::speed::{check_speed_network, speeds_into};
use crate::tape_flow::{TangentPass, fixed_scheme};
use crate::train::Precision;
use crate::{DsError, autograd};
use neural_field::Network;
use neural_field::dense::Lu;

/// How the push-forward term J_1(y) f0(y) is computed. All four agree to solver accuracy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum JacobianMode {
    /// The paper's Algorithm 1: backward solve for y, then a forward solve of [z, J] with
    /// dJ/dt = Dv J, J_0 = I; f = J_1 f0(y). d + d² values per stage.
    Variational,
    /// Same two passes carrying only w = J f0(y): dw/dt = Dv w, w_0 = f0(y). d + d values per
    /// stage; the default.
    #[default]
    Tangent,
    /// One backward pass carrying K_s = ∂ψ_s/∂x, then f = K_1⁻¹ f0(y) by a d × d solve. The
    /// latent image of a trajectory then follows ẏ = f0(y) exactly for the numerical map.
    BackwardJacobian,
    /// The paper's comparison: reverse-mode autodiff through the backward solve for ∂ψ_1/∂x,
    /// then a d × d solve.
    Autograd,
}

impl JacobianMode {
    /// Every mode, in documentation order.
    pub const ALL: [JacobianMode; 4] = [
        JacobianMode::Variational,
        JacobianMode::Tangent,
        JacobianMode::BackwardJacobian,
        JacobianMode::Autograd,
    ];

    /// The kebab-case name (`variational`, `tangent`, `backward-jacobian`, `autograd`).
    pub fn name(self) -> &'static str {
        match self {
            JacobianMode::Variational => "variational",
            JacobianMode::Tangent => "tangent",
            JacobianMode::BackwardJacobian => "backward-jacobian",
            JacobianMode::Autograd => "autograd",
        }
    }
}

impl fmt::Display for JacobianMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for JacobianMode {
    type Err = DsError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        JacobianMode::ALL.into_iter().find(|m| m.name() == s).ok_or_else(|| {
            DsError::InvalidConfig(format!(
                "unknown Jacobian mode `{s}`; valid: variational, tangent, backward-jacobian, autograd"
            ))
        })
    }
}

/// The stable latent system ẏ = −K (y − y*) with K symmetric positive definite.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LatentDynamics {
    dim: usize,
    /// K, d × d row-major.
    gain: Vec<f64>,
}

impl LatentDynamics {
    /// K = I in dimension `dim`.
    pub fn identity(dim: usize) -> Self {
        Self {
            dim,
            gain: Self::diagonal(dim, 1.0),
        }
    }

    /// K = k I in dimension `dim`: every motion decays into the target at rate k.
    ///
    /// ```
    /// let latent = diffeo_ds::LatentDynamics::isotropic(2, 3.0).unwrap();
    /// assert_eq!(latent.gain(), [3.0, 0.0, 0.0, 3.0]);
    /// assert!(diffeo_ds::LatentDynamics::isotropic(2, 0.0).is_err());
    /// ```
    ///
    /// # Errors
    /// As [`LatentDynamics::new`]: k must be positive and finite.
    pub fn isotropic(dim: usize, k: f64) -> Result<Self, DsError> {
        Self::new(dim, Self::diagonal(dim, k))
    }

    /// The row-major d × d matrix k I.
    fn diagonal(dim: usize, k: f64) -> Vec<f64> {
        let mut gain = vec![0.0; dim * dim];
        for i in 0..dim {
            gain[i * dim + i] = k;
        }
        gain
    }

    /// K from a d × d row-major matrix, which must be symmetric positive definite.
    ///
    /// # Errors
    /// [`DsError::InvalidConfig`] if K is not square, not symmetric, not finite or not
    /// positive definite (checked by a Cholesky factorisation).
    pub fn new(dim: usize, gain: Vec<f64>) -> Result<Self, DsError> {
        if gain.len() != dim * dim {
            return Err(DsError::DimensionMismatch {
                what: "latent gain K",
                expected: dim * dim,
                got: gain.len(),
            });
        }
        if !gain.iter().all(|v| v.is_finite()) {
            return Err(DsError::NonFinite {
                what: "latent gain K",
            });
        }
        for i in 0..dim {
            for j in 0..i {
                let (a, b) = (gain[i * dim + j], gain[j * dim + i]);
                if (a - b).abs() > 1e-12 * (1.0 + a.abs().max(b.abs())) {
                    return Err(DsError::InvalidConfig(
                        "latent gain K must be symmetric".into(),
                    ));
                }
            }
        }
        // Cholesky: K = L Lᵀ exists iff K is positive definite.
        let mut l = vec![0.0; dim * dim];
        for i in 0..dim {
            for j in 0..=i {
                let s: f64 = gain[i * dim + j]
                    - (0..j).map(|k| l[i * dim + k] * l[j * dim + k]).sum::<f64>();
                if i == j {
                    if s <= 0.0 {
                        return Err(DsError::InvalidConfig(
                            "latent gain K must be positive definite".into(),
                        ));
                    }
                    l[i * dim + i] = s.sqrt();
                } else {
                    l[i * dim + j] = s / l[j * dim + j];
                }
            }
        }
        Ok(Self { dim, gain })
    }

    /// Dimension d.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// K, d × d row-major.
    pub fn gain(&self) -> &[f64] {
        &self.gain
    }

    /// `out ← f0(y) = −K (y − y*)`.
    pub fn velocity_into(&self, y: &[f64], y_star: &[f64], out: &mut [f64]) {
        let d = self.dim;
        for (i, o) in out.iter_mut().enumerate().take(d) {
            *o = -(0..d)
                .map(|j| self.gain[i * d + j] * (y[j] - y_star[j]))
                .sum::<f64>();
        }
    }

    /// The weighted squared norm (y − y*)ᵀ K (y − y*).
    pub fn energy(&self, y: &[f64], y_star: &[f64]) -> f64 {
        let d = self.dim;
        (0..d)
            .map(|i| {
                let ki: f64 = (0..d)
                    .map(|j| self.gain[i * d + j] * (y[j] - y_star[j]))
                    .sum();
                (y[i] - y_star[i]) * ki
            })
            .sum()
    }
}

/// A learned, globally asymptotically stable dynamical system ẋ = f(x) with equilibrium x*.
///
/// f(x) = s(x) J_1(y) f0(y) with y = φ_1⁻¹(x), f0(y) = −K (y − y*), y* = φ_1⁻¹(x*) and an
/// optional learned speed s(x) = exp(σ(x)) > 0 (s ≡ 1 without one), so f(x*) = 0 exactly and
/// V(x) = (φ_1⁻¹(x) − y*)ᵀ K (φ_1⁻¹(x) − y*) is a Lyapunov function:
/// V̇ = −2 s(x) ‖K (y − y*)‖² < 0 away from x*.
#[derive(Debug, Clone)]
pub struct DiffeoDs {
    flow: Flow,
    latent: LatentDynamics,
    target: Vec<f64>,
    latent_target: Vec<f64>,
    /// σ of the learned speed s = exp(σ), if any.
    speed: Option<Network>,
}

impl DiffeoDs {
    /// A system from a flow, the latent dynamics and the target x*; computes y* = φ_1⁻¹(x*).
    ///
    /// # Errors
    /// Dimensions that disagree, a non-finite target, a failed solve.
    pub fn new(flow: Flow, latent: LatentDynamics, target: Vec<f64>) -> Result<Self, DsError> {
        if latent.dim() != flow.dim() {
            return Err(DsError::DimensionMismatch {
                what: "latent dynamics",
                expected: flow.dim(),
                got: latent.dim(),
            });
        }
        flow.check_point(&target, "target")?;
        let mut ds = Self {
            flow,
            latent,
            latent_target: target.clone(),
            target,
            speed: None,
        };
        ds.refresh_latent_target()?;
        Ok(ds)
    }

    /// Recomputes y* = φ_1⁻¹(x*) after the network's parameters changed.
    ///
    /// # Errors
    /// A failed solve.
    pub fn refresh_latent_target(&mut self) -> Result<(), DsError> {
        let mut ws = self.flow.workspace();
        let mut y_star = vec![0.0; self.dim()];
        self.flow
            .inverse_flow_into(&self.target, &mut y_star, &mut ws)?;
        self.latent_target = y_star;
        Ok(())
    }

    /// State dimension d.
    pub fn dim(&self) -> usize {
        self.flow.dim()
    }

    /// The flow φ.
    pub fn flow(&self) -> &Flow {
        &self.flow
    }

    /// Mutable access to the flow; call [`DiffeoDs::refresh_latent_target`] after changing it.
    pub fn flow_mut(&mut self) -> &mut Flow {
        &mut self.flow
    }

    /// The latent dynamics.
    pub fn latent(&self) -> &LatentDynamics {
        &self.latent
    }

    /// The target x* (the equilibrium).
    pub fn target(&self) -> &[f64] {
        &self.target
    }

    /// y* = φ_1⁻¹(x*).
    pub fn latent_target(&self) -> &[f64] {
        &self.latent_target
    }

    /// The system with a learned speed s(x) = exp(σ(x)) multiplying f; `sigma` maps ℝᵈ to ℝ
    /// (see [`crate::speed_network`]).
    ///
    /// # Errors
    /// [`DsError::InvalidConfig`] if `sigma`'s dimensions are not d → 1.
    pub fn with_speed(mut self, sigma: Network) -> Result<Self, DsError> {
        check_speed_network(&sigma, self.dim())?;
        self.speed = Some(sigma);
        Ok(self)
    }

    /// σ of the learned speed, if the system has one.
    pub fn speed_network(&self) -> Option<&Network> {
        self.speed.as_ref()
    }

    /// The speed s(x) = exp(σ(x)) (1 without a learned speed).
    ///
    /// # Errors
    /// Wrong length or non-finite `x`.
    pub fn speed(&self, x: &[f64]) -> Result<f64, DsError> {
        self.flow.check_point(x, "query point")?;
        let Some(sigma) = &self.speed else {
            return Ok(1.0);
        };
        let mut s = Vec::with_capacity(1);
        speeds_into(sigma, x, &mut s, &mut neural_field::Workspace::new(sigma));
        check_finite(&s).map_err(|_| DsError::NonFinite { what: "speed s(x)" })?;
        Ok(s[0])
    }

    /// Every trainable parameter: the field's, then the speed network's.
    pub fn params(&self) -> Vec<f64> {
        let mut p = self.flow.field().params().to_vec();
        if let Some(sigma) = &self.speed {
            p.extend_from_slice(sigma.params());
        }
        p
    }

    /// The number of trainable parameters ([`DiffeoDs::params`]'s length).
    pub fn num_params(&self) -> usize {
        self.flow.field().num_params() + self.speed.as_ref().map_or(0, Network::num_params)
    }

    /// Sets every trainable parameter, in [`DiffeoDs::params`]' order; call
    /// [`DiffeoDs::refresh_latent_target`] afterwards.
    ///
    /// # Panics
    /// If `params` does not have [`DiffeoDs::num_params`] entries.
    #[track_caller]
    pub fn set_params(&mut self, params: &[f64]) {
        assert_eq!(params.len(), self.num_params(), "set_params: wrong length");
        let (field, sigma) = params.split_at(self.flow.field().num_params());
        self.flow.field_mut().set_params(field);
        if let Some(net) = &mut self.speed {
            net.set_params(sigma);
        }
    }

    /// `f ← s(x) f` row by row for the points `xs` and their velocities `f` (no-op without a
    /// learned speed; the speeds go through `ws.scratch`).
    fn scale_by_speed(&self, xs: &[f64], f: &mut [f64], ws: &mut FlowWorkspace) {
        let Some(sigma) = &self.speed else {
            return;
        };
        speeds_into(sigma, xs, &mut ws.scratch, &mut ws.net);
        let d = self.dim();
        for (row, s) in f.chunks_exact_mut(d).zip(&ws.scratch) {
            row.iter_mut().for_each(|v| *v *= s);
        }
    }

    /// Fresh scratch space for queries.
    pub fn workspace(&self) -> FlowWorkspace {
        self.flow.workspace()
    }

    /// f(x) for one point, allocating its own workspace.
    ///
    /// # Errors
    /// Wrong length or non-finite `x`; a failed solve; a singular Jacobian.
    pub fn velocity(&self, x: &[f64], mode: JacobianMode) -> Result<Vec<f64>, DsError> {
        let mut out = vec![0.0; self.dim()];
        self.velocity_into(x, mode, &mut out, &mut self.workspace())?;
        Ok(out)
    }

    /// f(x) into `out`; with a reused workspace the `Variational`, `Tangent` and
    /// `BackwardJacobian` modes do not allocate per query.
    ///
    /// # Errors
    /// Wrong length or non-finite `x`; a failed solve; a singular Jacobian.
    pub fn velocity_into(
        &self,
        x: &[f64],
        mode: JacobianMode,
        out: &mut [f64],
        ws: &mut FlowWorkspace,
    ) -> Result<(), DsError> {
        let d = self.dim();
        self.flow.check_point(x, "query point")?;
        if out.len() != d {
            return Err(DsError::DimensionMismatch {
                what: "output",
                expected: d,
                got: out.len(),
            });
        }
        if self.flow.field().splits_layers() {
            // A network large enough to split its layers over threads: move the whole query to
            // a rayon worker once, rather than once per layer evaluation.
            return neural_field::on_worker(|| self.velocity_on_thread(x, mode, out, ws));
        }
        self.velocity_on_thread(x, mode, out, ws)
    }

    /// [`DiffeoDs::velocity_into`] for a checked `x` and `out`, on the current thread.
    fn velocity_on_thread(
        &self,
        x: &[f64],
        mode: JacobianMode,
        out: &mut [f64],
        ws: &mut FlowWorkspace,
    ) -> Result<(), DsError> {
        if mode == JacobianMode::Autograd {
            let (y, k) = autograd::inverse_flow_with_jacobian(&self.flow, x)?;
            self.latent.velocity_into(&y, &self.latent_target, out);
            ws.lu.factor(&k);
            solve_push_forward(&ws.lu, out)?;
            self.scale_by_speed(x, out, ws);
            check_finite(out)
        } else {
            // One point is the batch of one: the block-major state [z, w₁, …] of a single
            // point is its own state layout.
            self.push_forward_batch(x, 1, mode, out, ws)
        }
    }

    /// f at a batch of points (n × d row-major).
    ///
    /// The `Variational`, `Tangent` and `BackwardJacobian` modes evaluate
    /// [`DiffeoDs::batch_chunk`] points per solve (one matrix product per layer and stage for
    /// all of them), with chunks spread over rayon's threads; the chunking depends on the
    /// network only, so results do not depend on the thread count. `Autograd` goes point by
    /// point.
    ///
    /// # Errors
    /// As [`DiffeoDs::velocity`], for the first failing point.
    pub fn velocities(&self, xs: &[f64], mode: JacobianMode) -> Result<Vec<f64>, DsError> {
        let d = self.dim();
        check_batch(xs, d)?;
        let mut out = vec![0.0; xs.len()];
        let chunk = self.batch_chunk() * d;
        let results: Vec<Result<(), DsError>> = xs
            .par_chunks(chunk)
            .zip(out.par_chunks_mut(chunk))
            .map_init(
                || self.workspace(),
                |ws, (x, o)| self.velocities_with(x, mode, o, ws),
            )
            .collect();
        results.into_iter().collect::<Result<(), DsError>>()?;
        Ok(out)
    }

    /// f at the points of `xs` in `Tangent` mode with both solves in `precision`. F64 is
    /// [`DiffeoDs::velocities`] itself. F32 runs the solves of training's f32 tape (the
    /// parameters and points rounded to f32; f0 and the result in f64): 1.8–2.3 × faster, with
    /// an error of about 1e-6 of the largest |f| (up to 1e-4 where a trained flow is stiff),
    /// for dense grids of f such as plots. Chunks as in
    /// [`DiffeoDs::velocities`], so the result does not depend on the thread count.
    ///
    /// # Errors
    /// As [`DiffeoDs::velocities`]; in f32 also [`DsError::Unsupported`] for a learned speed
    /// and [`DsError::InvalidConfig`] for adaptive integration (the tape takes fixed steps).
    pub fn velocities_in(&self, xs: &[f64], precision: Precision) -> Result<Vec<f64>, DsError> {
        match precision {
            Precision::F64 => self.velocities(xs, JacobianMode::Tangent),
            Precision::F32 => self.velocities_f32(xs),
        }
    }

    /// [`DiffeoDs::velocities_in`] on the f32 tape.
    fn velocities_f32(&self, xs: &[f64]) -> Result<Vec<f64>, DsError> {
        Precision::F32.check_system(self)?;
        let (tableau, steps) = fixed_scheme(&self.flow)?;
        let d = self.dim();
        check_batch(xs, d)?;
        for x in xs.chunks_exact(d) {
            self.flow.check_point(x, "query point")?;
        }
        let mut out = vec![0.0; xs.len()];
        let chunk = self.batch_chunk() * d;
        xs.par_chunks(chunk)
            .zip(out.par_chunks_mut(chunk))
            .for_each(|(x, o)| {
                let pass = TangentPass::<f32>::run(self, &tableau, steps, x, 0);
                o.copy_from_slice(pass.w1.as_slice());
            });
        check_finite(&out)?;
        Ok(out)
    }

    /// Points per batched solve: [`BATCH_CHUNK`] for networks up to 64 wide, fewer for wider
    /// ones (in proportion, at least 16), so that a chunk's activations take the same memory
    /// and a batch of a wide network still spreads over the threads (ResNet 10 × 512: 32
    /// points, a batch of 100 in four chunks instead of one).
    ///
    /// ```
    /// # use diffeo_ds::{BATCH_CHUNK, DiffeoDs, Flow, Integration, LatentDynamics};
    /// # use diffeo_ds::neural_field::{Activation, Network, NetworkSpec};
    /// let net = Network::new(NetworkSpec::mlp(2, 3, 64, Activation::Tanh)).unwrap();
    /// let flow = Flow::new(net, Integration::default()).unwrap();
    /// let ds = DiffeoDs::new(flow, LatentDynamics::identity(2), vec![0.0, 0.0]).unwrap();
    /// assert_eq!(ds.batch_chunk(), BATCH_CHUNK);
    /// ```
    pub fn batch_chunk(&self) -> usize {
        let width = self.flow.field().max_width().max(1);
        (BATCH_CHUNK * CHUNK_REFERENCE_WIDTH / width).clamp(MIN_BATCH_CHUNK, BATCH_CHUNK)
    }

    /// f at the points of `xs` (at most [`DiffeoDs::batch_chunk`] of them) into `out` with a reused
    /// workspace: one batched solve, or, when it fails, point by point to name the failing
    /// point.
    pub(crate) fn velocities_with(
        &self,
        xs: &[f64],
        mode: JacobianMode,
        out: &mut [f64],
        ws: &mut FlowWorkspace,
    ) -> Result<(), DsError> {
        self.velocities_chunk(xs, mode, out, ws)
            .or_else(|_| self.velocities_pointwise(xs, mode, out, ws))
    }

    /// f at each point of `xs` in turn, stopping at the first failing one.
    fn velocities_pointwise(
        &self,
        xs: &[f64],
        mode: JacobianMode,
        out: &mut [f64],
        ws: &mut FlowWorkspace,
    ) -> Result<(), DsError> {
        let d = self.dim();
        xs.chunks_exact(d)
            .zip(out.chunks_exact_mut(d))
            .try_for_each(|(x, o)| self.velocity_into(x, mode, o, ws))
    }

    /// f at the points of one chunk (b × d row-major), all in one batched solve per pass.
    fn velocities_chunk(
        &self,
        xs: &[f64],
        mode: JacobianMode,
        out: &mut [f64],
        ws: &mut FlowWorkspace,
    ) -> Result<(), DsError> {
        let d = self.dim();
        if mode == JacobianMode::Autograd {
            return self.velocities_pointwise(xs, mode, out, ws);
        }
        for x in xs.chunks_exact(d) {
            self.flow.check_point(x, "query point")?;
        }
        self.push_forward_batch(xs, xs.len() / d, mode, out, ws)
    }

    /// φ_1 of the points of `ys` (n × d row-major) into `out`, one batched solve per chunk
    /// of [`DiffeoDs::batch_chunk`] points.
    pub(crate) fn flow_batch_into(
        &self,
        ys: &[f64],
        out: &mut [f64],
        ws: &mut FlowWorkspace,
    ) -> Result<(), DsError> {
        let d = self.dim();
        let chunk = self.batch_chunk() * d;
        for (y, o) in ys.chunks(chunk).zip(out.chunks_mut(chunk)) {
            ws.state.clear();
            ws.state.extend_from_slice(y);
            self.flow
                .transport_batch(ws, y.len() / d, Direction::Forward)?;
            o.copy_from_slice(&ws.state);
        }
        Ok(())
    }

    /// f = J_1 f0 for `b` checked points in the `Tangent`, `Variational` or
    /// `BackwardJacobian` mode, one batched solve per pass on `ws.state`.
    fn push_forward_batch(
        &self,
        xs: &[f64],
        b: usize,
        mode: JacobianMode,
        out: &mut [f64],
        ws: &mut FlowWorkspace,
    ) -> Result<(), DsError> {
        let d = self.dim();
        let n = b * d;
        ws.state.clear();
        ws.state.extend_from_slice(xs);
        match mode {
            JacobianMode::Tangent => {
                self.flow.transport_batch(ws, b, Direction::Backward)?;
                ws.state.resize(2 * n, 0.0);
                let (ys, w) = ws.state.split_at_mut(n);
                for (y, wr) in ys.chunks_exact(d).zip(w.chunks_exact_mut(d)) {
                    self.latent.velocity_into(y, &self.latent_target, wr);
                }
                self.flow.transport_batch(ws, b, Direction::Forward)?;
                out.copy_from_slice(&ws.state[n..2 * n]);
            }
            JacobianMode::Variational => {
                self.flow.transport_batch(ws, b, Direction::Backward)?;
                ws.scratch.resize(n, 0.0);
                for (y, f0) in ws.state.chunks_exact(d).zip(ws.scratch.chunks_exact_mut(d)) {
                    self.latent.velocity_into(y, &self.latent_target, f0);
                }
                // Block 1 + i holds column i of J for every point (J_0 = I).
                push_unit_blocks(&mut ws.state, b, d);
                self.flow.transport_batch(ws, b, Direction::Forward)?;
                out.fill(0.0);
                for i in 0..d {
                    let col = &ws.state[(1 + i) * n..(2 + i) * n];
                    for ((o, c), f0) in out
                        .chunks_exact_mut(d)
                        .zip(col.chunks_exact(d))
                        .zip(ws.scratch.chunks_exact(d))
                    {
                        o.iter_mut().zip(c).for_each(|(oj, cj)| *oj += cj * f0[i]);
                    }
                }
            }
            JacobianMode::BackwardJacobian => {
                push_unit_blocks(&mut ws.state, b, d);
                self.flow.transport_batch(ws, b, Direction::Backward)?;
                for (p, o) in out.chunks_exact_mut(d).enumerate() {
                    // K[r][c] = ∂ψ_r/∂x_c is entry r of point p in block 1 + c.
                    ws.matrix.clear();
                    let state = &ws.state;
                    ws.matrix
                        .extend((0..d * d).map(|rc| state[(1 + rc % d) * n + p * d + rc / d]));
                    self.latent
                        .velocity_into(&state[p * d..(p + 1) * d], &self.latent_target, o);
                    ws.lu.factor(&ws.matrix);
                    solve_push_forward(&ws.lu, o)?;
                }
            }
            JacobianMode::Autograd => unreachable!("the callers handle it point by point"),
        }
        self.scale_by_speed(xs, out, ws);
        check_finite(out)
    }

    /// The Lyapunov function V(x) = (y − y*)ᵀ K (y − y*), y = φ_1⁻¹(x), and its derivative
    /// along the system, V̇ = −2 s(x) ‖K (y − y*)‖² (exact for the latent image of f).
    ///
    /// # Errors
    /// Wrong length or non-finite `x`; a failed solve.
    pub fn lyapunov(&self, x: &[f64]) -> Result<(f64, f64), DsError> {
        let d = self.dim();
        self.flow.check_point(x, "query point")?;
        let mut ws = self.workspace();
        let mut y = vec![0.0; d];
        self.flow.inverse_flow_into(x, &mut y, &mut ws)?;
        let v = self.latent.energy(&y, &self.latent_target);
        let mut ky = vec![0.0; d];
        self.latent.velocity_into(&y, &self.latent_target, &mut ky);
        let v_dot = -2.0 * self.speed(x)? * ky.iter().map(|k| k * k).sum::<f64>();
        Ok((v, v_dot))
    }
}

/// Points per batched solve in [`DiffeoDs::velocities`]: enough rows for efficient matrix
/// products, few enough that a chunk's activations stay in cache.
pub const BATCH_CHUNK: usize = 256;

/// The layer width up to which a batch is cut into [`BATCH_CHUNK`] points per solve.
const CHUNK_REFERENCE_WIDTH: usize = 64;

/// The fewest points per batched solve (see [`DiffeoDs::batch_chunk`]).
const MIN_BATCH_CHUNK: usize = 16;

/// Appends d blocks of `b` rows each to a block-major state; block i holds eᵢ in every row.
fn push_unit_blocks(state: &mut Vec<f64>, b: usize, d: usize) {
    for i in 0..d {
        for _ in 0..b {
            state.extend((0..d).map(|j| if i == j { 1.0 } else { 0.0 }));
        }
    }
}

/// `f0 ← K⁻¹ f0` for the factors of the Jacobian K = ∂φ_1⁻¹/∂x.
fn solve_push_forward(k: &Lu, f0: &mut [f64]) -> Result<(), DsError> {
    k.solve_checked(f0)
        .map(|_| ())
        .ok_or(DsError::SingularJacobian {
            what: "the query point",
        })
}

/// f must come out finite.
fn check_finite(f: &[f64]) -> Result<(), DsError> {
    if f.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(DsError::NonFinite { what: "f(x)" })
    }
}
