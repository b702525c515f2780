//! `train --demos`: recorded demonstrations in 2 to 7 dimensions, joint space and poses; bad
//! files refused with the file and line and no model written; a model scored on exactly the
//! data it records.

use std::path::{Path, PathBuf};

use diffeo_ds::pose::{self, PoseFrame};
use diffeo_ds::{DataSource, Frame, PathOutcome, RolloutConfig, SavedModel, TimeStepper};
use franka_kin::{JointLimits, JointVector};
use serde_json::Value;

use crate::{odemorph, run, scratch};

/// Small, quick training: a narrow field, few steps, one attempt.
pub(crate) const QUICK: [&str; 18] = [
    "--attempts",
    "1",
    "--width",
    "16",
    "--layers",
    "2",
    "--steps",
    "4",
    "--points-per-demo",
    "10",
    "--trajectory-points",
    "5",
    "--eval-every",
    "10",
    "--threads",
    "1",
    "--seed",
    "1",
];

/// Writes a pose CSV (`t,x,y,z,qw,qx,qy,qz`) of rows (t, p, q) and returns its path.
pub(crate) fn write_pose_csv(
    path: &Path,
    rows: impl IntoIterator<Item = (f64, [f64; 3], [f64; 4])>,
) -> PathBuf {
    let mut text = String::from("t,x,y,z,qw,qx,qy,qz\n");
    for (t, p, q) in rows {
        text.push_str(&format!(
            "{t:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?}\n",
            p[0], p[1], p[2], q[0], q[1], q[2], q[3]
        ));
    }
    std::fs::write(path, text).unwrap();
    path.to_path_buf()
}

/// The minimum-jerk profile m(s) = 10 s³ − 15 s⁴ + 6 s⁵ on [0, 1].
pub(crate) fn min_jerk(s: f64) -> f64 {
    s * s * s * (10.0 + s * (-15.0 + 6.0 * s))
}

/// Demonstration k of `n` in ℝᵈ: `samples` points at 50 Hz from a start around `goal` (offsets
/// of `size`) to `goal` along a bowed minimum-jerk path.
fn demo_path(k: usize, d: usize, goal: &[f64], size: f64, samples: usize) -> Vec<Vec<f64>> {
    let start: Vec<f64> = (0..d)
        .map(|i| {
            goal[i]
                + size
                    * (0.6 + 0.4 * (((k * 7 + i * 3) % 5) as f64 / 4.0))
                    * if (i + k).is_multiple_of(2) { 1.0 } else { -1.0 }
        })
        .collect();
    (0..samples)
        .map(|j| {
            let m = min_jerk(j as f64 / (samples - 1) as f64);
            let bow = (std::f64::consts::PI * m).sin() * 0.2 * size;
            (0..d)
                .map(|i| {
                    goal[i] + (start[i] - goal[i]) * (1.0 - m) + if i == 0 { bow } else { 0.0 }
                })
                .collect()
        })
        .collect()
}

/// A CSV `t,NAMES…` of `rows` at 50 Hz, numbers in their shortest round-trip form.
fn csv_text(names: &[&str], rows: &[Vec<f64>]) -> String {
    let mut s = format!("t,{}\n", names.join(","));
    for (j, r) in rows.iter().enumerate() {
        let fields: Vec<String> = r.iter().map(|v| format!("{v:?}")).collect();
        s.push_str(&format!("{:?},{}\n", j as f64 * 0.02, fields.join(",")));
    }
    s
}

/// Writes three demonstrations of dimension `d` into `dir` and returns their paths.
fn write_demos(dir: &Path, names: &[&str], goal: &[f64], size: f64) -> Vec<PathBuf> {
    (0..3)
        .map(|k| {
            let p = dir.join(format!("demo{k}.csv"));
            let rows = demo_path(k, names.len(), goal, size, 60);
            std::fs::write(&p, csv_text(names, &rows)).unwrap();
            p
        })
        .collect()
}

