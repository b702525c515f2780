//! Time per solve for every method on Arenstorf and on a 2-D neural-like right-hand side, and
//! Dormand–Prince 5(4) side by side with the crates.io `ode_solvers` crate at equal tolerance.
//!
//! `cargo bench -p odemorph-ode-solvers --bench solvers -- --warm-up-time 1 --measurement-time 3`

use criterion::measurement::WallTime;
use criterion::{BenchmarkGroup, Criterion, criterion_group, criterion_main};
use ode_solvers::problems::{self, Problem};
use ode_solvers::{
    AdaptiveOptions, AdaptiveSolver, FixedStepper, FixedSteps, Method, solve_adaptive,
};
use ode_solvers_ref::{Dopri5, OutputType, System, Vector4};
use std::hint::black_box;

/// Fixed-step counts per solve: Arenstorf needs many steps; the neural field is smooth.
const ARENSTORF_FIXED_STEPS: usize = 2000;
const NEURAL_FIXED_STEPS: usize = 10;
const TOL: f64 = 1e-7;

/// A 2 → 32 → 32 → 2 tanh MLP fed `[x, t]`, allocation-free (deterministic LCG weights).
struct NeuralField {
    w1: Vec<f64>,
    b1: Vec<f64>,
    w2: Vec<f64>,
    b2: Vec<f64>,
    w3: Vec<f64>,
    h1: Vec<f64>,
    h2: Vec<f64>,
}

const WIDTH: usize = 32;

impl NeuralField {
    fn new() -> Self {
        let mut s: u64 = 0x9E37_79B9_7F4A_7C15;
        let mut next = |scale: f64| {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0) * scale
        };
        let mut v = |n: usize, scale: f64| (0..n).map(|_| next(scale)).collect::<Vec<f64>>();
        Self {
            w1: v(WIDTH * 3, 0.8),
            b1: v(WIDTH, 0.1),
            w2: v(WIDTH * WIDTH, 1.0 / (WIDTH as f64).sqrt()),
            b2: v(WIDTH, 0.1),
            w3: v(2 * WIDTH, 1.0 / (WIDTH as f64).sqrt()),
            h1: vec![0.0; WIDTH],
            h2: vec![0.0; WIDTH],
        }
    }

    fn eval(&mut self, t: f64, x: &[f64], dx: &mut [f64]) {
        for i in 0..WIDTH {
            let w = &self.w1[3 * i..3 * i + 3];
            self.h1[i] = (w[0] * x[0] + w[1] * x[1] + w[2] * t + self.b1[i]).tanh();
        }
        for i in 0..WIDTH {
            let row = &self.w2[i * WIDTH..(i + 1) * WIDTH];
            let z: f64 = row.iter().zip(&self.h1).map(|(a, b)| a * b).sum();
            self.h2[i] = (z + self.b2[i]).tanh();
        }
        for (k, d) in dx.iter_mut().enumerate() {
            *d = self.w3[k * WIDTH..(k + 1) * WIDTH]
                .iter()
                .zip(&self.h2)
                .map(|(a, b)| a * b)
                .sum();
        }
    }
}

fn arenstorf(c: &mut Criterion) {
    let p = problems::arenstorf();
    let rhs = p.rhs_fn();
    let mut g = c.benchmark_group("arenstorf");
    for m in Method::ALL {
        if m.is_adaptive() {
            let mut solver =
                AdaptiveSolver::new(m.tableau(), 4, AdaptiveOptions::with_tol(TOL, TOL)).unwrap();
            let mut y = p.y0.clone();
            let stats = solver.solve(rhs, p.t0, p.t1, &mut y).unwrap();
            println!("arenstorf/{m} (rtol = atol = {TOL:e}): {stats:?}");
            g.bench_function(m.name(), |b| {
                b.iter(|| {
                    let mut y = p.y0.clone();
                    solver.solve(rhs, p.t0, p.t1, &mut y).unwrap();
                    black_box(y)
                })
            });
        } else {
            let mut stepper = FixedStepper::new(m.tableau(), 4);
            g.bench_function(format!("{m} ({ARENSTORF_FIXED_STEPS} steps)"), |b| {
                b.iter(|| {
                    let mut y = p.y0.clone();
                    stepper
                        .solve(
                            rhs,
                            p.t0,
                            p.t1,
                            &mut y,
                            FixedSteps::Count(ARENSTORF_FIXED_STEPS),
                        )
                        .unwrap();
                    black_box(y)
                })
            });
        }
    }
    g.finish();
}

fn neural(c: &mut Criterion) {
    let mut field = NeuralField::new();
    let mut g = c.benchmark_group("neural2d");
    let y0 = [0.3, -0.2];
    for m in Method::ALL {
        if m.is_adaptive() {
            let mut solver =
                AdaptiveSolver::new(m.tableau(), 2, AdaptiveOptions::with_tol(1e-6, 1e-6)).unwrap();
            let mut y = y0;
            let stats = solver
                .solve(|t, x, dx| field.eval(t, x, dx), 0.0, 1.0, &mut y)
                .unwrap();
            println!("neural2d/{m} (rtol = atol = 1e-6): {stats:?}");
            g.bench_function(m.name(), |b| {
                b.iter(|| {
                    let mut y = y0;
                    solver
                        .solve(|t, x, dx| field.eval(t, x, dx), 0.0, 1.0, &mut y)
                        .unwrap();
                    black_box(y)
                })
            });
        } else {
            let mut stepper = FixedStepper::new(m.tableau(), 2);
            g.bench_function(format!("{m} ({NEURAL_FIXED_STEPS} steps)"), |b| {
                b.iter(|| {
                    let mut y = y0;
                    stepper
                        .solve(
                            |t, x, dx| field.eval(t, x, dx),
                            0.0,
                            1.0,
                            &mut y,
                            FixedSteps::Count(NEURAL_FIXED_STEPS),
                        )
                        .unwrap();
                    black_box(y)
                })
            });
        }
    }
    g.finish();
}

