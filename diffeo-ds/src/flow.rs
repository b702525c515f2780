//! The flow φ_t of a learned time-dependent velocity field and everything transported with it.
//!
//! φ_t solves dφ_t(x)/dt = v(t, φ_t(x)), φ_0(x) = x, t ∈ [0, 1]. For a Lipschitz v it is a
//! diffeomorphism (Picard–Lindelöf: uniqueness gives injectivity, and the backward solve is the
//! inverse), so no layer of the network has to be invertible. Its spatial Jacobian
//! J_t = ∂φ_t/∂x obeys the variational equation dJ/dt = Dv(t, φ_t) J, J_0 = I, integrated here
//! in lockstep with the state (same steps, same stages), and Liouville's formula gives
//! det J_1 = exp(∫₀¹ tr Dv(t, φ_t) dt) > 0.

use neural_field::Network;
use neural_field::dense::{self, Lu};

use crate::integration::{Direction, Integrator};
use crate::{DsError, Integration};

/// A velocity field v(t, x) with an integration scheme: the map φ_1 and its inverse.
#[derive(Debug, Clone)]
pub struct Flow {
    field: Network,
    integration: Integration,
    pin: Option<Vec<f64>>,
}

/// Scratch space for f64 queries: network buffers and one solver per state length, so that a
/// query (after the first) does not allocate.
pub struct FlowWorkspace {
    pub(crate) net: neural_field::Workspace,
    pub(crate) integrator: Integrator,
    /// Augmented state [z, w₁, …, w_k] of the current solve.
    pub(crate) state: Vec<f64>,
    /// A d-vector of scratch (f0(y) while the variational solve runs).
    pub(crate) scratch: Vec<f64>,
    /// A d × d scratch matrix (the Jacobian to solve with).
    pub(crate) matrix: Vec<f64>,
    /// The LU factors of `matrix`.
    pub(crate) lu: Lu,
    /// N(p, t) of a pinned flow at the stage times seen so far.
    pub(crate) pin_cache: PinCache,
}

/// N(pin, t) by stage time for the network version it was computed with: a fixed-step solve
/// visits the same few stage times every query, so each is evaluated once per parameter set.
#[derive(Default)]
pub(crate) struct PinCache {
    version: u64,
    times: Vec<u64>,
    values: Vec<f64>,
}

impl PinCache {
    /// Most distinct stage times kept (an adaptive solve can visit any number).
    const CAPACITY: usize = 512;

    /// N(pin, t), computed with `net`'s workspace when not cached.
    fn get(
        &mut self,
        field: &Network,
        pin: &[f64],
        t: f64,
        net: &mut neural_field::Workspace,
    ) -> &[f64] {
        let d = pin.len();
        if self.version != field.version() || self.times.len() >= Self::CAPACITY {
            self.version = field.version();
            self.times.clear();
            self.values.clear();
        }
        let key = t.to_bits();
        let i = match self.times.iter().position(|&k| k == key) {
            Some(i) => i,
            None => {
                self.times.push(key);
                self.values.resize(self.times.len() * d, 0.0);
                let i = self.times.len() - 1;
                field.eval(pin, t, &mut self.values[i * d..(i + 1) * d], net);
                i
            }
        };
        &self.values[i * d..(i + 1) * d]
    }
}

/// The Jacobian of φ_1 at a point, with Liouville's check of its determinant.
#[derive(Debug, Clone, PartialEq)]
pub struct FlowJacobian {
    /// φ_1(y).
    pub image: Vec<f64>,
    /// J_1(y) = ∂φ_1/∂y, d × d row-major, from the variational equation.
    pub jacobian: Vec<f64>,
    /// det J_1(y) computed from `jacobian`.
    pub det: f64,
    /// exp(∫₀¹ tr Dv(t, φ_t(y)) dt), integrated alongside the flow.
    pub liouville_det: f64,
}

impl Flow {
    /// A flow of `field` integrated with `integration`.
    ///
    /// # Errors
    /// [`DsError::InvalidConfig`] if the integration settings are invalid.
    pub fn new(field: Network, integration: Integration) -> Result<Self, DsError> {
        integration.validate()?;
        Ok(Self {
            field,
            integration,
            pin: None,
        })
    }