/// Runs `train` on `paths` with `extra` flags into `out`; panics with stderr on failure.
fn train(paths: &[&Path], out: &Path, extra: &[&str]) {
    let mut cmd = odemorph();
    cmd.arg("train")
        .arg("--demos")
        .args(paths)
        .args(QUICK)
        .args(extra)
        .arg("--out")
        .arg(out);
    let o = cmd.output().unwrap();
    assert!(
        o.status.success(),
        "train failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

fn json(bytes: &[u8]) -> Value {
    serde_json::from_slice(bytes)
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(bytes)))
}

fn sha_of(paths: &[PathBuf]) -> String {
    let bytes: Vec<Vec<u8>> = paths.iter().map(|p| std::fs::read(p).unwrap()).collect();
    lasa_data::sha256_of_files(bytes.iter().map(Vec::as_slice))
}

/// Every dimension from 2 to 7 trains from CSV files, records its data, evaluates on exactly
/// them, and passes `check` (every random start converges with V falling).
#[test]
fn every_dimension_from_two_to_seven_trains_evaluates_and_checks() {
    let names = ["a", "b", "c", "d", "e", "f", "g"];
    for d in 2..=7 {
        let dir = scratch(&format!("dim{d}"));
        let cols: Vec<&str> = match d {
            3 => vec!["x", "y", "z"],
            7 => vec!["q1", "q2", "q3", "q4", "q5", "q6", "q7"],
            _ => names[..d].to_vec(),
        };
        let goal: Vec<f64> = (0..d).map(|i| 0.1 * i as f64).collect();
        let paths = write_demos(&dir, &cols, &goal, 1.0);
        let out = dir.join("out");
        train(&[dir.as_path()], &out, &["--iters", "10"]);
        let model = SavedModel::load(&out.join("model.json")).unwrap();
        let record = model.data.as_ref().unwrap();
        assert_eq!(record.dim, d);
        let want = match d {
            3 => Frame::Cartesian,
            7 => Frame::Joint,
            _ => Frame::Task,
        };
        assert_eq!(record.frame, want, "{d}-D");
        assert_eq!(record.sha256, sha_of(&paths));
        let DataSource::Files { names: recorded } = &record.source else {
            panic!("{:?}", record.source)
        };
        assert_eq!(recorded.len(), 3);
        // The target is the common end point, in data units.
        let n = model.normalization.as_ref().unwrap();
        for (o, g) in n.offset.iter().zip(&goal) {
            assert!((o - g).abs() < 1e-12, "{d}-D: {:?} vs {goal:?}", n.offset);
        }
        assert_eq!(out.join("field.png").exists(), d == 2, "{d}-D figure");
        assert_eq!(out.join("paths.png").exists(), d > 2, "{d}-D figure");
        let m = json(&std::fs::read(out.join("metrics.json")).unwrap());
        assert_eq!(
            (m["dim"].as_u64(), m["training_data"].as_bool()),
            (Some(d as u64), Some(true))
        );
        assert_eq!(m["normalized"]["per_demo"].as_array().unwrap().len(), 3);
        assert_eq!(m["task"]["mean"]["sea"].is_null(), d != 2, "{m}");
        let header = std::fs::read_to_string(out.join("rollouts.csv")).unwrap();
        let first = header.lines().next().unwrap();
        assert_eq!(first.split(',').count(), 2 + 2 * d, "{first}");
        let e = run(&[
            "eval",
            "--json",
            "--model",
            out.join("model.json").to_str().unwrap(),
        ]);
        assert!(e.status.success(), "{}", String::from_utf8_lossy(&e.stderr));
        let ev = json(&e.stdout);
        assert_eq!(
            ev["normalized"], m["normalized"],
            "{d}-D: eval scores the training data"
        );
        assert_eq!(ev["training_data"], true);
        let c = run(&[
            "check",
            "--model",
            out.join("model.json").to_str().unwrap(),
            "--starts",
            "40",
            "--far-starts",
            "0",
            "--dt",
            "0.1",
            "--max-steps",
            "1500",
        ]);
        let report = json(&c.stdout);
        assert!(c.status.success(), "{d}-D check: {report}");
        assert_eq!(report["random_starts"]["converged"], 40);
        let _ = std::fs::remove_dir_all(dir);
    }
}

