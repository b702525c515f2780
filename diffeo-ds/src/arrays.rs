//! ndarray at the boundary: batch queries on N × d arrays beside the row-major slice APIs.
//!
//! Every function here borrows the array's buffer when it is in standard (row-major, C)
//! layout and copies it once otherwise; the results are owned arrays built on the output
//! buffers without a further copy.

use std::borrow::Cow;

use ndarray::{Array1, Array2, Array3, ArrayView2};

use crate::DsError;
use crate::ds::{DiffeoDs, JacobianMode};
use crate::rollout::{Rollout, RolloutConfig};
use crate::train::Precision;

/// [`lasa_data::row_major`] with this crate's error.
pub(crate) fn row_major<'a>(
    xs: &ArrayView2<'a, f64>,
    d: usize,
    what: &'static str,
) -> Result<Cow<'a, [f64]>, DsError> {
    Ok(lasa_data::row_major(xs, d, what)?)
}

/// A row-major buffer of whole rows of `d ≥ 1` values as an N × d array (no copy).
fn rows_to_array(values: Vec<f64>, d: usize) -> Array2<f64> {
    let n = values.len() / d;
    Array2::from_shape_vec((n, d), values).expect("callers pass whole rows")
}

impl Rollout {
    /// The states as a (steps + 1) × d array.
    pub fn into_array(self) -> Array2<f64> {
        rows_to_array(self.states, self.dim)
    }
}

impl DiffeoDs {
    /// f at every row of `xs` (N × d), as [`DiffeoDs::velocities`].
    ///
    /// # Errors
    /// A column count other than d; as [`DiffeoDs::velocities`].
    pub fn velocities_array(
        &self,
        xs: ArrayView2<'_, f64>,
        mode: JacobianMode,
    ) -> Result<Array2<f64>, DsError> {
        self.query_rows(xs, |flat| self.velocities(flat, mode))
    }

    /// f at every row of `xs` (N × d) in `Tangent` mode with the solves in `precision`, as
    /// [`DiffeoDs::velocities_in`].
    ///
    /// # Errors
    /// A column count other than d; as [`DiffeoDs::velocities_in`].
    pub fn velocities_array_in(
        &self,
        xs: ArrayView2<'_, f64>,
        precision: Precision,
    ) -> Result<Array2<f64>, DsError> {
        self.query_rows(xs, |flat| self.velocities_in(flat, precision))
    }

    /// `query` on the rows of `xs` (N × d), its d values per row as an N × d array.
    fn query_rows(
        &self,
        xs: ArrayView2<'_, f64>,
        query: impl FnOnce(&[f64]) -> Result<Vec<f64>, DsError>,
    ) -> Result<Array2<f64>, DsError> {
        let flat = row_major(&xs, self.dim(), "query points (columns)")?;
        Ok(rows_to_array(query(&flat)?, self.dim()))
    }

    /// Rollouts from every row of `starts` (N × d) in lockstep, as [`DiffeoDs::rollouts`];
    /// rollout i is a (steps_i + 1) × d array.
    ///
    /// # Errors
    /// A column count other than d; as [`DiffeoDs::rollouts`].
    pub fn rollouts_array(
        &self,
        starts: ArrayView2<'_, f64>,
        config: &RolloutConfig,
    ) -> Result<Vec<Array2<f64>>, DsError> {
        let flat = row_major(&starts, self.dim(), "rollout starts (columns)")?;
        Ok(self
            .rollouts(&flat, config)?
            .into_iter()
            .map(Rollout::into_array)
            .collect())
    }

    /// The push-forward Jacobian at every row of `xs` (N × d): J_1(y) = ∂φ_1/∂y at the latent
    /// preimage y = φ_1⁻¹(x), from the variational equation, so that f(x) = J_1(y) f0(y).
    /// Entry `[i, r, c]` is ∂φ_1,r/∂y_c at point i.
    ///
    /// # Errors
    /// A column count other than d; non-finite points; a failed solve.
    pub fn jacobians_array(&self, xs: ArrayView2<'_, f64>) -> Result<Array3<f64>, DsError> {
        let d = self.dim();
        let flat = row_major(&xs, d, "query points (columns)")?;
        let mut ws = self.workspace();
        let mut y = vec![0.0; d];
        let mut out = Vec::with_capacity(flat.len() * d);
        for x in flat.chunks_exact(d) {
            self.flow().check_point(x, "query point")?;
            self.flow().inverse_flow_into(x, &mut y, &mut ws)?;
            out.extend_from_slice(&self.flow().jacobian(&y)?.jacobian);
        }
        Ok(Array3::from_shape_vec((xs.nrows(), d, d), out).expect("d × d values per point"))
    }

    /// The Lyapunov function V and its derivative V̇ along f at every row of `xs` (N × d),
    /// as [`DiffeoDs::lyapunov`].
    ///
    /// # Errors
    /// A column count other than d; as [`DiffeoDs::lyapunov`].
    pub fn lyapunov_array(
        &self,
        xs: ArrayView2<'_, f64>,
    ) -> Result<(Array1<f64>, Array1<f64>), DsError> {
        let d = self.dim();
        let flat = row_major(&xs, d, "query points (columns)")?;
        let (v, v_dot): (Vec<f64>, Vec<f64>) = flat
            .chunks_exact(d)
            .map(|x| self.lyapunov(x))
            .collect::<Result<Vec<_>, _>>()?
            .into_iter()
            .unzip();
        Ok((Array1::from(v), Array1::from(v_dot)))
    }
}
