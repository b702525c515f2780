//! Property tests on random linear systems `y' = A·y`.

use crate::max_diff;
use ode_solvers::{
    AdaptiveOptions, FixedSteps, Method, solve_adaptive, solve_adaptive_at, solve_fixed,
};
use proptest::prelude::*;

fn system(dim: usize) -> impl Strategy<Value = (Vec<f64>, Vec<f64>)> {
    (
        prop::collection::vec(-1.0..1.0f64, dim * dim),
        prop::collection::vec(-1.0..1.0f64, dim),
    )
}

fn apply(a: &[f64], y: &[f64]) -> Vec<f64> {
    let d = y.len();
    (0..d)
        .map(|i| (0..d).map(|j| a[i * d + j] * y[j]).sum())
        .collect()
}

fn fixed_end(m: Method, a: &[f64], y0: &[f64], n: usize) -> Vec<f64> {
    solve_fixed(
        &m.tableau(),
        |_t, y: &Vec<f64>| apply(a, y),
        0.0,
        1.0,
        y0.to_vec(),
        FixedSteps::Count(n),
        false,
    )
    .unwrap()
    .y
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 32, ..ProptestConfig::default() })]

    /// Halving the step divides the difference of successive solutions by ≈ 2^p.
    #[test]
    fn halving_the_step_converges_at_the_methods_order((a, y0) in (2usize..=3).prop_flat_map(system)) {
        for m in Method::ALL {
            let p = m.tableau().order();
            let n = match p { 1 | 2 => 64, 3 | 4 => 16, 5 => 8, _ => 3 };
            let (y1, y2, y4) = (fixed_end(m, &a, &y0, n), fixed_end(m, &a, &y0, 2 * n), fixed_end(m, &a, &y0, 4 * n));
            let (d1, d2) = (max_diff(&y1, &y2), max_diff(&y2, &y4));
            // Bound from the Taylor remainder: ‖A‖∞ ≤ 3, ‖y0‖ ≤ 1, T = 1.
            let h = 1.0 / n as f64;
            prop_assert!(d1 <= 100.0 * (3.0 * h).powi(p as i32) * 3f64.exp(), "{}: d1 = {:e}", m, d1);
            if d2 > 1e-11 {
                let observed = (d1 / d2).log2();
                prop_assert!(observed > f64::from(p) - 0.5, "{}: observed order {} (d1 {:e}, d2 {:e})", m, observed, d1, d2);
            }
        }
    }

    /// Dense output reproduces the step points exactly and is continuous across them.
    #[test]
    fn dense_output_matches_step_points_and_is_continuous(
        (a, y0) in (2usize..=3).prop_flat_map(system),
        log_tol in -8.0..-4.0f64,
        mi in 0usize..4,
    ) {
        let m = [Method::Dopri5, Method::Bosh3, Method::Dopri8, Method::AdaptiveHeun][mi];
        let tol = 10f64.powf(log_tol);
        let f = |_t: f64, y: &Vec<f64>| apply(&a, y);
        let opts = AdaptiveOptions { trajectory: true, ..AdaptiveOptions::with_tol(tol, tol) };
        let sol = solve_adaptive(&m.tableau(), f, 0.0, 2.0, y0.clone(), &opts).unwrap();
        let tr = sol.trajectory.unwrap();
        let mut t_eval = vec![];
        for k in 1..tr.t.len() - 1 {
            let delta = 1e-7 * (tr.t[k] - tr.t[k - 1]).min(tr.t[k + 1] - tr.t[k]);
            t_eval.extend([tr.t[k] - delta, tr.t[k], tr.t[k] + delta]);
        }
        let dense = solve_adaptive_at(&m.tableau(), f, 0.0, 2.0, y0, &t_eval, &opts).unwrap();
        prop_assert_eq!(dense.stats, sol.stats);
        for (i, k) in (1..tr.t.len() - 1).enumerate() {
            let yk = &tr.y[k];
            let delta = t_eval[3 * i + 2] - tr.t[k];
            prop_assert!(dense.output[3 * i + 1].iter().zip(yk).all(|(u, v)| u.to_bits() == v.to_bits()));
            for side in [3 * i, 3 * i + 2] {
                let d = max_diff(&dense.output[side], yk);
                // |y'| = |A·y| ≤ 3·|y|∞, so moving by δ changes y by at most 3·δ·|y|∞.
                let scale = 1.0 + yk.iter().fold(0.0f64, |a, v| a.max(v.abs()));
                prop_assert!(d <= (6.0 * delta + 1e-13) * scale, "{}: jump {:e} at t = {}", m, d, tr.t[k]);
            }
        }
    }
}