    /// A flow pinned at `point`: the velocity field is v(t, x) = N(x, t) − N(point, t) for the
    /// network N, so v(t, point) = 0 and φ_t(point) = point for every t (and every parameter
    /// value). Dv = DN: the Jacobian modes are unchanged.
    ///
    /// # Errors
    /// As [`Flow::new`]; a point of the wrong dimension or not finite.
    pub fn pinned(
        field: Network,
        integration: Integration,
        point: Vec<f64>,
    ) -> Result<Self, DsError> {
        let mut flow = Self::new(field, integration)?;
        flow.check_point(&point, "pin point")?;
        flow.pin = Some(point);
        Ok(flow)
    }

    /// The point the flow is pinned at, if any (see [`Flow::pinned`]).
    pub fn pin(&self) -> Option<&[f64]> {
        self.pin.as_deref()
    }

    /// State dimension d.
    pub fn dim(&self) -> usize {
        self.field.dim()
    }

    /// The velocity field network.
    pub fn field(&self) -> &Network {
        &self.field
    }

    /// Mutable access to the network (training updates its parameters).
    pub fn field_mut(&mut self) -> &mut Network {
        &mut self.field
    }

    /// The integration scheme.
    pub fn integration(&self) -> Integration {
        self.integration
    }

    /// Fresh scratch space for this flow.
    pub fn workspace(&self) -> FlowWorkspace {
        FlowWorkspace {
            net: neural_field::Workspace::new(&self.field),
            integrator: Integrator::new(self.integration),
            state: Vec::new(),
            scratch: Vec::new(),
            matrix: Vec::new(),
            lu: Lu::with_dim(self.dim()),
            pin_cache: PinCache::default(),
        }
    }

    /// Subtracts N(pin, t) from the `b` velocity rows at the start of `dv` (a no-op unpinned).
    fn unpin(
        &self,
        t: f64,
        b: usize,
        dv: &mut [f64],
        net: &mut neural_field::Workspace,
        cache: &mut PinCache,
    ) {
        if let Some(p) = &self.pin {
            let np = cache.get(&self.field, p, t, net);
            for row in dv[..b * self.dim()].chunks_exact_mut(self.dim()) {
                row.iter_mut().zip(np).for_each(|(a, c)| *a -= c);
            }
        }
    }

    pub(crate) fn check_point(&self, x: &[f64], what: &'static str) -> Result<(), DsError> {
        if x.len() != self.dim() {
            return Err(DsError::DimensionMismatch {
                what,
                expected: self.dim(),
                got: x.len(),
            });
        }
        if !x.iter().all(|v| v.is_finite()) {
            return Err(DsError::NonFinite { what });
        }
        Ok(())
    }

    /// Solves the state together with `k` tangent vectors, in place on
    /// `ws.state = [z, w₁, …, w_k]`: dz/dt = v(t, z), dwᵢ/dt = Dv(t, z) wᵢ.
    pub(crate) fn transport(&self, ws: &mut FlowWorkspace, dir: Direction) -> Result<(), DsError> {
        self.transport_batch(ws, 1, dir)
    }

    /// [`Flow::transport`] for `b` points at once: `ws.state` is block-major,
    /// `[Z; W₁; …; W_k]` with each block `b × d` (one GEMM per layer and stage for the batch).
    pub(crate) fn transport_batch(
        &self,
        ws: &mut FlowWorkspace,
        b: usize,
        dir: Direction,
    ) -> Result<(), DsError> {
        let FlowWorkspace {
            net,
            integrator,
            state,
            pin_cache,
            ..
        } = ws;
        integrator.solve(
            |t, y, dy| {
                self.field.eval_stacked(b, t, y, dy, net);
                self.unpin(t, b, dy, net, pin_cache);
            },
            state,
            dir,
        )
    }

    /// Loads `x` and `k` tangents into the workspace state.
    fn load(ws: &mut FlowWorkspace, x: &[f64], tangents: &[f64]) {
        ws.state.clear();
        ws.state.extend_from_slice(x);
        ws.state.extend_from_slice(tangents);
    }

    /// φ_1(x), written into `out`.
    ///
    /// # Errors
    /// Wrong length or non-finite `x`; a failed solve.
    pub fn flow_into(
        &self,
        x: &[f64],
        out: &mut [f64],
        ws: &mut FlowWorkspace,
    ) -> Result<(), DsError> {
        self.map_into(x, out, ws, Direction::Forward)
    }

