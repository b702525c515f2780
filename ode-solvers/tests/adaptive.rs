//! Adaptive solves: Hairer's published DOPRI5 run, tolerance proportionality on the standard
//! problems, dense output accuracy, trajectories.

use crate::max_diff;
use ode_solvers::problems::{self, Problem};
use ode_solvers::{
    AdaptiveOptions, AdaptiveSolver, Controller, Method, solve_adaptive, solve_adaptive_at,
};

/// Hairer's `dr_dopri5.f`: Arenstorf, rtol = atol = 1e-7, h0 = 1e-4, PI controller β = 0.04.
/// Published: 238 steps, 217 accepted, 21 rejected, 1430 evaluations (Hairer counts two at the
/// start, we count the one we make), y(T) ≈ (0.99400217040, 9.0409e-6).
#[test]
fn hairer_dopri5_arenstorf_run_is_reproduced() {
    let p = problems::arenstorf();
    let mut opts = AdaptiveOptions::hairer(1e-7, 1e-7);
    opts.h0 = Some(1e-4);
    let sol = solve_adaptive(
        &Method::Dopri5.tableau(),
        |t, y: &Vec<f64>| p.f(t, y),
        p.t0,
        p.t1,
        p.y0.clone(),
        &opts,
    )
    .unwrap();
    assert_eq!(sol.stats.steps, 238);
    assert_eq!(sol.stats.accepted, 217);
    assert_eq!(sol.stats.rejected, 21);
    assert!(
        sol.stats.nfev.abs_diff(1430) <= 2,
        "nfev {}",
        sol.stats.nfev
    );
    assert!((sol.y[0] - 0.99400217040).abs() < 1e-10, "{:?}", sol.y);
    assert!((sol.y[1] - 9.0409e-6).abs() < 1e-9, "{:?}", sol.y);

    // The in-place solver takes exactly the same steps.
    let mut solver = AdaptiveSolver::new(Method::Dopri5.tableau(), 4, opts).unwrap();
    let mut y = p.y0.clone();
    let stats = solver.solve(p.rhs_fn(), p.t0, p.t1, &mut y).unwrap();
    assert_eq!(stats, sol.stats);
    assert_eq!(
        y.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
        sol.y.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
    );
}

/// End error against the reference for one method, problem and tolerance.
fn end_error(m: Method, p: &Problem, tol: f64, controller: Controller) -> (f64, usize) {
    let opts = AdaptiveOptions {
        controller,
        ..AdaptiveOptions::with_tol(tol, tol)
    };
    let mut solver = AdaptiveSolver::new(m.tableau(), p.dim(), opts).unwrap();
    let mut y = p.y0.clone();
    let stats = solver.solve(p.rhs_fn(), p.t0, p.t1, &mut y).unwrap();
    let yref = p.reference_end();
    let scale = yref.iter().fold(1.0f64, |a, v| a.max(v.abs()));
    (max_diff(&y, &yref) / scale, stats.steps)
}

#[test]
fn end_error_falls_with_tolerance() {
    let problems = [
        problems::arenstorf(),
        problems::lorenz(),
        problems::vanderpol(),
    ];
    for m in Method::ALL.into_iter().filter(|m| m.is_adaptive()) {
        // Low-order pairs need ~tol^(-1/2) steps: keep them to moderate tolerances.
        let tols: &[f64] = match m {
            Method::AdaptiveHeun => &[1e-3, 1e-4, 1e-5, 1e-6],
            // Fehlberg's error constant is tiny (1/512): it needs tight tolerances.
            Method::Fehlberg2 => &[1e-6, 1e-7, 1e-8, 1e-9],
            Method::Bosh3 => &[1e-4, 1e-6, 1e-8],
            _ => &[1e-5, 1e-7, 1e-9, 1e-11],
        };
        for p in &problems {
            for controller in [Controller::Integral, Controller::hairer_pi()] {
                let errs: Vec<(f64, usize)> = tols
                    .iter()
                    .map(|&tol| end_error(m, p, tol, controller))
                    .collect();
                println!("{m} {} {controller:?}: {errs:?}", p.name);
                for w in errs.windows(2) {
                    assert!(
                        w[1].0 < w[0].0,
                        "{m} on {}: error did not fall: {errs:?}",
                        p.name
                    );
                }
                // Overall, the error falls at least like tol^0.6.
                let (e_first, e_last) = (errs[0].0, errs[errs.len() - 1].0);
                let (t_first, t_last) = (tols[0], tols[tols.len() - 1]);
                assert!(
                    e_last / e_first <= (t_last / t_first).powf(0.6),
                    "{m} on {}: {errs:?}",
                    p.name
                );
                // Global error at the tightest tolerance, relative to it (Lorenz amplifies
                // local errors by ~e^(0.9·10)).
                let (err, _) = errs[errs.len() - 1];
                let tol = tols[tols.len() - 1];
                let mut factor = match p.name {
                    "lorenz" | "arenstorf" => 1e5,
                    _ => 1e3,
                };
                // Fehlberg 2(1) estimates the error of its first-order solution, whose error
                // constant is 1/512: it under-estimates the error of the propagated solution.
                if m == Method::Fehlberg2 {
                    factor *= 1e3;
                }
                assert!(
                    err < factor * tol,
                    "{m} on {}: error {err:e} at tol {tol:e}",
                    p.name
                );
            }
        }
    }
}

