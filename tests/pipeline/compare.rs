//! The baseline comparison: `lasa-bench --methods ode,sdsef,dmp` writes tables whose numbers
//! are the metrics crate's on the exported rollouts; the protocols score the right
//! demonstrations; the official preprocessing; reproducibility.

use std::collections::HashMap;

use approx::assert_relative_eq;
use baselines::{DmpConfig, MotionModel, SdsEfConfig};
use lasa_bench::compare::{
    BenchShape, CompareSettings, MethodKind, Preprocessing, Protocol, SdsEfRelease, load_trial,
    run_method, trial_key,
};
use lasa_data::Shape;
use learn::settings::{AttemptSelection, MonitorKind, TrainSettings};

use crate::{run, scratch};

/// Tiny settings: the tests check wiring and numbers, not fit quality.
fn tiny() -> CompareSettings {
    CompareSettings {
        ode: TrainSettings {
            network: learn::settings::NetworkSettings {
                layers: 1,
                width: 8,
                ..learn::settings::NetworkSettings::default()
            },
            system: learn::settings::SystemSettings {
                steps: 2,
                ..learn::settings::SystemSettings::default()
            },
            optimiser: learn::settings::OptimiserSettings {
                iterations: 3,
                ..learn::settings::OptimiserSettings::default()
            },
            data: learn::settings::DataSettings {
                points_per_demo: 10,
                ..learn::settings::DataSettings::default()
            },
            ..TrainSettings::default()
        },
        sdsef: SdsEfConfig {
            blocks: 2,
            features: 20,
            speed_width: 8,
            epochs: 3,
            ..SdsEfConfig::default()
        },
        dmp: DmpConfig::default(),
        sdsef_points_per_demo: 10,
        sdsef_release: SdsEfRelease {
            points_per_demo: 12,
            config: SdsEfConfig {
                blocks: 2,
                features: 20,
                speed_width: 8,
                epochs: 2,
                ..SdsEfConfig::default()
            },
        },
    }
}

fn never() -> bool {
    false
}

/// `rollouts/<protocol>/<file>` as demo index → (demonstration, reproduction).
type Rollouts = HashMap<usize, (Vec<[f64; 2]>, Vec<[f64; 2]>)>;

fn read_rollouts(path: &std::path::Path) -> Rollouts {
    let text = std::fs::read_to_string(path).unwrap();
    let mut out = Rollouts::new();
    for line in text.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let n = |i: usize| f[i].parse::<f64>().unwrap();
        let entry = out.entry(f[0].parse().unwrap()).or_default();
        entry.0.push([n(2), n(3)]);
        entry.1.push([n(4), n(5)]);
    }
    out
}

#[test]
fn lasa_bench_tables_are_the_metrics_of_the_exported_rollouts() {
    let dir = scratch("compare");
    tiny_bench(&dir, &["--methods", "dmp,ode,sdsef"]);
    for f in [
        "table.md",
        "per_demo.csv",
        "trials.json",
        "config.toml",
        "boxplot-reproduction.png",
        "boxplot-generalisation.svg",
    ] {
        assert!(dir.join(f).is_file(), "{f} missing");
    }
    let table = std::fs::read_to_string(dir.join("table.md")).unwrap();
    for s in [
        "## Reproduction protocol",
        "## Generalisation protocol",
        "| SDS-EF |",
        "| DMP |",
    ] {
        assert!(table.contains(s), "{s} not in table.md:\n{table}");
    }
    let truth = BenchShape::load(Shape::Line, Preprocessing::Project).unwrap();
    let csv = std::fs::read_to_string(dir.join("per_demo.csv")).unwrap();
    let mut rows = 0;
    let mut demos_of: HashMap<(String, String), Vec<usize>> = HashMap::new();
    for line in csv.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let (protocol, method, demo) = (f[0], f[1], f[4].parse::<usize>().unwrap());
        demos_of
            .entry((protocol.into(), method.into()))
            .or_default()
            .push(demo);
        let rollouts = read_rollouts(
            &dir.join("rollouts")
                .join(protocol)
                .join(format!("Line-{method}-seed0.csv")),
        );
        let (reference, repro) = &rollouts[&demo];
        // The exported demonstration is the data's, and the rollout starts at its start.
        assert_eq!(reference, &truth.data.demos[demo].pos, "{line}");
        assert!(
            repro[0]
                .iter()
                .zip(&reference[0])
                .all(|(a, b)| a.to_bits() == b.to_bits())
        );
        let value = |i: usize| f[i].parse::<f64>().unwrap();
        let tol = 1e-12;
        assert_relative_eq!(
            value(5),
            eval_metrics::mse(reference, repro).unwrap(),
            max_relative = tol
        );
        assert_relative_eq!(
            value(6),
            eval_metrics::swept_error_area(reference, repro).unwrap(),
            max_relative = tol
        );
        assert_relative_eq!(
            value(7),
            eval_metrics::dtw(reference, repro).unwrap().mean(),
            max_relative = tol
        );
        assert_relative_eq!(
            value(8),
            eval_metrics::endpoint_error(reference, repro).unwrap(),
            max_relative = tol
        );
        rows += 1;
    }
    // 3 methods × (7 reproduced + 3 held-out demonstrations).
    assert_eq!(rows, 30);
    for m in ["ode", "sdsef", "dmp"] {
        assert_eq!(
            demos_of[&("reproduction".into(), m.into())],
            (0..7).collect::<Vec<_>>()
        );
        assert_eq!(
            demos_of[&("generalisation".into(), m.into())],
            vec![4, 5, 6]
        );
    }
}