/// Synthetic 7-D joint-space demonstrations inside the Panda's limits: the trained model
/// brings every demonstration's start to the common goal, V falling at every step.
#[test]
fn joint_space_demonstrations_within_the_panda_limits_converge() {
    let dir = scratch("joint");
    let lim = JointLimits::PANDA;
    let goal: Vec<f64> = (0..7)
        .map(|i| 0.5 * (lim.q_min[i] + lim.q_max[i]))
        .collect();
    let cols = ["q1", "q2", "q3", "q4", "q5", "q6", "q7"];
    let paths = write_demos(&dir, &cols, &goal, 0.5);
    for p in &paths {
        let f = lasa_data::parse_csv(&std::fs::read(p).unwrap(), p).unwrap();
        for k in 0..f.t.len() {
            let q = JointVector::from_column_slice(f.row(k));
            assert!(
                lim.contains(&q),
                "{}: sample {k} outside the limits",
                p.display()
            );
        }
    }
    let out = dir.join("out");
    let refs: Vec<&Path> = paths.iter().map(PathBuf::as_path).collect();
    train(&refs, &out, &["--iters", "40"]);
    let model = SavedModel::load(&out.join("model.json")).unwrap();
    assert_eq!(model.data.as_ref().unwrap().frame, Frame::Joint);
    let n = model.normalization.clone().unwrap();
    let starts: Vec<f64> = paths
        .iter()
        .flat_map(|p| {
            let f = lasa_data::parse_csv(&std::fs::read(p).unwrap(), p).unwrap();
            f.row(0)
                .iter()
                .zip(&n.offset)
                .map(|(q, o)| (q - o) / n.scale)
                .collect::<Vec<_>>()
        })
        .collect();
    // 1e-3 rad at the joints, in model units.
    let config = RolloutConfig {
        stepper: TimeStepper::Rk4,
        dt: 0.05,
        steps: 4000,
        stop_radius: Some(1e-3 / n.scale),
        mode: diffeo_ds::JacobianMode::Tangent,
    };
    for c in diffeo_ds::check_paths(&model.ds, &starts, &config, 8).unwrap() {
        assert_eq!(c.outcome, PathOutcome::Converged, "{c:?}");
        assert!(c.lyapunov_decreasing, "{c:?}");
    }
    let _ = std::fs::remove_dir_all(dir);
}

/// The same numbers as `.npy` arrays and as CSV files train the same model (bit for bit);
/// only the data record differs, and `--frame` names what unnamed columns mean.
#[test]
fn npy_arrays_train_the_model_their_csv_twins_train() {
    let dir = scratch("npy");
    let (csv_dir, npy_dir) = (dir.join("csv"), dir.join("npy"));
    std::fs::create_dir_all(&csv_dir).unwrap();
    std::fs::create_dir_all(&npy_dir).unwrap();
    let goal = [0.5, -0.2, 0.3];
    let csvs = write_demos(&csv_dir, &["x", "y", "z"], &goal, 0.2);
    for (k, p) in csvs.iter().enumerate() {
        let f = lasa_data::parse_csv(&std::fs::read(p).unwrap(), p).unwrap();
        let rows: Vec<f64> = (0..f.t.len())
            .flat_map(|j| std::iter::once(f.t[j]).chain(f.row(j).iter().copied()))
            .collect();
        std::fs::write(
            npy_dir.join(format!("demo{k}.npy")),
            lasa_data::npy_bytes(&rows, 4),
        )
        .unwrap();
    }
    train(&[csv_dir.as_path()], &dir.join("a"), &["--iters", "5"]);
    train(
        &[npy_dir.as_path()],
        &dir.join("b"),
        &["--iters", "5", "--frame", "cartesian"],
    );
    let a = SavedModel::load(&dir.join("a/model.json")).unwrap();
    let b = SavedModel::load(&dir.join("b/model.json")).unwrap();
    let bits = |m: &SavedModel| {
        m.ds.flow()
            .field()
            .params()
            .iter()
            .map(|v| v.to_bits())
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(&a), bits(&b));
    assert_eq!(a.normalization, b.normalization);
    let (ra, rb) = (a.data.unwrap(), b.data.unwrap());
    assert_eq!(
        (ra.frame, rb.frame.clone()),
        (Frame::Cartesian, Frame::Cartesian)
    );
    assert_ne!(ra.sha256, rb.sha256);
    // Without --frame the unnamed columns are task coordinates.
    train(&[npy_dir.as_path()], &dir.join("c"), &["--iters", "1"]);
    let c = SavedModel::load(&dir.join("c/model.json")).unwrap();
    assert_eq!(c.data.unwrap().frame, Frame::Task);
    let _ = std::fs::remove_dir_all(dir);
}

