//! `--save-models` and the grid of fields drawn from the saved models (`lasa_bench::fields`),
//! on models trained for a few Adam steps.

use std::path::Path;
use std::sync::OnceLock;

use clap::Parser;
use diffeo_ds::neural_field::{Activation, Network, NetworkSpec};
use diffeo_ds::ode_solvers::Method;
use diffeo_ds::{DiffeoDs, Flow, Integration, LatentDynamics, SavedModel};
use lasa_bench::compare::{BenchShape, Job, Preprocessing, Protocol, Trial};
use lasa_bench::fields::{self, FieldsError};
use lasa_bench::plot::{self, FieldGrid};
use lasa_bench::sweep::{Sweep, SweepArgs};
use lasa_data::Shape;
use learn::pipeline;
use scratch::Scratch;

mod scratch;

#[derive(Parser)]
struct Cli {
    #[command(flatten)]
    sweep: SweepArgs,
}

/// A fresh, empty directory for one test, removed when it passes.
fn temp_dir(name: &str) -> Scratch {
    Scratch::new("fields", name)
}

/// The ODE sweep of `shapes` (reproduction, `trials` seeds from 0, 4 Adam steps of a small
/// network) writing to `out`, with `extra` flags.
fn sweep(out: &Path, shapes: &str, trials: usize, extra: &[&str]) -> Sweep {
    let mut argv = vec![
        "lasa-bench".to_owned(),
        "--methods=ode".into(),
        "--protocols=reproduction".into(),
        format!("--shapes={shapes}"),
        format!("--trials={trials}"),
        "--iters=4".into(),
        "--eval-every=2".into(),
        "--layers=1".into(),
        "--width=8".into(),
        "--steps=2".into(),
        "--threads=1".into(),
        format!("--out={}", out.display()),
    ];
    argv.extend(extra.iter().map(|s| (*s).to_owned()));
    Cli::parse_from(argv).sweep.sweep().unwrap()
}

/// Runs every job of `sweep` and returns the trials.
fn run_all(sweep: &Sweep) -> Vec<(Job, Trial)> {
    sweep.write_config().unwrap();
    sweep
        .jobs()
        .into_iter()
        .map(|job| {
            let bench = BenchShape::load(job.shape, Preprocessing::Project).unwrap();
            let trial = sweep.run_job(&job, &bench, &|| false).unwrap();
            (job, trial)
        })
        .collect()
}

/// One sweep with `--save-models`, run once for the tests that only read it (its directory,
/// held by a static, stays).
fn trained() -> &'static (Scratch, Vec<(Job, Trial)>) {
    static RUN: OnceLock<(Scratch, Vec<(Job, Trial)>)> = OnceLock::new();
    RUN.get_or_init(|| {
        let out = temp_dir("trained");
        let trials = run_all(&sweep(&out, "Line,Angle", 2, &["--save-models"]));
        (out, trials)
    })
}

fn bits(paths: &[Vec<[f64; 2]>]) -> Vec<Vec<[u64; 2]>> {
    paths
        .iter()
        .map(|p| p.iter().map(|q| [q[0].to_bits(), q[1].to_bits()]).collect())
        .collect()
}

#[test]
fn save_models_writes_a_model_that_rolls_out_the_trials_rollouts() {
    let (out, trials) = trained();
    let sweep = sweep(out, "Line,Angle", 2, &["--save-models"]);
    for (job, trial) in trials {
        let path = sweep.model_path(job);
        assert_eq!(
            path,
            out.join("models").join(format!("{}.json", job.name()))
        );
        let model = SavedModel::load(&path).unwrap();
        let bench = BenchShape::load(job.shape, Preprocessing::Project).unwrap();
        // The record names the shape and the normalisation is the data's.
        assert_eq!(
            model.data.as_ref().map(|r| &r.source),
            Some(&diffeo_ds::DataSource::Lasa {
                shape: job.shape.name().into()
            })
        );
        assert_eq!(
            model.normalization.as_ref(),
            bench.model_frame.as_ref().map(|(n, _)| n)
        );
        let repros: Vec<Vec<[f64; 2]>> = bench
            .data
            .demos
            .iter()
            .map(|d| pipeline::rollout_2d(&model.ds, d.pos[0], d.dt, d.pos.len() - 1).unwrap())
            .collect();
        assert_eq!(bits(&repros), bits(&trial.run.repros), "{}", job.name());
    }
}

