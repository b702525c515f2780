//! Bad input: one clear line on stderr, a non-zero exit code, no panic.

use crate::{run, scratch, trained};

/// Asserts failure with a one-line message containing every `needle`.
fn fails_with(args: &[&str], needles: &[&str]) {
    let out = run(args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{args:?} succeeded");
    assert_ne!(out.status.code(), Some(101), "{args:?} panicked: {err}");
    assert!(
        !err.contains("panicked") && !err.contains("backtrace"),
        "{err}"
    );
    assert_eq!(err.trim_end().lines().count(), 1, "not one line: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: expected {n:?} in {err:?}");
    }
}

#[test]
fn unknown_shape_lists_the_valid_names() {
    fails_with(
        &["train", "--shape", "Circle", "--iters", "1"],
        &["\"Circle\" is not a LASA shape", "Sshape", "Multi_Models_4"],
    );
}

#[test]
fn bad_config_key_names_the_valid_keys() {
    let dir = scratch("bad-key");
    let cfg = dir.join("c.toml");
    std::fs::write(&cfg, "iterations = 3\nlerning_rate = 0.1\n").unwrap();
    fails_with(
        &[
            "train",
            "--shape",
            "Sshape",
            "--config",
            cfg.to_str().unwrap(),
        ],
        &["line 2", "unknown setting `lerning_rate`", "learning_rate"],
    );
}

#[test]
fn bad_config_values_say_what_is_valid() {
    let dir = scratch("bad-value");
    let cfg = dir.join("c.toml");
    std::fs::write(&cfg, "activation = \"relu\"\n").unwrap();
    let c = cfg.to_str().unwrap();
    fails_with(
        &["train", "--shape", "Sshape", "--config", c],
        &["unknown activation `relu`", "tanh"],
    );
    std::fs::write(&cfg, "steps = \"ten\"\n").unwrap();
    fails_with(&["train", "--shape", "Sshape", "--config", c], &["steps"]);
    fails_with(
        &["train", "--shape", "Sshape", "--method", "rk5"],
        &["method", "dopri5"],
    );
    fails_with(
        &["train", "--shape", "Sshape", "--points-per-demo", "5000"],
        &["points_per_demo must be in 2..=1000"],
    );
}

#[test]
fn unwritable_output_directory() {
    let dir = scratch("unwritable");
    let file = dir.join("a-file");
    std::fs::write(&file, "x").unwrap();
    let out = file.join("sub");
    fails_with(
        &[
            "train",
            "--shape",
            "Sshape",
            "--iters",
            "1",
            "--out",
            out.to_str().unwrap(),
        ],
        &["cannot create output directory"],
    );
}

#[test]
fn model_from_another_version() {
    let dir = scratch("version");
    let text = std::fs::read_to_string(trained().join("model.json")).unwrap();
    let bumped = text.replacen("\"version\": 2", "\"version\": 99", 1);
    assert_ne!(text, bumped);
    let path = dir.join("model.json");
    std::fs::write(&path, bumped).unwrap();
    fails_with(
        &["eval", "--model", path.to_str().unwrap()],
        &["version", "99", "not supported", "reads version 2"],
    );
    std::fs::write(&path, "{ truncated").unwrap();
    fails_with(
        &["eval", "--model", path.to_str().unwrap()],
        &["not a model file"],
    );
    fails_with(
        &["eval", "--model", "/nonexistent/model.json"],
        &["/nonexistent/model.json", "(os error 2)"],
    );
    // The OS error is the error's source, printed once in the chain, not also in its message.
    let out = run(&["eval", "--model", "/nonexistent/model.json"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.matches("os error 2").count(), 1, "{err}");
    // A changed digit is a checksum mismatch naming the file. The first non-zero digit of the
    // first parameter is changed: a trailing digit may lie beyond f64 precision and leave the
    // value (and so the model) as it was.
    let text = std::fs::read_to_string(trained().join("model.json")).unwrap();
    let at = text.find("\"params\": [").unwrap();
    let lead = at + text[at..].find(|c: char| ('1'..='9').contains(&c)).unwrap();
    let digit = if text.as_bytes()[lead] == b'3' {
        "4"
    } else {
        "3"
    };
    std::fs::write(
        &path,
        format!("{}{digit}{}", &text[..lead], &text[lead + 1..]),
    )
    .unwrap();
    fails_with(
        &["eval", "--model", path.to_str().unwrap()],
        &["model.json", "checksum mismatch"],
    );
}

/// A version-1 file (no checksum) is refused with the way forward; `upgrade-model` re-saves
/// it with a checksum, after which it loads as the same model.
#[test]
fn version_one_models_are_upgraded_explicitly() {
    let dir = scratch("upgrade");
    let text = std::fs::read_to_string(trained().join("model.json")).unwrap();
    let at = text.find(",\n  \"checksum\"").unwrap();
    let end = at + 2 + text[at + 2..].find('\n').unwrap();
    let v1 =
        format!("{}{}", &text[..at], &text[end..]).replacen("\"version\": 2", "\"version\": 1", 1);
    let path = dir.join("old.json");
    std::fs::write(&path, v1).unwrap();
    let p = path.to_str().unwrap();
    fails_with(
        &["eval", "--model", p],
        &["version 1 has no checksum", "upgrade-model"],
    );
    let out = run(&["upgrade-model", "--model", p]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(std::fs::read_to_string(&path).unwrap(), text);
}

/// Negative numbers reach the settings' validation, which says what is allowed.
#[test]
fn negative_numbers_reach_validation() {
    fails_with(
        &["train", "--shape", "Sshape", "--lr", "-1"],
        &["learning_rate (--lr) must be a finite number > 0", "got -1"],
    );
    fails_with(
        &["train", "--shape", "Sshape", "--grad-clip", "-0.5"],
        &["grad_clip must be ≥ 0"],
    );
    fails_with(
        &["reach", "--max-speed", "-1"],
        &["--max-speed must be a finite number > 0"],
    );
}

/// Another shape than the recorded one is scored only when asked for, and said to be other
/// data; the model's own is what `eval --model` scores.
#[test]
fn eval_on_another_shape_is_explicit_and_says_so() {
    let model = trained().join("model.json");
    let m = model.to_str().unwrap();
    let out = run(&["eval", "--json", "--model", m, "--shape", "GShape"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("not the model's training data (it was trained on Sshape)"),
        "{err}"
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        (v["data"].as_str(), v["training_data"].as_bool()),
        (Some("GShape"), Some(false))
    );
    let own = run(&["eval", "--json", "--model", m]);
    let v: serde_json::Value = serde_json::from_slice(&own.stdout).unwrap();
    assert_eq!(
        (v["data"].as_str(), v["training_data"].as_bool()),
        (Some("Sshape"), Some(true))
    );
}

#[test]
fn field_with_a_wrong_dimension_or_mode() {
    let model = trained().join("model.json");
    let m = model.to_str().unwrap();
    fails_with(
        &["field", "--model", m, "--x", "0.1,0.2,0.3"],
        &["expected length 2, got 3"],
    );
    fails_with(
        &["field", "--model", m, "--x", "0.1,0.2", "--mode", "magic"],
        &["unknown Jacobian mode `magic`", "tangent"],
    );
}
