//! Elementwise arithmetic: sums, products, affine maps, the Runge–Kutta linear combination and the
//! scalar functions without a network role (cos, exp, log, square, powf).

use super::*;

impl<T: Real> Tape<T> {
    pub(super) fn zip_with(&self, a: Var, b: Var, f: impl Fn(T, T) -> T) -> Matrix<T> {
        let (am, bm) = (&self.values[a.0], &self.values[b.0]);
        let mut out = Matrix::scratch(am.rows(), am.cols());
        for ((o, &x), &y) in out
            .as_mut_slice()
            .iter_mut()
            .zip(am.as_slice())
            .zip(bm.as_slice())
        {
            *o = f(x, y);
        }
        out
    }

    pub(super) fn map(&self, a: Var, f: impl Fn(T) -> T) -> Matrix<T> {
        let am = &self.values[a.0];
        let mut out = Matrix::scratch(am.rows(), am.cols());
        for (o, &x) in out.as_mut_slice().iter_mut().zip(am.as_slice()) {
            *o = f(x);
        }
        out
    }

    /// Elementwise `a + b`.
    ///
    /// # Panics
    /// If the shapes differ.
    #[track_caller]
    pub fn add(&mut self, a: Var, b: Var) -> Var {
        same_shape(self, a, b, "add");
        let v = self.zip_with(a, b, |x, y| x + y);
        self.push(Op::Add(a, b), v, &[a, b])
    }

    /// Elementwise `a − b`.
    ///
    /// # Panics
    /// If the shapes differ.
    #[track_caller]
    pub fn sub(&mut self, a: Var, b: Var) -> Var {
        same_shape(self, a, b, "sub");
        let v = self.zip_with(a, b, |x, y| x - y);
        self.push(Op::Sub(a, b), v, &[a, b])
    }

    /// Elementwise (Hadamard) product `a ⊙ b`.
    ///
    /// # Panics
    /// If the shapes differ.
    #[track_caller]
    pub fn mul(&mut self, a: Var, b: Var) -> Var {
        same_shape(self, a, b, "mul");
        let v = self.zip_with(a, b, |x, y| x * y);
        self.push(Op::Mul(a, b), v, &[a, b])
    }

    /// `c · a` for a constant `c`.
    pub fn scale(&mut self, a: Var, c: T) -> Var {
        let v = self.map(a, |x| c * x);
        self.push(Op::Affine { a, scale: c }, v, &[a])
    }

    /// `c · a + shift` elementwise for constants `c`, `shift`.
    pub fn affine(&mut self, a: Var, c: T, shift: T) -> Var {
        let v = self.map(a, |x| c * x + shift);
        self.push(Op::Affine { a, scale: c }, v, &[a])
    }

    /// One node for `base + Σᵢ cᵢ · vᵢ` (a Runge–Kutta stage combination); `base` may be absent.
    /// Terms with `cᵢ = 0` are dropped (all zero and no base: a constant zero of the terms' shape).
    ///
    /// # Panics
    /// If the shapes differ or there is neither a base nor a term.
    #[track_caller]
    pub fn lincomb(&mut self, base: Option<Var>, terms: &[(T, Var)]) -> Var {
        let first = base
            .or_else(|| terms.first().map(|t| t.1))
            .expect("lincomb: no base and no terms");
        let terms: Vec<(T, Var)> = terms
            .iter()
            .copied()
            .filter(|(c, _)| *c != T::ZERO)
            .collect();
        let shape = self.values[first.0].shape();
        let mut v = match base {
            Some(b) => self.values[b.0].clone(),
            None => Matrix::zeros(shape.0, shape.1),
        };
        for &(c, t) in &terms {
            let tm = &self.values[t.0];
            assert_eq!(
                tm.shape(),
                shape,
                "lincomb: term shape {:?} differs from {shape:?}",
                tm.shape()
            );
            for (x, y) in v.as_mut_slice().iter_mut().zip(tm.as_slice()) {
                *x += c * *y;
            }
        }
        let mut parents: Vec<Var> = terms.iter().map(|t| t.1).collect();
        parents.extend(base);
        self.push(Op::LinComb { base, terms }, v, &parents)
    }

    /// Elementwise cos.
    pub fn cos(&mut self, a: Var) -> Var {
        let v = self.map(a, T::cos);
        self.push(Op::Unary(a, Unary::Cos), v, &[a])
    }

    /// Elementwise exp.
    pub fn exp(&mut self, a: Var) -> Var {
        let v = self.map(a, T::exp);
        self.push(Op::Unary(a, Unary::Exp), v, &[a])
    }