#[test]
fn lasa_bench_rejects_unknown_methods_and_protocols() {
    let dir = scratch("compare-bad");
    for (flag, value, expect) in [
        (
            "--methods",
            "ode,gmr",
            "valid: ode, sdsef-release, sdsef, dmp",
        ),
        ("--protocols", "repro,extrapolation", "valid: reproduction"),
        ("--preprocessing", "raw", "valid: project, official"),
        ("--dmp-scaling", "rotated", "valid: per-axis, unscaled"),
    ] {
        let out = run(&["lasa-bench", flag, value, "--out", dir.to_str().unwrap()]);
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(expect) && !err.contains("panicked"), "{err}");
    }
}

#[test]
fn dmp_reproduces_each_demonstration_with_its_own_dmp() {
    let bench = BenchShape::load(Shape::Sshape, Preprocessing::Project).unwrap();
    let settings = tiny();
    let run = run_method(
        &bench,
        MethodKind::Dmp,
        Protocol::Reproduction,
        0,
        &settings,
        &never,
    )
    .unwrap();
    assert_eq!(run.per_demo.len(), 7);
    for (n, (m, repro)) in run.per_demo.iter().zip(&run.repros).enumerate() {
        let demo = &bench.data.demos[n];
        assert_eq!(repro.len(), demo.len());
        // A DMP fitted to one demonstration follows it closely (docs/baselines.md
        // measures 1.0e-4 on average for Sshape).
        assert!(m.mse < 1e-3, "demo {n}: MSE {:e}", m.mse);
    }
}

#[test]
fn generalisation_scores_held_out_demos_and_dmp_uses_the_nearest_start() {
    let bench = BenchShape::load(Shape::Angle, Preprocessing::Project).unwrap();
    let settings = tiny();
    let run = run_method(
        &bench,
        MethodKind::Dmp,
        Protocol::Generalisation,
        0,
        &settings,
        &never,
    )
    .unwrap();
    assert_eq!(run.eval_demos, vec![4, 5, 6]);
    let flat: Vec<(Vec<f64>, Vec<f64>)> = bench.data.demos[..4]
        .iter()
        .map(|d| (d.pos_flat(), d.vel_flat()))
        .collect();
    let demos: Vec<baselines::Demonstration<'_>> = flat
        .iter()
        .zip(&bench.data.demos)
        .map(|((p, v), d)| baselines::Demonstration::new(p, v, d.dt))
        .collect();
    let set = baselines::fit_dmps(&demos, 2, &settings.dmp).unwrap();
    for (&k, repro) in run.eval_demos.iter().zip(&run.repros) {
        let held_out = &bench.data.demos[k];
        let start = held_out.pos[0];
        // Nearest of the four training starts, by hand.
        let nearest = (0..4)
            .min_by(|&a, &b| {
                let d = |i: usize| {
                    let s = bench.data.demos[i].pos[0];
                    (s[0] - start[0]).powi(2) + (s[1] - start[1]).powi(2)
                };
                d(a).total_cmp(&d(b))
            })
            .unwrap();
        let expected = set.dmps()[nearest]
            .rollout(&start, held_out.dt, held_out.len() - 1)
            .unwrap();
        let flat_repro: Vec<f64> = repro.iter().flatten().copied().collect();
        assert!(flat_repro == expected, "held-out demo {k} differs");
    }
}