    /// φ_1⁻¹(x) by backward integration, written into `out`.
    ///
    /// # Errors
    /// Wrong length or non-finite `x`; a failed solve.
    pub fn inverse_flow_into(
        &self,
        x: &[f64],
        out: &mut [f64],
        ws: &mut FlowWorkspace,
    ) -> Result<(), DsError> {
        self.map_into(x, out, ws, Direction::Backward)
    }

    fn map_into(
        &self,
        x: &[f64],
        out: &mut [f64],
        ws: &mut FlowWorkspace,
        dir: Direction,
    ) -> Result<(), DsError> {
        self.check_point(x, "flow input")?;
        Self::load(ws, x, &[]);
        self.transport(ws, dir)?;
        out.copy_from_slice(&ws.state);
        Ok(())
    }

    /// φ_1 of a batch of points (n × d row-major).
    ///
    /// # Errors
    /// A length that is not a multiple of d; non-finite input; a failed solve.
    pub fn flow(&self, xs: &[f64]) -> Result<Vec<f64>, DsError> {
        self.map_batch(xs, Direction::Forward)
    }

    /// φ_1⁻¹ of a batch of points (n × d row-major).
    ///
    /// # Errors
    /// A length that is not a multiple of d; non-finite input; a failed solve.
    pub fn inverse_flow(&self, xs: &[f64]) -> Result<Vec<f64>, DsError> {
        self.map_batch(xs, Direction::Backward)
    }

    fn map_batch(&self, xs: &[f64], dir: Direction) -> Result<Vec<f64>, DsError> {
        let d = self.dim();
        check_batch(xs, d)?;
        let mut ws = self.workspace();
        let mut out = vec![0.0; xs.len()];
        for (x, o) in xs.chunks_exact(d).zip(out.chunks_exact_mut(d)) {
            self.map_into(x, o, &mut ws, dir)?;
        }
        Ok(out)
    }

    /// J_1(y) = ∂φ_1/∂y by the variational equation, det J_1, and Liouville's
    /// exp(∫ tr Dv dt) integrated alongside.
    ///
    /// # Errors
    /// Wrong length or non-finite `y`; a failed solve.
    pub fn jacobian(&self, y: &[f64]) -> Result<FlowJacobian, DsError> {
        self.check_point(y, "jacobian point")?;
        let d = self.dim();
        let mut ws = self.workspace();
        // State [z, J (d×d row-major), log det]; dJ/dt = Dv J, d(log det)/dt = tr Dv.
        let mut state = vec![0.0; d + d * d + 1];
        state[..d].copy_from_slice(y);
        for i in 0..d {
            state[d + i * d + i] = 1.0;
        }
        let mut dv = vec![0.0; d * d];
        let FlowWorkspace {
            net,
            integrator,
            pin_cache,
            ..
        } = &mut ws;
        let field = &self.field;
        integrator.solve(
            |t, s, ds| {
                let (z, rest) = s.split_at(d);
                let jac = &rest[..d * d];
                let (dz, drest) = ds.split_at_mut(d);
                field.eval(z, t, dz, net);
                self.unpin(t, 1, dz, net, pin_cache);
                field.jacobian(z, t, &mut dv, net);
                dense::matmul_into(&dv, jac, d, &mut drest[..d * d]);
                drest[d * d] = (0..d).map(|i| dv[i * d + i]).sum();
            },
            &mut state,
            Direction::Forward,
        )?;
        let jacobian = state[d..d + d * d].to_vec();
        let det = dense::det(&jacobian, d);
        Ok(FlowJacobian {
            image: state[..d].to_vec(),
            jacobian,
            det,
            liouville_det: state[d + d * d].exp(),
        })
    }
}

/// Checks that a row-major batch has a length that is a multiple of `d`.
pub(crate) fn check_batch(xs: &[f64], d: usize) -> Result<(), DsError> {
    if !xs.len().is_multiple_of(d) {
        return Err(DsError::DimensionMismatch {
            what: "batch (a multiple of the dimension)",
            expected: xs.len().div_ceil(d) * d,
            got: xs.len(),
        });
    }
    Ok(())
}