    /// [`TapeError::Domain`] naming `op` at the first entry of `a` that is not positive and
    /// finite.
    pub(super) fn check_positive(&self, a: Var, op: &'static str) -> Result<(), TapeError> {
        match self.values[a.0]
            .as_slice()
            .iter()
            .enumerate()
            .find(|(_, x)| !(**x > T::ZERO && x.is_finite()))
        {
            Some((index, &value)) => Err(TapeError::Domain {
                op,
                index,
                value: value.to_f64(),
            }),
            None => Ok(()),
        }
    }

    /// Elementwise natural log.
    ///
    /// # Errors
    /// [`TapeError::Domain`] if an entry is not positive (or not finite).
    pub fn log(&mut self, a: Var) -> Result<Var, TapeError> {
        self.check_positive(a, "log")?;
        let v = self.map(a, T::ln);
        Ok(self.push(Op::Unary(a, Unary::Log), v, &[a]))
    }

    /// Elementwise `a²`.
    pub fn square(&mut self, a: Var) -> Var {
        let v = self.map(a, |x| x * x);
        self.push(Op::Unary(a, Unary::Square), v, &[a])
    }

    /// Elementwise `aᵖ` for positive entries.
    ///
    /// # Errors
    /// [`TapeError::Domain`] if an entry is not positive (or not finite).
    pub fn powf(&mut self, a: Var, p: T) -> Result<Var, TapeError> {
        self.check_positive(a, "powf")?;
        let v = self.map(a, |x| x.powf(p));
        Ok(self.push(Op::Unary(a, Unary::Powf(p)), v, &[a]))
    }

    /// `aᵖ` without the domain check, for callers that guarantee positive entries.
    pub(crate) fn powf_unchecked(&mut self, a: Var, p: T) -> Var {
        let v = self.map(a, |x| x.powf(p));
        self.push(Op::Unary(a, Unary::Powf(p)), v, &[a])
    }

    /// The reverse step of this family's ops: adds node `i`'s contributions to the
    /// gradients of its inputs, given its gradient `g`.
    pub(super) fn backprop_elementwise(
        &self,
        i: usize,
        g: &Matrix<T>,
        grads: &mut [Option<Matrix<T>>],
    ) {
        let val = &self.values;
        let out = &val[i];
        match &self.ops[i] {
            Op::Add(a, b) => {
                if let Some((ga, acc)) = self.slot_whole(grads, *a) {
                    add_or_copy(ga, acc, g);
                }
                if let Some((gb, acc)) = self.slot_whole(grads, *b) {
                    add_or_copy(gb, acc, g);
                }
            }
            Op::Sub(a, b) => {
                if let Some(ga) = self.slot(grads, *a) {
                    add_into(ga, g);
                }
                if let Some(gb) = self.slot(grads, *b) {
                    axpy(gb, -T::ONE, g);
                }
            }
            Op::Mul(a, b) => {
                if let Some(ga) = self.slot(grads, *a) {
                    zip3(ga, g, &val[b.0], |x, y| x * y);
                }
                if let Some(gb) = self.slot(grads, *b) {
                    zip3(gb, g, &val[a.0], |x, y| x * y);
                }
            }
            Op::Affine { a, scale } => {
                if let Some(ga) = self.slot(grads, *a) {
                    axpy(ga, *scale, g);
                }
            }
            Op::LinComb { base, terms } => {
                if let Some(b) = base
                    && let Some((gb, acc)) = self.slot_whole(grads, *b)
                {
                    add_or_copy(gb, acc, g);
                }
                for (c, t) in terms {
                    if let Some(gt) = self.slot(grads, *t) {
                        axpy(gt, *c, g);
                    }
                }
            }
            Op::Unary(a, u) => {
                if let Some(ga) = self.slot(grads, *a) {
                    let x = &val[a.0];
                    match *u {
                        Unary::Cos => zip3(ga, g, x, |gg, z| -gg * z.sin()),
                        Unary::Exp => zip3(ga, g, out, |gg, y| gg * y),
                        Unary::Log => zip3(ga, g, x, |gg, z| gg / z),
                        Unary::Square => zip3(ga, g, x, |gg, z| T::from_f64(2.0) * gg * z),
                        Unary::Powf(p) => zip3(ga, g, x, |gg, z| gg * p * z.powf(p - T::ONE)),
                    }
                }
            }
            _ => unreachable!("not a elementwise op"),
        }
    }
}