#[test]
fn resume_retrains_a_trial_without_its_model_only_when_models_are_asked_for() {
    let out = temp_dir("resume");
    let with = sweep(&out, "Line", 1, &["--save-models"]);
    let trials = run_all(&with);
    let (job, first) = &trials[0];
    assert!(with.reusable(job).unwrap().is_some());
    std::fs::remove_file(with.model_path(job)).unwrap();
    // Without its model the trial does not spare a sweep that saves models its training...
    assert!(with.reusable(job).unwrap().is_none());
    // ...but does one that does not.
    let without = sweep(&out, "Line", 1, &[]);
    let saved = without.reusable(job).unwrap().unwrap();
    assert_eq!(
        saved.run.fit_seconds.to_bits(),
        first.run.fit_seconds.to_bits()
    );
    // Trained again with models, the trial is the same in every field but the time.
    let again = run_all(&with);
    let strip = |t: &Trial| {
        let mut v = serde_json::to_value(t).unwrap();
        v.as_object_mut().unwrap().remove("fit_seconds");
        v
    };
    assert_eq!(strip(&again[0].1), strip(first));
    assert!(with.model_path(job).is_file());
    // A job trained without models removes the model of an earlier run: a model file is
    // always its trial's.
    run_all(&without);
    assert!(!with.model_path(job).exists());
}

#[test]
fn save_models_cannot_go_with_report_only() {
    let argv = ["lasa-bench", "--save-models", "--report-only"];
    assert!(Cli::try_parse_from(argv).is_err());
}

/// The PNG's width and height from its header.
fn png_size(path: &Path) -> (u32, u32) {
    let bytes = std::fs::read(path).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    let word = |i: usize| u32::from_be_bytes(bytes[i..i + 4].try_into().unwrap());
    (word(16), word(20))
}

#[test]
fn the_grid_of_two_shapes_is_one_row_of_two_panels() {
    let (out, _) = trained();
    let shapes = [Shape::Line, Shape::Angle];
    let grid = fields::grid(
        &[out.to_path_buf()],
        Protocol::Reproduction,
        &[0],
        &shapes,
        "test".into(),
    )
    .unwrap();
    let names: Vec<&str> = grid.panels.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names, ["Line", "Angle"]);
    assert_eq!(grid.layout(), (2, 1));
    let size = (
        2 * FieldGrid::PANEL.0,
        FieldGrid::HEADER + FieldGrid::PANEL.1,
    );
    assert_eq!(grid.size(), size);
    let png = out.join("grid.png");
    plot::write_png(&png, grid.size(), &grid).unwrap();
    assert_eq!(png_size(&png), size);
    // Every panel shows the shape's 7 demonstrations and as many rollouts.
    assert!(
        grid.panels
            .iter()
            .all(|(_, p)| p.demos.len() == 7 && p.repros.len() == 7)
    );
    // 30 panels: six columns, five rows, 1800 × 1500 px.
    let thirty = FieldGrid {
        title: String::new(),
        panels: vec![grid.panels[0].clone(); 30],
    };
    assert_eq!((thirty.layout(), thirty.size()), ((6, 5), (1800, 1500)));
}

#[test]
fn of_several_models_the_grid_draws_the_one_of_the_smallest_area() {
    let (out, trials) = trained();
    let line: Vec<&(Job, Trial)> = trials
        .iter()
        .filter(|(j, _)| j.shape == Shape::Line)
        .collect();
    assert_eq!(line.len(), 2);
    let best = line
        .iter()
        .min_by(|a, b| a.1.run.mean.sea.total_cmp(&b.1.run.mean.sea))
        .unwrap();
    let path = fields::find_model(
        &[out.to_path_buf()],
        Protocol::Reproduction,
        &[0, 1],
        Shape::Line,
    )
    .unwrap();
    assert_eq!(
        path,
        out.join("models").join(format!("{}.json", best.0.name()))
    );
    // Without the trials there is nothing to choose by.
    let bare = temp_dir("bare");
    std::fs::create_dir_all(bare.join("models")).unwrap();
    for (job, _) in &line {
        let name = format!("{}.json", job.name());
        std::fs::copy(
            out.join("models").join(&name),
            bare.join("models").join(&name),
        )
        .unwrap();
    }
    let err = fields::find_model(
        &[bare.to_path_buf()],
        Protocol::Reproduction,
        &[0, 1],
        Shape::Line,
    )
    .unwrap_err();
    assert!(matches!(err, FieldsError::Ambiguous { .. }), "{err}");
}

