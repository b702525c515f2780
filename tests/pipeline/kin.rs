//! `fk` and `ik` print JSON; bad joint vectors fail with one line.

use approx::assert_relative_eq;
use serde_json::Value;

use crate::run;

/// Franka's ready pose q = (0, −π/4, 0, −3π/4, 0, π/2, π/4).
const READY: &str =
    "0,-0.7853981633974483,0,-2.356194490192345,0,1.5707963267948966,0.7853981633974483";

#[test]
fn fk_at_the_ready_pose_matches_moveit() {
    let out = run(&["fk", "--q", READY]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    let t: Vec<f64> = v["T"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(t.len(), 16);
    // MoveIt's Panda model, panda_link8 at the `ready` state: (0.306891, 0, 0.590282) m.
    assert_relative_eq!(t[3], 0.306891, epsilon = 1e-6);
    assert_relative_eq!(t[7], 0.0, epsilon = 1e-9);
    assert_relative_eq!(t[11], 0.590282, epsilon = 1e-6);
    let j = v["J"].as_array().unwrap();
    assert_eq!(j.len(), 6);
    assert!(j.iter().all(|r| r.as_array().unwrap().len() == 7));
    assert_eq!(v["within_limits"], true);
    assert_eq!(v["violating_joints"], serde_json::json!([]));
}

/// q = 0 is outside joint 4's range but FK still evaluates it: the flange at (0.088, 0, 0.926).
#[test]
fn fk_at_zero_reports_the_violated_joint() {
    let out = run(&["fk", "--q", "0,0,0,0,0,0,0"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    for (i, want) in [(3, 0.088), (7, 0.0), (11, 0.926)] {
        assert_relative_eq!(v["T"][i].as_f64().unwrap(), want, epsilon = 1e-12);
    }
    assert_eq!(v["within_limits"], false);
    assert_eq!(v["violating_joints"], serde_json::json!([4]));
}

/// q6 = 4.0 rad is beyond the Panda's 3.7525 but within the FR3's 4.6216; both arms share the
/// DH table, so the pose is the same and only the limit check differs.
#[test]
fn the_robot_flag_selects_the_fr3_limits_with_the_same_kinematics() {
    let q = "0,-0.7,0,-2.3,0,4.0,0.8";
    let fk = |robot: &str| -> Value {
        let out = run(&["fk", "--q", q, "--robot", robot]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_slice(&out.stdout).unwrap()
    };
    let (panda, fr3) = (fk("panda"), fk("fr3"));
    assert_eq!(panda["within_limits"], false);
    assert_eq!(panda["violating_joints"], serde_json::json!([6]));
    assert_eq!(fr3["within_limits"], true);
    assert_eq!(fr3["violating_joints"], serde_json::json!([]));
    assert_eq!(panda["T"], fr3["T"]);
    let bad = run(&["fk", "--q", q, "--robot", "ur5"]);
    assert!(!bad.status.success());
}

#[test]
fn ik_of_fk_reaches_the_pose() {
    let fk: Value =
        serde_json::from_slice(&run(&["fk", "--q", "0.3,-0.5,0.2,-2.0,0.1,1.8,0.5"]).stdout)
            .unwrap();
    let pose: Vec<String> = fk["T"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.to_string())
        .collect();
    let out = run(&["ik", "--pose", &pose.join(",")]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["q"].as_array().unwrap().len(), 7);
    assert!(v["position_error"].as_f64().unwrap() < 1e-6);
    assert!(v["orientation_error"].as_f64().unwrap() < 1e-6);
    // The joint vector it returns maps back to the same pose.
    let q: Vec<String> = v["q"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.to_string())
        .collect();
    let back: Value = serde_json::from_slice(&run(&["fk", "--q", &q.join(",")]).stdout).unwrap();
    for i in [3, 7, 11] {
        assert_relative_eq!(
            back["T"][i].as_f64().unwrap(),
            fk["T"][i].as_f64().unwrap(),
            epsilon = 1e-6
        );
    }
}

#[test]
fn bad_joint_vectors_fail_cleanly() {
    for (args, needle) in [
        (vec!["fk", "--q", "0,0,0"], "needs 7 numbers"),
        (vec!["fk", "--q", "0,0,nan,0,0,0,0"], "non-finite"),
        (
            vec![
                "ik",
                "--position",
                "0.3,0,0.5",
                "--initial",
                "0,0,0,0,0,0,0",
            ],
            "outside its limits",
        ),
        (vec!["ik", "--position", "2,0,0"], "unreachable"),
    ] {
        let out = run(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            !out.status.success() && out.status.code() != Some(101),
            "{args:?}: {err}"
        );
        assert!(
            err.contains(needle),
            "{args:?}: expected {needle:?} in {err:?}"
        );
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    }
}