#[test]
fn every_method_is_bit_reproducible_for_a_seed() {
    let bench = BenchShape::load(Shape::Line, Preprocessing::Project).unwrap();
    let settings = tiny();
    for method in MethodKind::ALL {
        let a = run_method(
            &bench,
            method,
            Protocol::Generalisation,
            5,
            &settings,
            &never,
        )
        .unwrap();
        let b = run_method(
            &bench,
            method,
            Protocol::Generalisation,
            5,
            &settings,
            &never,
        )
        .unwrap();
        assert_eq!(a.repros, b.repros, "{method:?}");
        assert!(a.per_demo.iter().all(|m| m.mse.is_finite() && m.sea >= 0.0));
    }
}

#[test]
fn the_release_variant_trains_on_every_sample_of_the_releases_own_preprocessing() {
    use lasa_bench::compare::SdsEfRelease;
    let release = SdsEfRelease::default();
    for shape in [Shape::Sshape, Shape::NShape] {
        // The release's pipeline leaves ≈ 235 samples per demonstration, fewer than the 250
        // of the release's density on the project's 1 000: it trains on all of them.
        let official = BenchShape::load(shape, Preprocessing::Official)
            .unwrap()
            .data;
        assert!(
            official
                .demos
                .iter()
                .all(|d| d.len() < release.points_per_demo)
        );
        let kept = release.training_data(&official).unwrap();
        assert_eq!(kept.training_pairs_flat(), official.training_pairs_flat());
        // The project's 1 000 samples are thinned to 250 evenly spaced ones, ends included.
        let project = BenchShape::load(shape, Preprocessing::Project)
            .unwrap()
            .data;
        let thinned = release.training_data(&project).unwrap();
        for (t, p) in thinned.demos.iter().zip(&project.demos) {
            assert_eq!(t.len(), release.points_per_demo);
            assert_eq!(
                (t.pos[0], t.pos[t.len() - 1]),
                (p.pos[0], p.pos[p.len() - 1])
            );
        }
    }
}

#[test]
fn official_preprocessing_ends_every_demo_at_the_goal_and_the_fields_converge_there() {
    // The shape whose common goal is farthest from the origin.
    let bench = Shape::ALL
        .iter()
        .map(|&s| BenchShape::load(s, Preprocessing::Official).unwrap())
        .max_by(|a, b| {
            a.goal[0]
                .hypot(a.goal[1])
                .total_cmp(&b.goal[0].hypot(b.goal[1]))
        })
        .unwrap();
    assert_eq!(bench.data.demos.len(), 7);
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for d in &bench.data.demos {
        let end = d.pos[d.len() - 1];
        assert_relative_eq!(end[0], bench.goal[0], epsilon = 1e-12);
        assert_relative_eq!(end[1], bench.goal[1], epsilon = 1e-12);
        assert_eq!(d.vel.len(), d.len());
        for p in &d.pos {
            for i in 0..2 {
                lo[i] = lo[i].min(p[i]);
                hi[i] = hi[i].max(p[i]);
            }
        }
    }
    for i in 0..2 {
        assert_relative_eq!(lo[i], -0.5, epsilon = 1e-12);
        assert_relative_eq!(hi[i], 0.5, epsilon = 1e-12);
    }
    // The goal is not the origin here, and both state-feedback fields converge to it: their
    // equilibrium is the common end point (a demo lasts ≈ 4.7 s at dt′ = 0.02 s).
    assert!(bench.goal[0].hypot(bench.goal[1]) > 0.2, "{:?}", bench.goal);
    let settings = tiny();
    for method in [MethodKind::Ode, MethodKind::SdsEf] {
        let run = run_method(&bench, method, Protocol::Reproduction, 0, &settings, &never).unwrap();
        for repro in &run.repros {
            let end = repro[repro.len() - 1];
            let miss = (end[0] - bench.goal[0]).hypot(end[1] - bench.goal[1]);
            assert!(miss < 0.05, "{method:?}: ends {miss:e} from the goal");
        }
    }
}