/// Exact flow of `problems::linear` over time `s` from `y`:
/// `e^(−s)·[[cos 2s, sin 2s], [−sin 2s, cos 2s]]·y`.
fn linear_flow(s: f64, y: &[f64]) -> Vec<f64> {
    let (sn, cs) = (2.0 * s).sin_cos();
    let d = (-s).exp();
    vec![d * (cs * y[0] + sn * y[1]), d * (-sn * y[0] + cs * y[1])]
}

/// Dense output at each step's points θ = 1/4, 1/2, 3/4 against the exact flow from the step's
/// start: the interpolation error alone, without the global error.
fn local_dense_error(tab: &ode_solvers::Tableau, tol: f64) -> (f64, Vec<f64>, Vec<f64>) {
    let p = problems::linear();
    let opts = AdaptiveOptions {
        trajectory: true,
        ..AdaptiveOptions::with_tol(tol, tol)
    };
    let f = |t, y: &Vec<f64>| p.f(t, y);
    let sol = solve_adaptive(tab, f, p.t0, p.t1, p.y0.clone(), &opts).unwrap();
    let tr = sol.trajectory.unwrap();
    let t_eval: Vec<f64> =
        tr.t.windows(2)
            .flat_map(|w| [0.25, 0.5, 0.75].map(|th| w[0] + th * (w[1] - w[0])))
            .collect();
    let dense = solve_adaptive_at(tab, f, p.t0, p.t1, p.y0.clone(), &t_eval, &opts).unwrap();
    let mut worst = 0.0f64;
    for (i, y) in dense.output.iter().enumerate() {
        let k = i / 3;
        let local = linear_flow(t_eval[i] - tr.t[k], &tr.y[k]);
        worst = worst.max(max_diff(y, &local));
    }
    (worst, t_eval, dense.output.concat())
}

#[test]
fn dense_output_is_accurate_between_steps() {
    let p = problems::linear();
    for (m, tol, bound) in [(Method::Dopri5, 1e-8, 1e-8), (Method::Bosh3, 1e-8, 1e-8)] {
        let (worst, t_eval, flat) = local_dense_error(&m.tableau(), tol);
        println!("{m}: worst local dense error {worst:e} at tol {tol:e}");
        assert!(worst < bound, "{m}: dense error {worst:e}");
        // The slice path gives the same numbers.
        let mut solver =
            AdaptiveSolver::new(m.tableau(), 2, AdaptiveOptions::with_tol(tol, tol)).unwrap();
        let mut y = p.y0.clone();
        let mut out = vec![0.0; 2 * t_eval.len()];
        solver
            .solve_at(p.rhs_fn(), p.t0, p.t1, &mut y, &t_eval, &mut out)
            .unwrap();
        assert!(
            max_diff(&flat, &out) < 1e-15,
            "{m}: slice and generic dense output differ"
        );
    }
}

#[test]
fn dopri5_interpolant_beats_hermite() {
    // Same steps, two interpolants: the fourth-order one is more accurate mid-step.
    let dp = Method::Dopri5.tableau();
    let hermite = dp
        .clone()
        .with_interpolant(ode_solvers::Interpolant::CubicHermite)
        .unwrap();
    for tol in [1e-4, 1e-6, 1e-8] {
        let (e4, e3) = (
            local_dense_error(&dp, tol).0,
            local_dense_error(&hermite, tol).0,
        );
        println!("dopri5 dense at tol {tol:e}: 4th-order {e4:e}, Hermite {e3:e}");
        assert!(e4 < e3, "{e4:e} vs {e3:e}");
    }
}

#[test]
fn trajectory_and_backward_integration() {
    let p = problems::kepler();
    let opts = AdaptiveOptions {
        trajectory: true,
        ..AdaptiveOptions::with_tol(1e-10, 1e-10)
    };
    let tab = Method::Dopri8.tableau();
    let fwd = solve_adaptive(
        &tab,
        |t, y: &Vec<f64>| p.f(t, y),
        0.0,
        20.0,
        p.y0.clone(),
        &opts,
    )
    .unwrap();
    let tr = fwd.trajectory.as_ref().unwrap();
    assert_eq!(tr.t.len(), fwd.stats.accepted + 1);
    assert!(tr.t.windows(2).all(|w| w[1] > w[0]));
    assert_eq!(tr.t[tr.t.len() - 1].to_bits(), 20.0f64.to_bits());
    for (t, y) in tr.t.iter().zip(&tr.y) {
        assert!(max_diff(y, &problems::kepler_exact(*t)) < 1e-7, "t = {t}");
        assert!((problems::kepler_energy(y) + 0.5).abs() < 1e-9);
    }
    // Integrating back from t = 20 returns to the start.
    let back = solve_adaptive(
        &tab,
        |t, y: &Vec<f64>| p.f(t, y),
        20.0,
        0.0,
        fwd.y.clone(),
        &opts,
    )
    .unwrap();
    assert!(max_diff(&back.y, &p.y0) < 1e-7, "{:?}", back.y);
}

#[test]
fn reference_end_values_are_reproduced() {
    for p in Problem::all() {
        for (m, tol) in [(Method::Dopri8, 1e-13), (Method::Dopri5, 1e-12)] {
            let (err, _) = end_error(m, &p, tol, Controller::Integral);
            let bound = match p.name {
                "lorenz" | "arenstorf" => 1e-7,
                _ => 1e-9,
            };
            println!("{m} on {}: reference error {err:e}", p.name);
            assert!(err < bound, "{m} on {}: {err:e}", p.name);
        }
    }
    let k = problems::kepler();
    assert!((problems::kepler_energy(&k.y0) + 0.5).abs() < 1e-15);
    let l = problems::kepler_angular_momentum(&k.reference_end());
    assert!((l - 0.75f64.sqrt()).abs() < 1e-12);
}
