//! `check --goal`: the shared short model moved to a new goal in task units (mm for LASA)
//! converges there from random and far starts with V' falling; a goal of the wrong dimension
//! is one clear error.

use serde_json::Value;

use crate::{run, trained};

/// The model's target and normalisation from its file: (target, scale, offset).
fn target_and_normalization(model: &std::path::Path) -> (Vec<f64>, f64, Vec<f64>) {
    let v: Value = serde_json::from_slice(&std::fs::read(model).unwrap()).unwrap();
    let floats = |v: &Value| -> Vec<f64> {
        v.as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect()
    };
    let n = &v["normalization"];
    (
        floats(&v["target"]),
        n["scale"].as_f64().unwrap(),
        floats(&n["offset"]),
    )
}

#[test]
fn check_with_a_moved_goal_converges_to_it_with_a_falling_lyapunov_function() {
    let model = trained().join("model.json");
    let (target, scale, offset) = target_and_normalization(&model);
    // The trained target in mm, moved by (60, −45) mm (about 0.6 and 0.45 model units).
    let goal_mm: Vec<f64> = target
        .iter()
        .zip(&offset)
        .zip([60.0, -45.0])
        .map(|((t, o), shift)| o + scale * t + shift)
        .collect();
    let goal_arg = format!("{},{}", goal_mm[0], goal_mm[1]);
    let out = run(&[
        "check",
        "--model",
        model.to_str().unwrap(),
        "--goal",
        &goal_arg,
        "--starts",
        "40",
        "--far-starts",
        "2",
        "--seed",
        "7",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["moved_goal"], true);
    let goal: Vec<f64> = v["goal"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    for i in 0..2 {
        let expected = (goal_mm[i] - offset[i]) / scale;
        assert!((goal[i] - expected).abs() < 1e-12, "{goal:?}");
        assert!(
            (goal[i] - target[i]).abs() > 0.4,
            "the goal moved: {goal:?}"
        );
    }
    let r = &v["random_starts"];
    assert_eq!(r["starts"], 40);
    assert_eq!(r["converged"], 40);
    assert_eq!(r["lyapunov_decreasing"], 40);
    assert!(r["max_final_distance"].as_f64().unwrap() < 1e-3);
    assert!(r["worst_lyapunov_ratio"].as_f64().unwrap() < 1.0);
    // The starts lie in the box around the moved goal, not the trained target.
    let slowest: Vec<f64> = r["slowest_start"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert!(slowest.iter().zip(&goal).all(|(s, g)| (s - g).abs() <= 1.0));
    for f in v["far_away"].as_array().unwrap() {
        assert_eq!(f["not_converged"], 0, "{f}");
        assert_eq!(f["non_finite"], 0, "{f}");
    }
    assert_eq!(v["passed"], true);
}

#[test]
fn a_goal_of_the_wrong_dimension_is_one_clear_error() {
    let model = trained().join("model.json");
    for goal in ["1,2,3", "5"] {
        let out = run(&[
            "check",
            "--model",
            model.to_str().unwrap(),
            "--goal",
            goal,
            "--starts",
            "2",
        ]);
        assert!(!out.status.success() && out.status.code() != Some(101));
        let err = String::from_utf8_lossy(&out.stderr);
        let n = goal.split(',').count();
        assert!(
            err.contains(&format!("--goal has {n} values but the model needs 2")),
            "{err}"
        );
        assert!(out.stdout.is_empty(), "no report for a refused goal");
    }
    let out = run(&[
        "check",
        "--model",
        model.to_str().unwrap(),
        "--goal",
        "1,nan",
    ]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--goal must be finite"));
}

/// A pose model (state (p, r)) takes a goal position x, y, z in metres: the orientation goal
/// stays the trained one, the check converges at the new position and reports the log-domain
/// sublevel set around it; six values are refused.
#[test]
fn a_pose_model_moves_its_goal_position() {
    use diffeo_ds::pose;
    let dir = crate::scratch("goal-pose");
    let p_star = [0.5, 0.0, 0.3];
    let mut paths = Vec::new();
    for (k, r) in [[0.5, -0.2, 0.1], [-0.3, 0.4, 0.2], [0.1, 0.3, -0.5]]
        .iter()
        .enumerate()
    {
        let rows = (0..60).map(|j| {
            let m = 1.0 - crate::demos::min_jerk(j as f64 / 59.0);
            let q = pose::exp([r[0] * m, r[1] * m, r[2] * m]);
            let p: [f64; 3] = std::array::from_fn(|i| {
                p_star[i] + m * 0.15 * (1.0 + 0.3 * k as f64) * [1.0, -0.7, 0.4][i]
            });
            (j as f64 * 0.02, p, q)
        });
        paths.push(crate::demos::write_pose_csv(
            &dir.join(format!("pose{k}.csv")),
            rows,
        ));
    }
    let out = dir.join("out");
    let mut train = crate::odemorph();
    train
        .arg("train")
        .arg("--demos")
        .args(&paths)
        .args(crate::demos::QUICK)
        .args(["--iters", "20", "--out"]);
    let o = train.arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let model = out.join("model.json");
    let (target, scale, offset) = target_and_normalization(&model);
    let goal_m = [p_star[0] + 0.1, p_star[1] - 0.05, p_star[2] + 0.02];
    let goal_arg = format!("{},{},{}", goal_m[0], goal_m[1], goal_m[2]);
    let c = run(&[
        "check",
        "--model",
        model.to_str().unwrap(),
        "--goal",
        &goal_arg,
        "--starts",
        "30",
        "--far-starts",
        "0",
        "--half-width",
        "0.5",
    ]);
    let report: Value = serde_json::from_slice(&c.stdout).unwrap();
    assert!(c.status.success(), "{report}");
    assert_eq!(report["moved_goal"], true);
    assert_eq!(report["random_starts"]["converged"], 30);
    assert_eq!(report["random_starts"]["lyapunov_decreasing"], 30);
    let goal: Vec<f64> = report["goal"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    for i in 0..3 {
        assert!(
            (offset[i] + scale * goal[i] - goal_m[i]).abs() < 1e-12,
            "{goal:?}"
        );
        // The rotation part of the goal is the trained target's.
        assert_eq!(goal[3 + i].to_bits(), target[3 + i].to_bits());
    }
    let domain = &report["pose_log_domain"];
    assert!(domain["level"].as_f64().unwrap() > 0.0, "{domain}");
    assert_eq!(domain["starts_inside"], domain["starts_inside_converged"]);
    for (i, side) in domain["position_box"]
        .as_array()
        .unwrap()
        .iter()
        .enumerate()
    {
        let (lo, hi) = (side[0].as_f64().unwrap(), side[1].as_f64().unwrap());
        assert!(((lo + hi) / 2.0 - goal_m[i]).abs() < 1e-12, "{domain}");
        assert!((hi - lo - scale).abs() < 1e-12, "{domain}");
    }
    let six = run(&[
        "check",
        "--model",
        model.to_str().unwrap(),
        "--goal",
        "0.6,0,0.3,0,0,0",
    ]);
    let err = String::from_utf8_lossy(&six.stderr);
    assert!(!six.status.success(), "{err}");
    assert!(
        err.contains(
            "--goal has 6 values but the model needs 3: a pose model's goal is a position"
        ),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(dir);
}