#[test]
fn the_release_variant_of_sdsef_trains_on_its_own_density_and_schedule() {
    let bench = BenchShape::load(Shape::Line, Preprocessing::Project).unwrap();
    let mut settings = tiny();
    let run = |s: &CompareSettings, m| {
        run_method(&bench, m, Protocol::Reproduction, 0, s, &never)
            .unwrap()
            .mean
            .mse
    };
    // With the same settings the two variants are the same computation…
    settings.sdsef_release = SdsEfRelease {
        points_per_demo: settings.sdsef_points_per_demo,
        config: settings.sdsef,
    };
    let short = run(&settings, MethodKind::SdsEf);
    assert_eq!(
        run(&settings, MethodKind::SdsEfRelease).to_bits(),
        short.to_bits()
    );
    // …and each reads its own: the release's density changes only the release variant.
    settings.sdsef_release.points_per_demo = 14;
    assert_ne!(
        run(&settings, MethodKind::SdsEfRelease).to_bits(),
        short.to_bits()
    );
    assert_eq!(run(&settings, MethodKind::SdsEf).to_bits(), short.to_bits());
    let key = |m| trial_key(m, &settings, Preprocessing::Project);
    assert!(key(MethodKind::SdsEfRelease).contains("; points_per_demo = 14;"));
    // The arithmetic's revision is part of the key: trials of another revision are recomputed.
    let revision = format!("; numerics = {}", baselines::SDSEF_NUMERICS);
    assert!(key(MethodKind::SdsEfRelease).ends_with(&revision));
    assert!(key(MethodKind::SdsEf).ends_with(&revision));
    assert_ne!(key(MethodKind::SdsEfRelease), key(MethodKind::SdsEf));
}

#[test]
fn sdsef_that_blows_up_keeps_its_best_parameters_and_says_so() {
    let bench = BenchShape::load(Shape::Line, Preprocessing::Project).unwrap();
    let mut settings = tiny();
    settings.sdsef.epochs = 30;
    settings.sdsef.lr = 1e6;
    let run = run_method(
        &bench,
        MethodKind::SdsEf,
        Protocol::Reproduction,
        0,
        &settings,
        &never,
    )
    .unwrap();
    assert!(run.nonfinite_at.is_some(), "lr 1e6 should blow up");
    assert!(
        run.per_demo
            .iter()
            .all(|m| m.mse.is_finite() && m.sea.is_finite())
    );
}

/// The arguments of `lasa-bench` on Line with tiny settings and `iters` ODE steps.
fn tiny_bench_args(iters: &str) -> Vec<&str> {
    vec![
        "lasa-bench",
        "--shapes",
        "Line",
        "--iters",
        iters,
        "--layers",
        "1",
        "--width",
        "8",
        "--steps",
        "2",
        "--sdsef-epochs",
        "3",
    ]
}

