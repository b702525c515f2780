//! Every supported state type integrates to the same answer (bit for bit: all of them
//! accumulate `self + Σ cᵢ·xᵢ` in the same order).

use faer::Mat;
use nalgebra::{DVector, SVector};
use ode_solvers::problems::{self, kepler_exact};
use ode_solvers::{
    AdaptiveOptions, AdaptiveSolver, ErrorNorm, FixedStepper, FixedSteps, Method, Solution, State,
    Tableau, VectorSpace, solve_adaptive, solve_fixed,
};
use std::ops::{Add, Mul};

fn kepler_into(y: &[f64], dy: &mut [f64]) {
    problems::kepler().rhs(0.0, y, dy);
}

fn kepler_vec(y: &[f64]) -> Vec<f64> {
    let mut d = vec![0.0; 4];
    kepler_into(y, &mut d);
    d
}

/// A user type with vector-space operators only (stands in for ndarray & co).
#[derive(Clone, Debug)]
struct Plain(Vec<f64>);
impl Add for Plain {
    type Output = Plain;
    fn add(self, o: Plain) -> Plain {
        Plain(self.0.iter().zip(&o.0).map(|(a, b)| a + b).collect())
    }
}
impl Mul<f64> for Plain {
    type Output = Plain;
    fn mul(self, c: f64) -> Plain {
        Plain(self.0.iter().map(|a| a * c).collect())
    }
}
impl<'a> IntoIterator for &'a Plain {
    type Item = &'a f64;
    type IntoIter = std::slice::Iter<'a, f64>;
    fn into_iter(self) -> Self::IntoIter {
        self.0.iter()
    }
}