/// The reference crate's system trait around an in-place right-hand side: a function pointer
/// (`Problem::rhs_fn`) or a function item it can inline.
struct RefSystem<R>(R);

impl<R: Fn(f64, &[f64], &mut [f64])> System<f64, Vector4<f64>> for RefSystem<R> {
    fn system(&self, t: f64, y: &Vector4<f64>, dy: &mut Vector4<f64>) {
        (self.0)(t, y.as_slice(), dy.as_mut_slice());
    }
}

/// The reference crate's output modes, by name: `Sparse` records every accepted step (its last
/// entry is the end state); `Dense` with an output increment of the whole span records only two
/// points.
const REF_OUTPUTS: [&str; 2] = ["Sparse", "Dense"];

/// One run of the reference `Dopri5` on Arenstorf with the output mode named `output`: the
/// last output and the statistics.
fn run_ref<R: Fn(f64, &[f64], &mut [f64])>(
    rhs: R,
    p: &Problem,
    output: &str,
) -> (Vector4<f64>, ode_solvers_ref::dop_shared::Stats) {
    let y0 = Vector4::from_column_slice(&p.y0);
    let mut st = Dopri5::new(RefSystem(rhs), p.t0, p.t1, p.t1 - p.t0, y0, TOL, TOL);
    st.set_output(if output == "Sparse" {
        OutputType::Sparse
    } else {
        OutputType::Dense
    });
    let stats = st.integrate().unwrap();
    (*st.y_out().last().unwrap(), stats)
}

/// Ours (slices and generic `[f64; 4]`) and the reference (`Sparse` and `Dense` output) with
/// the same right-hand side, under ids prefixed by `prefix`.
fn dopri5_side_by_side<R: Fn(f64, &[f64], &mut [f64]) + Copy>(
    g: &mut BenchmarkGroup<'_, WallTime>,
    prefix: &str,
    rhs: R,
    p: &Problem,
    opts: &AdaptiveOptions,
) {
    let mut solver = AdaptiveSolver::new(Method::Dopri5.tableau(), 4, opts.clone()).unwrap();
    g.bench_function(format!("{prefix}ours (AdaptiveSolver, slices)"), |b| {
        b.iter(|| {
            let mut y = p.y0.clone();
            solver.solve(rhs, p.t0, p.t1, &mut y).unwrap();
            black_box(y)
        })
    });
    g.bench_function(format!("{prefix}ours (generic, [f64; 4])"), |b| {
        let tab = Method::Dopri5.tableau();
        let y0: [f64; 4] = p.y0.clone().try_into().unwrap();
        b.iter(|| {
            let f = |t: f64, y: &[f64; 4]| {
                let mut d = [0.0; 4];
                rhs(t, y, &mut d);
                d
            };
            black_box(solve_adaptive(&tab, f, p.t0, p.t1, y0, opts).unwrap().y)
        })
    });
    for label in REF_OUTPUTS {
        g.bench_function(
            format!("{prefix}ode_solvers 0.6 (Dopri5, Vector4, {label})"),
            |b| b.iter(|| black_box(run_ref(rhs, p, label).0)),
        );
    }
}

fn versus_ode_solvers(c: &mut Criterion) {
    let p: Problem = problems::arenstorf();
    // Both: Hairer's DOPRI5 controller (PI, β = 0.04, safety 0.9, factors 0.2–10, HINIT).
    let opts = AdaptiveOptions::hairer(TOL, TOL);
    let mut solver = AdaptiveSolver::new(Method::Dopri5.tableau(), 4, opts.clone()).unwrap();

    let mut y = p.y0.clone();
    let s_ours = solver.solve(p.rhs_fn(), p.t0, p.t1, &mut y).unwrap();
    println!("dopri5 at rtol = atol = {TOL:e} on arenstorf:\n  ours:        {s_ours:?} y = {y:?}");
    for label in REF_OUTPUTS {
        let (y_ref, s_ref) = run_ref(p.rhs_fn(), &p, label);
        println!(
            "  ode_solvers ({label}): evals {} accepted {} rejected {} y = {:?}",
            s_ref.num_eval,
            s_ref.accepted_steps,
            s_ref.rejected_steps,
            y_ref.as_slice()
        );
    }

    let mut g = c.benchmark_group("dopri5_vs_ode_solvers");
    // The right-hand side through a function pointer, as before; then passed by name
    // (`problems::arenstorf_rhs`), so that each solver can inline it.
    dopri5_side_by_side(&mut g, "", p.rhs_fn(), &p, &opts);
    dopri5_side_by_side(&mut g, "inlined rhs/", problems::arenstorf_rhs, &p, &opts);
    g.finish();
}

criterion_group!(benches, arenstorf, neural, versus_ode_solvers);
criterion_main!(benches);
