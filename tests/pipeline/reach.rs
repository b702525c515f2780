//! `reach`: a short run on the bundled demonstration writes a consistent summary and plot.

use serde_json::Value;

use crate::{odemorph, scratch};

#[test]
fn reach_runs_all_three_scenarios_within_limits() {
    let dir = scratch("reach");
    let out = odemorph()
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args([
            "reach",
            "--trials",
            "1",
            "--iters",
            "20",
            "--points-per-demo",
            "40",
            "--out",
        ])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let trials = s["trials"].as_array().unwrap();
    let scenarios: Vec<&str> = trials
        .iter()
        .map(|t| t["scenario"].as_str().unwrap())
        .collect();
    assert_eq!(scenarios, ["reproduce", "new-start", "perturbed"]);
    for t in trials {
        assert_eq!(t["limits_violated"], false);
        assert!(t["max_joint_speed_ratio"].as_f64().unwrap() <= 1.0 + 1e-9);
        // The 1 kHz rate limiter keeps q̈ and q⃛ at most 90 % of the Panda's limits; the start
        // from rest saturates the jerk bound, so it is reached, not just respected.
        let acc = t["max_joint_acceleration_ratio"].as_f64().unwrap();
        let jerk = t["max_joint_jerk_ratio"].as_f64().unwrap();
        assert!(acc > 0.5 && acc <= 0.9 + 1e-9, "{acc}");
        assert!(jerk > 0.85 && jerk <= 0.9 + 1e-6, "{jerk}");
        assert!(t["min_joint_limit_margin_rad"].as_f64().unwrap() > 0.0);
    }
    let worst = trials
        .iter()
        .map(|t| t["final_error_m"].as_f64().unwrap())
        .fold(0.0, f64::max);
    assert!((s["max_final_error_m"].as_f64().unwrap() - worst).abs() < 1e-15);
    // The DS is globally stable: even a briefly trained model ends near the target.
    assert!(worst < 5e-3, "final error {worst} m");
    assert!(dir.join("paths.png").exists() && dir.join("model.json").exists());
}

#[test]
fn reach_rejects_a_bad_demonstration() {
    let dir = scratch("reach-bad");
    let csv = dir.join("demo.csv");
    std::fs::write(&csv, "time,x,y\n0,1,2\n").unwrap();
    let out = odemorph()
        .args(["reach", "--demo", csv.to_str().unwrap(), "--out"])
        .arg(dir.join("out"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && out.status.code() != Some(101),
        "{err}"
    );
    assert!(
        err.contains("demo.csv, line 1: bad header: `time,x,y`: the first column must be `t`"),
        "{err}"
    );
}
