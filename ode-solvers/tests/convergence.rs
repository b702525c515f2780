//! Empirical order of convergence of every method (and of both solutions of every pair) on
//! problems with closed-form solutions.

use crate::max_diff;
use ode_solvers::{FixedSteps, Method, Tableau, problems, solve_fixed};

/// y' = cos(t)·y, y(0) = 1 → y = exp(sin t) on [0, 2]: non-autonomous, so the nodes `c` are
/// exercised directly.
fn nonautonomous_error(tab: &Tableau, n: usize) -> f64 {
    let t1 = 2.0;
    let sol = solve_fixed(
        tab,
        |t, y: &f64| t.cos() * y,
        0.0,
        t1,
        1.0,
        FixedSteps::Count(n),
        false,
    )
    .unwrap();
    (sol.y - t1.sin().exp()).abs()
}

/// The Kepler orbit (e = 0.5) of `problems::kepler` on [0, 3]: non-linear, exact by Kepler's
/// equation. (The linear problem is avoided: on linear problems some methods are of higher
/// order than their nominal one, e.g. `dopri8` shows 9.3.)
fn kepler_error(tab: &Tableau, n: usize) -> f64 {
    let p = problems::kepler();
    let sol = solve_fixed(
        tab,
        |t, y: &Vec<f64>| p.f(t, y),
        0.0,
        3.0,
        p.y0.clone(),
        FixedSteps::Count(4 * n),
        false,
    )
    .unwrap();
    max_diff(&sol.y, &problems::kepler_exact(3.0))
}

/// Least-squares slope of log(error) against log(h) over step counts `ns`.
fn observed_order(err: impl Fn(usize) -> f64, ns: &[usize]) -> f64 {
    let pts: Vec<(f64, f64)> = ns
        .iter()
        .map(|&n| ((1.0 / n as f64).ln(), err(n).ln()))
        .collect();
    let m = pts.len() as f64;
    let (sx, sy) = pts.iter().fold((0.0, 0.0), |(a, b), (x, y)| (a + x, b + y));
    let (mx, my) = (sx / m, sy / m);
    let num: f64 = pts.iter().map(|(x, y)| (x - mx) * (y - my)).sum();
    let den: f64 = pts.iter().map(|(x, _)| (x - mx).powi(2)).sum();
    num / den
}

/// Step counts in the asymptotic range above round-off for a method of order `p` (Kepler).
fn counts(p: u32) -> Vec<usize> {
    match p {
        1 => vec![2000, 4000, 8000, 16000],
        2 => vec![200, 400, 800, 1600],
        3 | 4 => vec![40, 80, 160, 320],
        5 => vec![20, 30, 40, 60],
        7 => vec![10, 14, 20, 28],
        _ => vec![6, 8, 10, 14],
    }
}

/// Order on the (autonomous, non-linear) Kepler problem. Together with the row-sum check
/// `cᵢ = Σⱼ aᵢⱼ` of `tableaus.rs` this covers every order condition: a non-autonomous problem
/// is the autonomous one with `t' = 1` appended.
fn check(tab: &Tableau, label: &str) -> f64 {
    let p = f64::from(tab.order());
    let o = observed_order(|n| kepler_error(tab, n), &counts(tab.order()));
    println!("{label}: nominal {p}, observed {o:.3} (Kepler)");
    assert!((o - p).abs() <= 0.3, "{label}: order {o} vs {p} (Kepler)");
    o
}

#[test]
fn every_method_converges_at_its_nominal_order() {
    for m in Method::ALL {
        let tab = m.tableau();
        check(&tab, m.name());
        // And directly on a non-autonomous problem.
        let ns = match tab.order() {
            1 => vec![400, 800, 1600, 3200],
            2 => vec![100, 200, 400, 800],
            3 | 4 => vec![40, 80, 160, 320],
            5 => vec![10, 20, 40, 80],
            _ => vec![4, 6, 8, 12],
        };
        let o = observed_order(|n| nonautonomous_error(&tab, n), &ns);
        println!("{m}: observed {o:.3} (non-autonomous)");
        assert!(
            (o - f64::from(tab.order())).abs() <= 0.3,
            "{m}: order {o} (non-autonomous)"
        );
    }
}

#[test]
fn embedded_solutions_converge_at_their_order() {
    for m in Method::ALL.into_iter().filter(|m| m.is_adaptive()) {
        let emb = m.tableau().embedded_solution().unwrap();
        assert_eq!(Some(emb.order()), m.tableau().err_order());
        check(&emb, &format!("{m} (embedded)"));
    }
}