/// The grid's error for `shape` when `dir`'s model of it (seed 0) is `model`.
fn error_with(dir: &Path, shape: Shape, write: impl FnOnce(&Path)) -> FieldsError {
    std::fs::create_dir_all(dir.join("models")).unwrap();
    let path = dir
        .join("models")
        .join(format!("reproduction-ode-{shape}-seed0.json"));
    write(&path);
    let err = fields::grid(
        &[dir.to_path_buf()],
        Protocol::Reproduction,
        &[0],
        &[shape],
        String::new(),
    )
    .unwrap_err();
    err.downcast::<FieldsError>().unwrap()
}

#[test]
fn the_grid_names_a_missing_unreadable_foreign_or_non_planar_model() {
    let (out, _) = trained();
    let line = SavedModel::load(&out.join("models/reproduction-ode-Line-seed0.json")).unwrap();
    let dir = temp_dir("errors");

    let err = fields::grid(
        &[dir.to_path_buf()],
        Protocol::Reproduction,
        &[0, 1],
        &[Shape::Sine],
        String::new(),
    )
    .unwrap_err()
    .downcast::<FieldsError>()
    .unwrap();
    match &err {
        FieldsError::MissingModel { shape, tried } => {
            assert_eq!(*shape, Shape::Sine);
            assert_eq!(tried.len(), 2);
        }
        other => panic!("{other}"),
    }
    assert!(
        err.to_string().contains("reproduction-ode-Sine-seed1.json"),
        "{err}"
    );

    let err = error_with(&dir.join("a"), Shape::Sine, |p| {
        std::fs::write(p, b"{ not json").unwrap()
    });
    assert!(matches!(err, FieldsError::Unreadable { .. }), "{err}");

    // Line's model where Angle's should be.
    let err = error_with(&dir.join("b"), Shape::Angle, |p| line.save(p).unwrap());
    match &err {
        FieldsError::WrongShape {
            expected, recorded, ..
        } => {
            assert_eq!(*expected, Shape::Angle);
            assert!(recorded.contains("Line"), "{recorded}");
        }
        other => panic!("{other}"),
    }

    let err = error_with(&dir.join("c"), Shape::Line, |p| {
        SavedModel {
            data: None,
            ..line.clone()
        }
        .save(p)
        .unwrap()
    });
    assert!(matches!(err, FieldsError::NoRecord { .. }), "{err}");

    let err = error_with(&dir.join("d"), Shape::Line, |p| {
        let mut other = line.clone();
        other.normalization.as_mut().unwrap().scale *= 2.0;
        other.save(p).unwrap()
    });
    assert!(
        matches!(
            err,
            FieldsError::OtherData {
                what: "normalisation",
                ..
            }
        ),
        "{err}"
    );

    let err = error_with(&dir.join("e"), Shape::Line, |p| {
        planar_not(3).save(p).unwrap()
    });
    assert!(
        matches!(err, FieldsError::NotPlanar { dim: 3, .. }),
        "{err}"
    );
}

/// An untrained model of dimension `d`.
fn planar_not(d: usize) -> SavedModel {
    let net = Network::new(NetworkSpec::mlp(d, 1, 4, Activation::Tanh)).unwrap();
    let flow = Flow::pinned(
        net,
        Integration::Fixed {
            method: Method::Rk4,
            steps: 2,
        },
        vec![0.0; d],
    )
    .unwrap();
    let ds = DiffeoDs::new(
        flow,
        LatentDynamics::isotropic(d, 1.0).unwrap(),
        vec![0.0; d],
    )
    .unwrap();
    SavedModel {
        ds,
        normalization: None,
        data: None,
    }
}
