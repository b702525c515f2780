//! `check`: rollouts of the shared short model from random and far-away starts, as JSON.

use serde_json::Value;

use crate::{run, trained};

#[test]
fn check_reports_convergence_and_a_falling_lyapunov_function() {
    let model = trained().join("model.json");
    let out = run(&[
        "check",
        "--model",
        model.to_str().unwrap(),
        "--starts",
        "24",
        "--far-starts",
        "2",
        "--seed",
        "5",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    let r = &v["random_starts"];
    assert_eq!(r["starts"], 24);
    // Stable by construction: even five Adam steps give a model that converges from every
    // start in [−1, 1]², V falling at every step by about e^{−2 dt} (K = I, RK4, dt = 0.05).
    assert_eq!(r["converged"], 24);
    assert_eq!(r["lyapunov_decreasing"], 24);
    assert!(r["max_final_distance"].as_f64().unwrap() < 1e-3);
    let ratio = r["worst_lyapunov_ratio"].as_f64().unwrap();
    assert!(
        ratio < 1.0 && (ratio - (-0.1f64).exp()).abs() < 1e-3,
        "{ratio}"
    );
    let far = v["far_away"].as_array().unwrap();
    let radii: Vec<f64> = far.iter().map(|f| f["radius"].as_f64().unwrap()).collect();
    assert_eq!(radii, [10.0, 1e3, 1e6]);
    for f in far {
        assert_eq!(f["starts"], 2);
        assert_eq!(f["non_finite"], 0);
        assert_eq!(f["not_converged"], 0, "{f}");
    }
    assert_eq!(v["passed"], true);
}

#[test]
fn a_failed_check_prints_the_report_and_exits_non_zero() {
    let model = trained().join("model.json");
    let out = run(&[
        "check",
        "--model",
        model.to_str().unwrap(),
        "--starts",
        "5",
        "--max-steps",
        "3",
        "--far-starts",
        "0",
    ]);
    assert!(!out.status.success() && out.status.code() != Some(101));
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["passed"], false);
    assert_eq!(v["random_starts"]["not_converged"], 5);
    assert!(String::from_utf8_lossy(&out.stderr).contains("check failed"));
    let bad = run(&["check", "--model", model.to_str().unwrap(), "--dt", "-1"]);
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(err.contains("--dt must be a finite number > 0"), "{err}");
}
