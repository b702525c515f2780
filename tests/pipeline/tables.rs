//! Every CSV file the project writes parses with a standard reader (the `csv` crate, strict:
//! every record as long as the header), so quoting is right wherever a field holds a comma.

use std::path::{Path, PathBuf};

use crate::{run, scratch, trained};

/// Every `.csv` file under `dir`, recursively.
fn csv_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.extend(csv_files(&p));
        } else if p.extension().is_some_and(|x| x == "csv") {
            out.push(p);
        }
    }
    out
}

/// Parses `path` strictly; returns the header and the records.
fn parse(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let mut r = csv::Reader::from_path(path).unwrap();
    let header: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
    let rows: Vec<Vec<String>> = r
        .records()
        .map(|rec| {
            let rec = rec.unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            rec.iter().map(String::from).collect()
        })
        .collect();
    assert!(!rows.is_empty(), "{}: no rows", path.display());
    assert!(
        rows.iter().all(|r| r.len() == header.len()),
        "{}",
        path.display()
    );
    (header, rows)
}

#[test]
fn train_rollouts_parse() {
    let (header, rows) = parse(&trained().join("rollouts.csv"));
    assert_eq!(
        header,
        ["demo", "step", "demo_x", "demo_y", "repro_x", "repro_y"]
    );
    assert_eq!(rows.len(), 7000);
    assert!(
        rows.iter()
            .all(|r| r[2..].iter().all(|v| v.parse::<f64>().is_ok()))
    );
}

/// The adaptive rows' setting "rtol 1e-6, atol 1e-8" holds a comma: it must be quoted.
#[test]
fn ablation_tables_parse() {
    let dir = scratch("csv-ablate");
    for which in ["solvers", "arch", "jacobian"] {
        let out_dir = dir.join(which);
        let out = run(&[
            "ablate",
            which,
            "--points",
            "4",
            "--width",
            "4",
            "--steps",
            "2",
            "--out",
            out_dir.to_str().unwrap(),
        ]);
        assert!(
            out.status.success(),
            "{which}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let files = csv_files(&out_dir);
        assert_eq!(files.len(), 1, "{which}: {files:?}");
        let (header, rows) = parse(&files[0]);
        if which == "solvers" {
            assert_eq!(header.len(), 6);
            assert_eq!(rows.len(), 11);
            let dopri5 = rows.iter().find(|r| r[0] == "dopri5").unwrap();
            assert_eq!(dopri5[1], "rtol 1e-6, atol 1e-8");
            assert!(dopri5[2].parse::<f64>().unwrap() >= 0.0);
        }
    }
}

#[test]
fn lasa_bench_tables_parse() {
    let dir = scratch("csv-bench");
    crate::compare::tiny_bench(&dir, &["--methods", "ode,dmp"]);
    let files = csv_files(&dir);
    // per_demo.csv and one rollout file per method and protocol.
    assert_eq!(files.len(), 5, "{files:?}");
    for f in &files {
        parse(f);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// `ablate arch --model A --model B`: one row per trained field, named by its own
/// architecture, each flow inverting itself (the round trip is small for RK4 × 10).
#[test]
fn the_architecture_ablation_runs_on_trained_fields() {
    let dir = scratch("ablate-trained");
    let resnet = dir.join("resnet");
    let out = run(&[
        "train",
        "--shape",
        "Sshape",
        "--iters",
        "2",
        "--attempts",
        "1",
        "--architecture",
        "resnet-ln",
        "--layers",
        "2",
        "--width",
        "8",
        "--out",
        resnet.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mlp = crate::trained().join("model.json");
    let table = dir.join("table");
    let out = run(&[
        "ablate",
        "arch",
        "--points",
        "20",
        "--model",
        mlp.to_str().unwrap(),
        "--model",
        resnet.join("model.json").to_str().unwrap(),
        "--out",
        table.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (_, rows) = parse(&table.join("table.csv"));
    let names: Vec<&str> = rows.iter().map(|r| r[0].as_str()).collect();
    assert_eq!(names, ["FC-3 × 64", "ResNet-LN-2 × 8"]);
    for r in &rows {
        let (mean, max): (f64, f64) = (r[2].parse().unwrap(), r[3].parse().unwrap());
        assert!(mean.is_finite() && mean <= max && max < 1e-3, "{r:?}");
    }
    // One model is what `solvers` and `jacobian` take.
    let two = run(&[
        "ablate",
        "solvers",
        "--model",
        mlp.to_str().unwrap(),
        "--model",
        mlp.to_str().unwrap(),
    ]);
    assert!(!two.status.success());
}
