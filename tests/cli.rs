//! End-to-end tests of the `odemorph` binary.

use std::process::{Command, Output};

fn odemorph(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_odemorph"))
        .args(args)
        .output()
        .expect("binary runs")
}

fn json(out: &Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("stdout is JSON")
}

fn stderr_line(out: &Output) -> String {
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert_eq!(
        err.trim_end().lines().count(),
        1,
        "one line expected: {err}"
    );
    assert!(
        !err.contains("panicked") && !err.contains("backtrace"),
        "{err}"
    );
    err
}

#[test]
fn dopri5_on_arenstorf_prints_the_report() {
    let v = json(&odemorph(&[
        "ode",
        "--method",
        "dopri5",
        "--problem",
        "arenstorf",
        "--rtol",
        "1e-7",
        "--atol",
        "1e-7",
    ]));
    assert_eq!(v["method"], "dopri5");
    assert_eq!(v["problem"], "arenstorf");
    let t_end = v["t_end"].as_f64().unwrap();
    assert!((t_end - ode_solvers::problems::ARENSTORF_PERIOD).abs() < 1e-12);
    let y: Vec<f64> = v["y_end"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    // One period of a periodic orbit: back to the start (0.994, 0, 0, −2.0016).
    let y0 = ode_solvers::problems::arenstorf().y0;
    assert_eq!(y.len(), 4);
    assert!(
        y.iter().zip(&y0).all(|(a, b)| (a - b).abs() < 1e-3),
        "{y:?}"
    );
    let n = |k: &str| v[k].as_u64().unwrap();
    assert_eq!(n("steps"), n("accepted") + n("rejected"));
    // FSAL: 6 evaluations per step plus the initial one and Hairer's initial-step probe.
    assert_eq!(n("nfev"), 6 * n("steps") + 2);
    assert!(n("accepted") > 100);
}

#[test]
fn fixed_step_run_is_exact_enough() {
    let v = json(&odemorph(&[
        "ode",
        "--method",
        "rk4",
        "--problem",
        "exponential",
        "--steps",
        "100",
    ]));
    let y = v["y_end"][0].as_f64().unwrap();
    assert!((y - (-2.0f64).exp()).abs() < 1e-9, "{y}");
    assert_eq!(v["nfev"].as_u64().unwrap(), 400);
    assert_eq!(v["rejected"].as_u64().unwrap(), 0);
    let v = json(&odemorph(&[
        "ode",
        "--method",
        "dopri8",
        "--problem",
        "kepler",
        "--rtol",
        "1e-10",
        "--atol",
        "1e-10",
        "--t-end",
        "3",
    ]));
    assert!((v["t_end"].as_f64().unwrap() - 3.0).abs() < 1e-15);
    let y: Vec<f64> = v["y_end"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    let exact = ode_solvers::problems::kepler_exact(3.0);
    assert!(
        y.iter().zip(&exact).all(|(a, b)| (a - b).abs() < 1e-8),
        "{y:?}"
    );
}

#[test]
fn unknown_method_lists_the_valid_ones() {
    let out = odemorph(&["ode", "--method", "rk45", "--problem", "arenstorf"]);
    assert_ne!(out.status.code(), Some(0));
    let err = stderr_line(&out);
    assert!(err.contains("rk45"), "{err}");
    for name in [
        "euler",
        "midpoint",
        "heun2",
        "heun3",
        "rk4",
        "rk4-classic",
        "adaptive-heun",
        "fehlberg2",
        "bosh3",
        "dopri5",
        "dopri8",
    ] {
        assert!(err.contains(name), "{name} missing from: {err}");
    }
}

#[test]
fn bad_arguments_give_one_line_errors() {
    let err = stderr_line(&odemorph(&[
        "ode",
        "--method",
        "dopri5",
        "--problem",
        "pendulum",
    ]));
    for name in diffeo_ds::ode_solvers::problems::Problem::NAMES {
        assert!(err.contains(name), "{err}");
    }
    let err = stderr_line(&odemorph(&[
        "ode",
        "--method",
        "rk4",
        "--problem",
        "lorenz",
    ]));
    assert!(err.contains("--steps"), "{err}");
    let err = stderr_line(&odemorph(&[
        "ode",
        "--method",
        "dopri5",
        "--problem",
        "lorenz",
        "--rtol",
        "-1",
    ]));
    assert!(err.contains("tolerance"), "{err}");
    let err = stderr_line(&odemorph(&[
        "ode",
        "--method",
        "dopri5",
        "--problem",
        "lorenz",
        "--steps",
        "0",
    ]));
    assert!(err.contains("step count"), "{err}");
}

/// `rk4` is Kutta's 3/8 rule (torchdiffeq's naming): `--help` says so, `rk4-38` is the same
/// method, and `rk4-classic` is a different one.
#[test]
fn rk4_is_the_three_eighths_rule_with_an_alias() {
    let help = String::from_utf8_lossy(&odemorph(&["ode", "--help"]).stdout).to_string();
    assert!(
        help.contains("3/8 rule") && help.contains("rk4-38"),
        "{help}"
    );
    let train_help = String::from_utf8_lossy(&odemorph(&["train", "--help"]).stdout).to_string();
    assert!(
        train_help.contains("3/8 rule") && train_help.contains("rk4-38"),
        "{train_help}"
    );
    let y = |method: &str| {
        json(&odemorph(&[
            "ode",
            "--method",
            method,
            "--problem",
            "vanderpol",
            "--steps",
            "200",
        ]))["y_end"]
            .clone()
    };
    let (r, alias, classic) = (y("rk4"), y("rk4-38"), y("rk4-classic"));
    assert_eq!(r, alias);
    assert_ne!(r, classic);
    let err = stderr_line(&odemorph(&[
        "ode",
        "--method",
        "rk4-39",
        "--problem",
        "lorenz",
    ]));
    assert!(err.contains("rk4 (or rk4-38)"), "{err}");
}

#[test]
fn a_closed_pipe_ends_the_command_quietly() {
    // The reader is gone before the command writes (as `odemorph … | head` leaves it): the
    // first write fails with a broken pipe, deterministically.
    let (reader, writer) = std::io::pipe().expect("a pipe");
    drop(reader);
    let out = Command::new(env!("CARGO_BIN_EXE_odemorph"))
        .args(["fk", "--q", "0,-0.785,0,-2.356,0,1.571,0.785"])
        .stdout(writer)
        .output()
        .expect("binary runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "status {:?}, stderr: {err}",
        out.status
    );
    assert!(err.is_empty(), "{err}");
}

#[test]
fn fields_grid_without_models_names_the_file_it_looked_for() {
    let dir = std::env::temp_dir().join(format!("odemorph-fields-grid-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = dir.join("grid.png");
    let err = stderr_line(&odemorph(&[
        "fields-grid",
        "--models",
        dir.to_str().unwrap(),
        "--shapes",
        "Sine",
        "--out",
        out.to_str().unwrap(),
    ]));
    assert!(err.contains("no model of Sine"), "{err}");
    assert!(err.contains("reproduction-ode-Sine-seed0.json"), "{err}");
    assert!(!out.exists());
}