/// Runs one fixed and one adaptive solve with state type `S` and returns both end states.
fn both<S: ErrorNorm>(
    tab_fixed: &Tableau,
    tab_adaptive: &Tableau,
    y0: S,
    f: impl Fn(&S) -> S + Copy,
    to_vec: impl Fn(&S) -> Vec<f64>,
) -> (Vec<f64>, Vec<f64>, Solution<S>) {
    let fixed = solve_fixed(
        tab_fixed,
        |_t, y: &S| f(y),
        0.0,
        5.0,
        y0.clone(),
        FixedSteps::Count(500),
        false,
    )
    .unwrap();
    let opts = AdaptiveOptions::with_tol(1e-9, 1e-9);
    let adaptive = solve_adaptive(tab_adaptive, |_t, y: &S| f(y), 0.0, 5.0, y0, &opts).unwrap();
    (to_vec(&fixed.y), to_vec(&adaptive.y), adaptive)
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn all_state_types_agree_bit_for_bit() {
    let (tf, ta) = (Method::Rk4.tableau(), Method::Dopri5.tableau());
    let y0 = problems::kepler().y0;

    let (fv, av, sol) = both(
        &tf,
        &ta,
        y0.clone(),
        |y: &Vec<f64>| kepler_vec(y),
        |y| y.clone(),
    );
    let stats = sol.stats;
    assert!(crate::max_diff(&av, &kepler_exact(5.0)) < 1e-7);
    assert!(crate::max_diff(&fv, &kepler_exact(5.0)) < 1e-6);

    let arr: [f64; 4] = y0.clone().try_into().unwrap();
    let (f, a, s) = both(
        &tf,
        &ta,
        arr,
        |y: &[f64; 4]| kepler_vec(y).try_into().unwrap(),
        |y| y.to_vec(),
    );
    assert_eq!(
        (bits(&f), bits(&a), s.stats),
        (bits(&fv), bits(&av), stats),
        "[f64; 4]"
    );

    let sv = SVector::<f64, 4>::from_column_slice(&y0);
    let (f, a, s) = both(
        &tf,
        &ta,
        sv,
        |y: &SVector<f64, 4>| SVector::from_vec(kepler_vec(y.as_slice())),
        |y| y.as_slice().to_vec(),
    );
    assert_eq!(
        (bits(&f), bits(&a), s.stats),
        (bits(&fv), bits(&av), stats),
        "SVector"
    );

    let dv = DVector::from_vec(y0.clone());
    let (f, a, s) = both(
        &tf,
        &ta,
        dv,
        |y: &DVector<f64>| DVector::from_vec(kepler_vec(y.as_slice())),
        |y| y.as_slice().to_vec(),
    );
    assert_eq!(
        (bits(&f), bits(&a), s.stats),
        (bits(&fv), bits(&av), stats),
        "DVector"
    );

    let m = Mat::<f64>::from_fn(4, 1, |i, _| y0[i]);
    let (f, a, s) = both(
        &tf,
        &ta,
        m,
        |y: &Mat<f64>| {
            let d = kepler_vec(y.col_as_slice(0));
            Mat::from_fn(4, 1, |i, _| d[i])
        },
        |y| y.col_as_slice(0).to_vec(),
    );
    assert_eq!(
        (bits(&f), bits(&a), s.stats),
        (bits(&fv), bits(&av), stats),
        "faer Mat"
    );

    let a1 = ndarray::Array1::from_vec(y0.to_vec());
    let (f, a, s) = both(
        &tf,
        &ta,
        a1,
        |y: &ndarray::Array1<f64>| ndarray::Array1::from_vec(kepler_vec(&y.to_vec())),
        |y| y.to_vec(),
    );
    assert_eq!(
        (bits(&f), bits(&a), s.stats),
        (bits(&fv), bits(&av), stats),
        "ndarray Array1"
    );

    let ws = VectorSpace(SVector::<f64, 4>::from_column_slice(&y0));
    let (f, a, s) = both(
        &tf,
        &ta,
        ws,
        |y: &VectorSpace<SVector<f64, 4>>| {
            VectorSpace(SVector::from_vec(kepler_vec(y.0.as_slice())))
        },
        |y| y.0.as_slice().to_vec(),
    );
    assert_eq!(
        (bits(&f), bits(&a), s.stats),
        (bits(&fv), bits(&av), stats),
        "VectorSpace<SVector>"
    );

    let pl = VectorSpace(Plain(y0.clone()));
    let (f, a, s) = both(
        &tf,
        &ta,
        pl,
        |y: &VectorSpace<Plain>| VectorSpace(Plain(kepler_vec(&y.0.0))),
        |y| y.0.0.clone(),
    );
    assert_eq!(
        (bits(&f), bits(&a), s.stats),
        (bits(&fv), bits(&av), stats),
        "VectorSpace<Plain>"
    );

    // The in-place slice path.
    let mut y = y0.clone();
    FixedStepper::new(tf.clone(), 4)
        .solve(
            |_t, y, dy| kepler_into(y, dy),
            0.0,
            5.0,
            &mut y,
            FixedSteps::Count(500),
        )
        .unwrap();
    assert_eq!(bits(&y), bits(&fv), "FixedStepper");
    let mut y = y0.clone();
    let st = AdaptiveSolver::new(ta.clone(), 4, AdaptiveOptions::with_tol(1e-9, 1e-9))
        .unwrap()
        .solve(|_t, y, dy| kepler_into(y, dy), 0.0, 5.0, &mut y)
        .unwrap();
    assert_eq!((bits(&y), st), (bits(&av), stats), "AdaptiveSolver");
}

#[test]
fn scalar_state() {
    let sol = solve_adaptive(
        &Method::Dopri8.tableau(),
        |_t, y: &f64| -y,
        0.0,
        2.0,
        1.0,
        &AdaptiveOptions::with_tol(1e-12, 1e-12),
    )
    .unwrap();
    assert!((sol.y - (-2.0f64).exp()).abs() < 1e-12);
    assert!(State::is_finite(&sol.y));
    assert!(!State::is_finite(&f64::NAN));
}

#[test]
fn matrix_state_integrates_the_matrix_exponential() {
    // X' = A·X, X(0) = I gives X(t) = exp(tA); for A = [[0, 1], [−1, 0]], a rotation.
    let a = nalgebra::Matrix2::new(0.0, 1.0, -1.0, 0.0);
    let sol = solve_fixed(
        &Method::Rk4Classic.tableau(),
        |_t, x: &nalgebra::Matrix2<f64>| a * x,
        0.0,
        1.0,
        nalgebra::Matrix2::identity(),
        FixedSteps::Size(0.01),
        false,
    )
    .unwrap();
    let (s, c) = 1.0f64.sin_cos();
    let exact = nalgebra::Matrix2::new(c, s, -s, c);
    assert!((sol.y - exact).amax() < 1e-9);
    assert_eq!(sol.stats.steps, 100);
}

#[test]
fn rk_step_matches_the_in_place_step() {
    for m in Method::ALL {
        let tab = m.tableau();
        let p = problems::arenstorf();
        let g = rk_step_generic(&tab, &p);
        let mut y = p.y0.clone();
        FixedStepper::new(tab, 4).step(p.rhs_fn(), 0.3, &mut y, 0.01);
        assert_eq!(bits(&g), bits(&y), "{m}");
    }
}

fn rk_step_generic(tab: &Tableau, p: &problems::Problem) -> Vec<f64> {
    ode_solvers::rk_step(tab, &mut |t, y: &Vec<f64>| p.f(t, y), 0.3, &p.y0, 0.01)
}

#[test]
fn slice_path_matches_generic_path_in_every_dimension() {
    // y' = A·y with a fixed, dimension-dependent A: covers the unrolled (1–8) and the general
    // (> 8) combination loops of the slice solvers.
    for dim in [1usize, 2, 3, 5, 8, 9, 12] {
        let a: Vec<f64> = (0..dim * dim)
            .map(|i| ((i * 7 % 11) as f64 - 5.0) / (5.0 * dim as f64))
            .collect();
        let rhs = |_t: f64, y: &[f64], dy: &mut [f64]| {
            for (i, d) in dy.iter_mut().enumerate() {
                *d = (0..dim).map(|j| a[i * dim + j] * y[j]).sum();
            }
        };
        let y0: Vec<f64> = (0..dim).map(|i| 1.0 + i as f64 * 0.1).collect();
        for m in [Method::Dopri5, Method::Dopri8, Method::Bosh3] {
            let opts = AdaptiveOptions::with_tol(1e-8, 1e-8);
            let generic = solve_adaptive(
                &m.tableau(),
                |t, y: &Vec<f64>| {
                    let mut d = vec![0.0; dim];
                    rhs(t, y, &mut d);
                    d
                },
                0.0,
                3.0,
                y0.clone(),
                &opts,
            )
            .unwrap();
            let mut y = y0.clone();
            let stats = AdaptiveSolver::new(m.tableau(), dim, opts)
                .unwrap()
                .solve(rhs, 0.0, 3.0, &mut y)
                .unwrap();
            assert_eq!(
                (bits(&y), stats),
                (bits(&generic.y), generic.stats),
                "{m}, dim {dim}"
            );
            let fixed = solve_fixed(
                &m.tableau(),
                |t, y: &Vec<f64>| {
                    let mut d = vec![0.0; dim];
                    rhs(t, y, &mut d);
                    d
                },
                0.0,
                3.0,
                y0.clone(),
                FixedSteps::Count(30),
                false,
            )
            .unwrap();
            let mut y = y0.clone();
            FixedStepper::new(m.tableau(), dim)
                .solve(rhs, 0.0, 3.0, &mut y, FixedSteps::Count(30))
                .unwrap();
            assert_eq!(bits(&y), bits(&fixed.y), "{m}, dim {dim} (fixed)");
        }
    }
}

/// Checks `copy_from`, `add_scaled_assign` and `add_scaled` of one state type against the same
/// arithmetic on plain `f64`s, bit for bit, including a term list longer than the 16 terms the
/// slice implementations assemble on the stack at a time.
fn check_in_place_ops<S: State>(make: impl Fn(&[f64]) -> S, read: impl Fn(&S) -> Vec<f64>) {
    check_in_place_ops_n(4, make, read);
}

fn check_in_place_ops_n<S: State>(
    n: usize,
    make: impl Fn(&[f64]) -> S,
    read: impl Fn(&S) -> Vec<f64>,
) {
    let vecs: Vec<Vec<f64>> = (0..20)
        .map(|j| {
            (0..n)
                .map(|i| 0.1 * (i as f64 + 1.0) - 0.37 * j as f64)
                .collect()
        })
        .collect();
    let states: Vec<S> = vecs.iter().map(|v| make(v)).collect();
    let coef = |j: usize| (j as f64 - 7.5) / 3.0;
    for len in [0usize, 1, 3, 16, 17, 19] {
        let terms: Vec<(f64, &S)> = (0..len).map(|j| (coef(j), &states[j + 1])).collect();
        let mut expected = vecs[0].clone();
        for (j, v) in vecs[1..=len].iter().enumerate() {
            for (e, x) in expected.iter_mut().zip(v) {
                *e += coef(j) * x;
            }
        }
        // copy_from overwrites, then the axpy accumulates left to right.
        let mut out = make(&vecs[5]);
        out.copy_from(&states[0]);
        assert_eq!(bits(&read(&out)), bits(&vecs[0]), "copy_from");
        out.add_scaled_assign(&terms);
        assert_eq!(
            bits(&read(&out)),
            bits(&expected),
            "add_scaled_assign, {len} terms"
        );
        let fresh = states[0].add_scaled(&terms);
        assert_eq!(
            bits(&read(&fresh)),
            bits(&expected),
            "add_scaled, {len} terms"
        );
        // The fused form the stepper uses: `out ← base + Σ cᵢ·xᵢ`.
        let mut fused = make(&vecs[7]);
        fused.set_combination(&states[0], terms.iter().copied());
        assert_eq!(
            bits(&read(&fused)),
            bits(&expected),
            "set_combination, {len} terms"
        );
        // The source of copy_from is untouched.
        assert_eq!(bits(&read(&states[0])), bits(&vecs[0]));
    }
    // `y + (−1)·y` is an exact zero (the error estimate relies on it).
    let mut z = states[3].clone();
    z.add_scaled_assign(&[(-1.0, &states[3])]);
    assert!(read(&z).iter().all(|v| v.to_bits() == 0));
}

#[test]
fn in_place_ops_on_every_state_type() {
    check_in_place_ops(|v| v.to_vec(), |s: &Vec<f64>| s.clone());
    check_in_place_ops(
        |v| -> [f64; 4] { v.try_into().unwrap() },
        |s: &[f64; 4]| s.to_vec(),
    );
    check_in_place_ops(SVector::<f64, 4>::from_column_slice, |s| {
        s.as_slice().to_vec()
    });
    check_in_place_ops(DVector::from_column_slice, |s| s.as_slice().to_vec());
    check_in_place_ops(
        |v| nalgebra::DMatrix::from_column_slice(2, 2, v),
        |s| s.as_slice().to_vec(),
    );
    check_in_place_ops(
        |v| Mat::<f64>::from_fn(2, 2, |i, j| v[j * 2 + i]),
        |s: &Mat<f64>| (0..2).flat_map(|j| s.col_as_slice(j).to_vec()).collect(),
    );
    check_in_place_ops(|v| ndarray::Array1::from_vec(v.to_vec()), |s| s.to_vec());
    check_in_place_ops(
        |v| ndarray::Array2::from_shape_vec((2, 2), v.to_vec()).unwrap(),
        |s| s.iter().copied().collect(),
    );
    check_in_place_ops(
        |v| VectorSpace(SVector::<f64, 4>::from_column_slice(v)),
        |s| s.0.as_slice().to_vec(),
    );
    check_in_place_ops(|v| VectorSpace(Plain(v.to_vec())), |s| s.0.0.clone());
    check_in_place_ops_n(1, |v| v[0], |s: &f64| vec![*s]);
}

#[test]
fn in_place_ops_on_slices_of_every_length() {
    // The unrolled lengths (1–8) and the general loop (> 8) of the `Vec<f64>` combination.
    for n in 0..12 {
        let x: Vec<f64> = (0..n).map(|i| i as f64 * 0.3 - 1.0).collect();
        let y: Vec<f64> = (0..n).map(|i| 2.0 - i as f64 * 0.7).collect();
        let mut out = vec![0.5; n];
        ode_solvers::state::axpy_slice(&mut out, &[(0.25, &x), (-3.0, &y)]);
        let expected: Vec<f64> = (0..n).map(|i| 0.5 + 0.25 * x[i] + -3.0 * y[i]).collect();
        assert_eq!(bits(&out), bits(&expected), "length {n}");
        // copy_from into a vector of another length takes over the length.
        let mut v = vec![1.0; n + 2];
        v.copy_from(&x);
        assert_eq!(bits(&v), bits(&x), "length {n}");
    }
}

#[test]
#[should_panic(expected = "state length mismatch")]
fn in_place_ops_reject_mismatched_lengths() {
    let mut a = vec![1.0, 2.0, 3.0];
    a.add_scaled_assign(&[(1.0, &vec![1.0, 2.0])]);
}