/// Asserts that `train --demos paths` fails with one line containing every needle, without
/// panicking, and writes nothing (not even the output folder).
fn refused(paths: &[&Path], extra: &[&str], needles: &[&str]) {
    let out = std::env::temp_dir().join(format!("odemorph-refused-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let o = odemorph()
        .arg("train")
        .arg("--demos")
        .args(paths)
        .args(QUICK)
        .args(extra)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && o.status.code() != Some(101),
        "{paths:?}: {err}"
    );
    assert_eq!(err.trim_end().lines().count(), 1, "not one line: {err}");
    for n in needles {
        assert!(err.contains(n), "expected {n:?} in {err}");
    }
    assert!(
        !out.join("model.json").exists() && !out.exists(),
        "{paths:?} left output"
    );
}

/// Every kind of bad file through the CLI: one line naming the file (and line), no output.
#[test]
fn bad_files_are_refused_with_the_file_and_line_and_leave_no_model() {
    let dir = scratch("bad-files");
    let good = "t,x,y\n0,1,1\n0.1,0.5,0.5\n0.2,0,0\n";
    let write = |name: &str, text: &str| {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    let cases = [
        (
            "time.csv",
            "t,x,y\n0,1,1\n0.1,0.5,0.5\n0.1,0,0\n",
            "time.csv, line 4: time 0.1 s does not come after 0.1 s",
        ),
        (
            "nan.csv",
            "t,x,y\n0,1,1\n0.1,nan,0.5\n0.2,0,0\n",
            "nan.csv, line 3: column 2 (`x`) is NaN",
        ),
        (
            "inf.csv",
            "t,x,y\n0,1,1\n0.1,0.5,-inf\n0.2,0,0\n",
            "inf.csv, line 3: column 3 (`y`) is -inf",
        ),
        (
            "width.csv",
            "t,x,y\n0,1,1\n0.1,0.5,0.5,9\n0.2,0,0\n",
            "width.csv, line 3: 4 values, but the header has 3 columns",
        ),
        (
            "few.csv",
            "t,x,y\n0,1,1\n0.1,0,0\n",
            "few.csv: 2 samples; a demonstration needs at least 3",
        ),
        (
            "header.csv",
            "x,y\n1,1\n0.5,0.5\n0,0\n",
            "header.csv, line 1: bad header: `x,y`: the first column must be `t`",
        ),
        (
            "noheader.csv",
            "0,1,1\n0.1,0.5,0.5\n0.2,0,0\n",
            "noheader.csv, line 1: bad header",
        ),
    ];
    for (name, text, needle) in cases {
        let p = write(name, text);
        refused(&[p.as_path()], &[], &[needle]);
    }
    let a = write("a.csv", good);
    let b = write("b.csv", "t,x,y,z\n0,1,1,1\n0.1,0.5,0.5,0.5\n0.2,0,0,0\n");
    refused(
        &[a.as_path(), b.as_path()],
        &[],
        &["b.csv has 3 coordinates but", "a.csv has 2"],
    );
    let empty = dir.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    refused(
        &[empty.as_path()],
        &[],
        &["empty: the folder holds no .csv or .npy file"],
    );
    // Ends apart: both files and the distance; a larger tolerance accepts them.
    let c = write("c.csv", "t,x,y\n0,-1,1\n0.1,-0.5,0.5\n0.2,0.3,0\n");
    refused(
        &[a.as_path(), c.as_path()],
        &[],
        &[
            "do not share an end point",
            "a.csv and",
            "c.csv end 0.300000 apart",
        ],
    );
    refused(
        &[a.as_path()],
        &["--frame", "joint"],
        &["a.csv: a joint demonstration has 7 coordinates after `t`, this one 2"],
    );
    refused(
        &[a.as_path()],
        &["--end-tolerance", "-1"],
        &["--end-tolerance", "finite fraction"],
    );
    let out = dir.join("ok");
    train(
        &[a.as_path(), c.as_path()],
        &out,
        &["--iters", "1", "--end-tolerance", "0.5"],
    );
    assert!(out.join("model.json").exists());
    let _ = std::fs::remove_dir_all(dir);
}

/// `eval --model` scores exactly the recorded data, refuses when they changed or are not
/// recorded, and `eval --demos` scores other data, saying so.
#[test]
fn eval_scores_the_recorded_data_or_refuses() {
    let dir = scratch("eval-record");
    let data = dir.join("data");
    std::fs::create_dir_all(&data).unwrap();
    let paths = write_demos(&data, &["u", "v"], &[0.0, 0.0], 1.0);
    let out = dir.join("out");
    train(&[data.as_path()], &out, &["--iters", "3"]);
    let model = out.join("model.json");
    let m = model.to_str().unwrap();
    let own = run(&["eval", "--json", "--model", m]);
    assert!(
        own.status.success(),
        "{}",
        String::from_utf8_lossy(&own.stderr)
    );
    assert_eq!(json(&own.stdout)["training_data"], true);
    // Changed data: refused, with the way to score them as they are.
    let text = std::fs::read_to_string(&paths[1]).unwrap();
    std::fs::write(&paths[1], text.replacen("0.02,", "0.021,", 1)).unwrap();
    let o = run(&["eval", "--model", m]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{err}");
    assert!(
        err.contains("have changed since the model was trained") && err.contains("--demos"),
        "{err}"
    );
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    let other = run(&[
        "eval",
        "--json",
        "--model",
        m,
        "--demos",
        data.to_str().unwrap(),
    ]);
    assert!(
        other.status.success(),
        "{}",
        String::from_utf8_lossy(&other.stderr)
    );
    assert_eq!(json(&other.stdout)["training_data"], false);
    assert!(String::from_utf8_lossy(&other.stderr).contains("not the model's training data"));
    // A model without a record is refused unless the data are named.
    let mut bare = SavedModel::load(&model).unwrap();
    bare.data = None;
    let bare_path = dir.join("bare.json");
    bare.save(&bare_path).unwrap();
    let o = run(&["eval", "--model", bare_path.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success()
            && err.contains("records no training data")
            && err.contains("--demos PATH"),
        "{err}"
    );
    // Missing training files: refused, naming the file.
    std::fs::remove_file(&paths[0]).unwrap();
    let o = run(&["eval", "--model", m]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("demo0.csv is not there"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(dir);
}

/// Recordings that start mid-motion are trimmed as LASA's are.
#[test]
fn file_demonstrations_are_trimmed_of_start_transients() {
    let dir = scratch("trim");
    // 120 samples: the first 5 sweep fast (a hand still moving), then a slow start and a reach.
    let mut rows: Vec<Vec<f64>> = (0..5)
        .map(|j| vec![1.0 + 0.05 * (5 - j) as f64, 1.0])
        .collect();
    rows.extend(
        demo_path(0, 2, &[0.0, 0.0], 1.0, 115)
            .into_iter()
            .map(|mut r| {
                r[0] += 1.0 - demo_path(0, 2, &[0.0, 0.0], 1.0, 115)[0][0];
                r[1] += 1.0 - demo_path(0, 2, &[0.0, 0.0], 1.0, 115)[0][1];
                r
            }),
    );
    // The reach now ends at (1 − x0, 1 − y0); shift it to end at the origin.
    let end = rows.last().unwrap().clone();
    for r in &mut rows {
        r[0] -= end[0];
        r[1] -= end[1];
    }
    let p = dir.join("moving.csv");
    std::fs::write(&p, csv_text(&["x", "y"], &rows)).unwrap();
    let demos = learn::demos::Demonstrations::from_files(&[p], &Default::default()).unwrap();
    assert!(
        demos.trimmed[0] >= 5 && demos.trimmed[0] < 10,
        "{:?}",
        demos.trimmed
    );
    assert_eq!(demos.set.demos[0].t[0].to_bits(), 0.0_f64.to_bits());
    let _ = std::fs::remove_dir_all(dir);
}

/// Pose demonstrations `t,x,y,z,qw,qx,qy,qz` (some quaternions written as −q) train a 6-D model
/// in (p, r) about the demonstrations' end orientation; from each demonstration's start the
/// model converges in position (≤ 1 mm) and orientation (≤ 0.01 rad) with V falling.
#[test]
fn pose_demonstrations_train_a_model_that_converges_in_pose() {
    let dir = scratch("pose");
    let n = 1.04_f64.sqrt();
    let q_star = [0.0, 1.0 / n, 0.2 / n, 0.0];
    let p_star = [0.5, 0.0, 0.3];
    let r0 = [[0.6, -0.3, 0.2], [-0.4, 0.5, 0.1], [0.2, 0.2, -0.7]];
    let mut paths = Vec::new();
    for (k, r) in r0.iter().enumerate() {
        let positions = demo_path(k, 3, &p_star, 0.2, 80);
        let rows = positions.iter().enumerate().map(|(j, p)| {
            let m = 1.0 - min_jerk(j as f64 / 79.0);
            let mut q = pose::multiply(q_star, pose::exp([r[0] * m, r[1] * m, r[2] * m]));
            if (j + k) % 3 == 0 {
                q = pose::negate(q); // the same rotation: the double cover
            }
            (j as f64 * 0.02, [p[0], p[1], p[2]], q)
        });
        paths.push(write_pose_csv(&dir.join(format!("pose{k}.csv")), rows));
    }
    let out = dir.join("out");
    let refs: Vec<&Path> = paths.iter().map(PathBuf::as_path).collect();
    train(&refs, &out, &["--iters", "40"]);
    let model = SavedModel::load(&out.join("model.json")).unwrap();
    let record = model.data.clone().unwrap();
    assert_eq!(record.dim, 6);
    let Frame::Pose { target_orientation } = record.frame else {
        panic!("{:?}", record.frame)
    };
    assert!(
        pose::angle_between(target_orientation, q_star) < 1e-9,
        "{target_orientation:?}"
    );
    let n = model.normalization.clone().unwrap();
    assert_eq!(n.unit, "m, rad");
    for (i, p) in p_star.iter().enumerate() {
        assert!(
            (n.offset[i] - p).abs() < 1e-12 && n.offset[3 + i].abs() < 1e-12,
            "{:?}",
            n.offset
        );
    }
    let frame = PoseFrame::new(p_star, target_orientation).unwrap();
    let starts: Vec<f64> = paths
        .iter()
        .flat_map(|p| {
            let f = lasa_data::parse_csv(&std::fs::read(p).unwrap(), p).unwrap();
            let r = f.row(0);
            let s = frame
                .to_state([r[0], r[1], r[2]], [r[3], r[4], r[5], r[6]])
                .unwrap();
            s.iter()
                .zip(&n.offset)
                .map(|(x, o)| (x - o) / n.scale)
                .collect::<Vec<_>>()
        })
        .collect();
    let config = RolloutConfig {
        stepper: TimeStepper::Rk4,
        dt: 0.05,
        steps: 4000,
        stop_radius: Some(1e-4 / n.scale),
        mode: diffeo_ds::JacobianMode::Tangent,
    };
    for (k, c) in diffeo_ds::check_paths(&model.ds, &starts, &config, 8)
        .unwrap()
        .into_iter()
        .enumerate()
    {
        assert_eq!(c.outcome, PathOutcome::Converged, "{c:?}");
        assert!(c.lyapunov_decreasing, "{c:?}");
        // The final state back to a pose.
        let path = model
            .ds
            .rollout(&starts[6 * k..6 * k + 6], &config)
            .unwrap();
        let last = path.state(path.len() - 1);
        let s: Vec<f64> = last
            .iter()
            .zip(&n.offset)
            .map(|(x, o)| o + n.scale * x)
            .collect();
        let (p, q) = frame
            .from_state(&[s[0], s[1], s[2], s[3], s[4], s[5]])
            .unwrap();
        let dp =
            ((p[0] - p_star[0]).powi(2) + (p[1] - p_star[1]).powi(2) + (p[2] - p_star[2]).powi(2))
                .sqrt();
        assert!(dp <= 1e-3, "demo {k}: position error {dp} m");
        let angle = pose::angle_between(q, q_star);
        assert!(angle <= 0.01, "demo {k}: orientation error {angle} rad");
    }
    // `eval --model` reads the pose files again about the recorded orientation: the training
    // metrics, on the training data.
    let e = run(&[
        "eval",
        "--json",
        "--model",
        out.join("model.json").to_str().unwrap(),
    ]);
    assert!(e.status.success(), "{}", String::from_utf8_lossy(&e.stderr));
    let (ev, m) = (
        json(&e.stdout),
        json(&std::fs::read(out.join("metrics.json")).unwrap()),
    );
    assert_eq!(
        (ev["training_data"].as_bool(), ev["dim"].as_u64()),
        (Some(true), Some(6))
    );
    assert_eq!(ev["normalized"], m["normalized"]);
    // `check` reports the sublevel set inside the log map's domain, and the starts in it.
    let c = run(&[
        "check",
        "--model",
        out.join("model.json").to_str().unwrap(),
        "--starts",
        "30",
        "--far-starts",
        "0",
        "--half-width",
        "0.5",
    ]);
    let report = json(&c.stdout);
    assert!(c.status.success(), "{report}");
    let domain = &report["pose_log_domain"];
    let level = domain["level"].as_f64().unwrap();
    assert!(level > 0.0 && level.is_finite(), "{domain}");
    assert_eq!(
        domain["starts_inside"], domain["starts_inside_converged"],
        "{domain}"
    );
    let _ = std::fs::remove_dir_all(dir);
}

/// Several attempts on file data: compared by their rollouts' MSE (the swept area needs planar
/// data), which the saved config says; the kept attempt is one of them.
#[test]
fn attempts_on_spatial_data_are_compared_by_rollout_error() {
    let dir = scratch("attempts");
    write_demos(&dir, &["x", "y", "z"], &[0.5, 0.0, 0.3], 0.2);
    let out = dir.join("out");
    let quick: Vec<&str> = QUICK[2..].to_vec();
    let o = odemorph()
        .arg("train")
        .arg("--demos")
        .arg(&dir)
        .args(["--attempts", "2", "--iters", "5"])
        .args(quick)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("compared by their rollouts' MSE"), "{err}");
    let cfg = std::fs::read_to_string(out.join("config.toml")).unwrap();
    assert!(
        cfg.contains("\n[attempts]\ncount = 2\nselect_by = \"rollout\"\n")
            && !cfg.contains("rollout-area"),
        "{cfg}"
    );
    let m = json(&std::fs::read(out.join("metrics.json")).unwrap());
    assert!(m["training"]["kept_attempt"].as_u64().unwrap() < 2, "{m}");
    let _ = std::fs::remove_dir_all(dir);
}

/// LASA data through the demonstration path are the shape pipeline's numbers, bit for bit:
/// the training pairs, their spans and time steps, the normalisation, and the data mapped by
/// the saved normalisation for scoring.
#[test]
fn lasa_through_the_demonstration_path_is_the_shape_pipeline_bit_for_bit() {
    use learn::demos::Demonstrations;
    use learn::pipeline::{self, ShapeSet};
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    for shape in [lasa_data::Shape::Sshape, lasa_data::Shape::WShape] {
        let old = ShapeSet::load(shape).unwrap();
        let old_data = pipeline::demos_data(&old.normalized.data).unwrap();
        let demos = Demonstrations::lasa(shape).unwrap();
        let (normalized, record) = demos.normalized().unwrap();
        let new_data = pipeline::set_data(&normalized.set).unwrap();
        assert_eq!(
            bits(old_data.positions()),
            bits(new_data.positions()),
            "{shape}"
        );
        assert_eq!(
            bits(old_data.velocities()),
            bits(new_data.velocities()),
            "{shape}"
        );
        assert_eq!(old_data.demos(), new_data.demos(), "{shape}");
        assert_eq!(record, old.normalization(), "{shape}");
        let scored = demos.in_model_units(Some(&record)).unwrap();
        for (a, b) in scored.set.demos.iter().zip(&normalized.set.demos) {
            assert_eq!(bits(&a.pos), bits(&b.pos), "{shape}");
        }
        assert_eq!(
            demos.record.sha256,
            lasa_data::sha256_of_files([lasa_data::bundled_bytes(shape)])
        );
    }
}