/// Runs `lasa-bench` on Line with tiny settings into `dir`, with `extra` flags.
pub fn tiny_bench(dir: &std::path::Path, extra: &[&str]) {
    let mut args = tiny_bench_args("3");
    args.extend(["--out", dir.to_str().unwrap()]);
    args.extend_from_slice(extra);
    let out = run(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The MSE column of `per_demo.csv` for `method`.
fn mse_of(dir: &std::path::Path, method: &str) -> Vec<String> {
    std::fs::read_to_string(dir.join("per_demo.csv"))
        .unwrap()
        .lines()
        .filter(|l| l.split(',').nth(1) == Some(method))
        .map(|l| l.split(',').nth(5).unwrap().to_string())
        .collect()
}

#[test]
fn resume_reuses_saved_trials_of_the_same_settings_only() {
    let dir = scratch("compare-resume");
    let resumable = ["--methods", "ode,sdsef", "--protocols", "generalisation"];
    let with = |more: &[&'static str]| [&resumable[..], more].concat();
    tiny_bench(&dir, &resumable);
    let (ode, sdsef) = (mse_of(&dir, "ode"), mse_of(&dir, "sdsef"));
    // Mark both saved trials: a reused trial shows the mark, a recomputed one does not.
    for method in ["ode", "sdsef"] {
        let path = dir
            .join("trials")
            .join(format!("generalisation-{method}-Line-seed0.json"));
        let text = std::fs::read_to_string(&path).unwrap();
        let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
        v["per_demo"][0]["mse"] = serde_json::json!(123.0);
        std::fs::write(&path, v.to_string()).unwrap();
    }
    // Same settings: both reused.
    tiny_bench(&dir, &with(&["--resume"]));
    assert_eq!(mse_of(&dir, "ode")[0], "1.23e2");
    assert_eq!(mse_of(&dir, "sdsef")[0], "1.23e2");
    // Other SDS-EF settings: SDS-EF recomputed (bit-identically for its seed), ODE reused.
    tiny_bench(&dir, &with(&["--resume", "--sdsef-patience", "100"]));
    assert_eq!(mse_of(&dir, "ode")[0], "1.23e2");
    assert_eq!(mse_of(&dir, "sdsef"), sdsef);
    // Without --resume everything is recomputed.
    tiny_bench(&dir, &resumable);
    assert_eq!(mse_of(&dir, "ode"), ode);
}

#[test]
fn report_only_trains_nothing_and_lists_the_jobs_without_a_saved_trial() {
    let dir = scratch("compare-report-only");
    let base = ["--methods", "ode", "--protocols", "reproduction"];
    tiny_bench(&dir, &base);
    let saved = dir.join("trials").join("reproduction-ode-Line-seed0.json");
    let before = std::fs::metadata(&saved).unwrap().modified().unwrap();
    let ode = mse_of(&dir, "ode");
    // Two seeds asked for, one saved: seed 0 is reported as it was, seed 1 is not trained.
    tiny_bench(
        &dir,
        &[&base[..], &["--trials", "2", "--report-only"]].concat(),
    );
    assert_eq!(mse_of(&dir, "ode"), ode);
    assert!(!dir.join("trials/reproduction-ode-Line-seed1.json").exists());
    assert_eq!(
        std::fs::metadata(&saved).unwrap().modified().unwrap(),
        before
    );
    let table = std::fs::read_to_string(dir.join("table.md")).unwrap();
    assert!(
        table.contains("No saved trial (the job failed when it ran, or has not run yet), left out of every table: 1 jobs: reproduction ODE (ours) seed 1: Line."),
        "{table}"
    );
}

#[test]
fn reuse_from_reads_another_runs_trials_without_copying_them() {
    let (ode_dir, base_dir) = (scratch("compare-reuse-ode"), scratch("compare-reuse-dmp"));
    let ode_only = ["--methods", "ode", "--protocols", "reproduction"];
    tiny_bench(&ode_dir, &ode_only);
    let ode = mse_of(&ode_dir, "ode");
    let saved = ode_dir
        .join("trials")
        .join("reproduction-ode-Line-seed0.json");
    let before = std::fs::metadata(&saved).unwrap().modified().unwrap();
    // A DMP run in another directory reports the ODE trial of the first without training it.
    let reuse = ["--reuse-from", ode_dir.to_str().unwrap()];
    let both = [
        "--methods",
        "ode,dmp",
        "--protocols",
        "reproduction",
        "--report-only",
    ];
    std::fs::create_dir_all(&base_dir).unwrap();
    tiny_bench(&base_dir, &[&both[..], &reuse[..]].concat());
    assert_eq!(mse_of(&base_dir, "ode"), ode);
    assert!(
        !base_dir
            .join("trials/reproduction-ode-Line-seed0.json")
            .exists()
    );
    assert_eq!(
        std::fs::metadata(&saved).unwrap().modified().unwrap(),
        before
    );
    // A trial saved with other settings is not reused from there either.
    tiny_bench(
        &base_dir,
        &[&both[..], &reuse[..], &["--lr", "0.5"]].concat(),
    );
    assert!(mse_of(&base_dir, "ode").is_empty());
}

/// An ODE training stopped by Ctrl-C (the stop flag) is an error, not a finished trial that
/// `lasa-bench` would save and reuse on `--resume`.
#[test]
fn an_interrupted_ode_training_is_not_a_finished_trial() {
    let bench = BenchShape::load(Shape::Line, Preprocessing::Project).unwrap();
    let err = run_method(
        &bench,
        MethodKind::Ode,
        Protocol::Reproduction,
        0,
        &tiny(),
        &|| true,
    )
    .unwrap_err();
    assert!(format!("{err:#}").contains("interrupted"), "{err:#}");
}

/// An SDS-EF fit stopped by the same flag is an error too, after the epochs it ran: `lasa-bench`
/// saves no trial for it.
#[test]
fn an_interrupted_sdsef_training_is_not_a_finished_trial() {
    let bench = BenchShape::load(Shape::Line, Preprocessing::Project).unwrap();
    let mut settings = tiny();
    settings.sdsef.epochs = 50;
    settings.sdsef_release.config.epochs = 50;
    for method in [MethodKind::SdsEf, MethodKind::SdsEfRelease] {
        // The flag turns on at its second poll, after the second epoch.
        let polls = std::sync::atomic::AtomicUsize::new(0);
        let stop = || polls.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1 >= 2;
        let err =
            run_method(&bench, method, Protocol::Reproduction, 0, &settings, &stop).unwrap_err();
        let message = format!("{err:#}");
        assert!(
            message.contains("interrupted after 2 of 50 training epochs (not saved)"),
            "{method:?}: {message}"
        );
    }
}

/// Ctrl-C stops `lasa-bench` with the count of saved and unrun jobs, not one "failed" per job:
/// the stopped ODE job saves nothing, the table lists it as not run, and the exit status is 130.
#[test]
fn ctrl_c_stops_lasa_bench_with_the_jobs_not_run() {
    let dir = scratch("bench-ctrlc");
    let mut args = tiny_bench_args("1000000");
    args.extend([
        "--methods",
        "ode,dmp",
        "--protocols",
        "reproduction",
        "--threads",
        "1",
    ]);
    let out = crate::interrupted_run(&args, &dir, std::time::Duration::from_millis(1000));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{err}");
    assert!(!err.contains("failed"), "{err}");
    let saved = std::fs::read_dir(dir.join("trials")).map_or(0, |d| d.count());
    assert!(
        !dir.join("trials/reproduction-ode-Line-seed0.json").exists(),
        "{err}"
    );
    let expected = format!(
        "interrupted: {saved} of 2 jobs have a saved trial, {} not run;",
        2 - saved
    );
    assert!(err.contains(&expected), "{err}");
    let table = std::fs::read_to_string(dir.join("table.md")).unwrap();
    assert!(table.contains("No saved trial"), "{table}");
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn a_trial_saved_before_a_key_existed_counts_as_what_ran_then() {
    // Saved on 2026-12-18 with the settings of then (one attempt, no path part), in results/compare3.
    let saved = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/pipeline/fixtures/trial-2026-12-18-reproduction-ode-Sshape-seed0.json");
    let then = TrainSettings {
        threads: 1,
        attempts: learn::settings::AttemptSettings {
            count: 1,
            select_by: AttemptSelection::Rollout,
            select_after: 0,
            ..learn::settings::AttemptSettings::default()
        },
        trajectory: learn::settings::TrajectorySettings {
            path_weight: 0.0,
            points_per_demo: 20,
            ..learn::settings::TrajectorySettings::default()
        },
        data: learn::settings::DataSettings {
            points_per_demo: 20,
            ..learn::settings::DataSettings::default()
        },
        monitor: learn::settings::MonitorSettings {
            criterion: MonitorKind::Rollout,
            ..learn::settings::MonitorSettings::default()
        },
        optimiser: learn::settings::OptimiserSettings {
            precision: learn::settings::PrecisionKind::F64,
            ..learn::settings::OptimiserSettings::default()
        },
        ..TrainSettings::default()
    };
    let key_with = |ode: TrainSettings| {
        let settings = CompareSettings { ode, ..tiny() };
        trial_key(MethodKind::Ode, &settings, Preprocessing::Project)
    };
    let trial = load_trial(&saved, &key_with(then.clone())).expect("the old key matches");
    assert_eq!((trial.shape.as_str(), trial.seed), ("Sshape", 0));
    // Any other path weight, or any other setting, is not what that trial ran with.
    for other in [
        TrainSettings {
            trajectory: learn::settings::TrajectorySettings {
                path_weight: 1.0,
                ..then.trajectory.clone()
            },
            ..then.clone()
        },
        TrainSettings {
            trajectory: learn::settings::TrajectorySettings {
                path_weight: 0.5,
                ..then.trajectory.clone()
            },
            ..then.clone()
        },
        TrainSettings {
            optimiser: learn::settings::OptimiserSettings {
                iterations: 1199,
                ..then.optimiser.clone()
            },
            ..then.clone()
        },
        // A key saved before `optimiser.precision` stands for f64, not today's default f32.
        TrainSettings {
            optimiser: learn::settings::OptimiserSettings {
                precision: learn::settings::PrecisionKind::F32,
                ..then.optimiser.clone()
            },
            ..then.clone()
        },
    ] {
        assert!(load_trial(&saved, &key_with(other)).is_none());
    }
}
