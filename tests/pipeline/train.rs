//! `train` writes every file; the metrics agree with the rollouts and with `eval`.

use approx::assert_relative_eq;
use serde_json::Value;

use crate::{TRAIN_ARGS, odemorph, run, scratch, trained};

fn read_rollouts(path: &std::path::Path) -> Vec<(usize, [f64; 2], [f64; 2])> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("demo,step,demo_x,demo_y,repro_x,repro_y")
    );
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            assert_eq!(f.len(), 6, "row {l}");
            let n = |i: usize| f[i].parse::<f64>().unwrap();
            (f[0].parse().unwrap(), [n(2), n(3)], [n(4), n(5)])
        })
        .collect()
}

#[test]
fn train_writes_every_file() {
    let dir = trained();
    for f in [
        "model.json",
        "config.toml",
        "metrics.json",
        "rollouts.csv",
        "field.png",
        "field.svg",
    ] {
        let meta = std::fs::metadata(dir.join(f)).unwrap_or_else(|_| panic!("{f} missing"));
        assert!(meta.len() > 0, "{f} is empty");
    }
    let png = std::fs::read(dir.join("field.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    let svg = std::fs::read_to_string(dir.join("field.svg")).unwrap();
    assert!(svg.contains("<svg") && svg.contains("demonstrations"));
    // The effective config records the flag overrides and reads back as a config file.
    let cfg = std::fs::read_to_string(dir.join("config.toml")).unwrap();
    assert!(
        cfg.contains("iterations = 5") && cfg.contains("seed = 3"),
        "{cfg}"
    );
    let again = learn::settings::TrainSettings::from_toml(&cfg).unwrap();
    assert_eq!((again.optimiser.iterations, again.attempts.count), (5, 1));
    // No temporary files are left behind.
    for e in std::fs::read_dir(dir).unwrap() {
        let name = e.unwrap().file_name().to_string_lossy().into_owned();
        assert!(!name.starts_with('.'), "leftover {name}");
    }
}

#[test]
fn metrics_equal_those_recomputed_from_rollouts() {
    let dir = trained();
    let metrics: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("metrics.json")).unwrap()).unwrap();
    let rows = read_rollouts(&dir.join("rollouts.csv"));
    let demos = rows.iter().map(|r| r.0).max().unwrap() + 1;
    assert_eq!(demos, 7);
    let per_demo = metrics["normalized"]["per_demo"].as_array().unwrap();
    let per_demo_mm = metrics["task"]["per_demo"].as_array().unwrap();
    assert_eq!(per_demo.len(), 7);
    let scale = metrics["scale"].as_f64().unwrap();
    let mut mean_mse = 0.0;
    for k in 0..demos {
        let demo: Vec<[f64; 2]> = rows.iter().filter(|r| r.0 == k).map(|r| r.1).collect();
        let repro: Vec<[f64; 2]> = rows.iter().filter(|r| r.0 == k).map(|r| r.2).collect();
        assert_eq!(demo.len(), 1000);
        let m = &per_demo[k];
        let get = |v: &Value, key: &str| v[key].as_f64().unwrap();
        let mse = eval_metrics::mse(&demo, &repro).unwrap();
        let sea = eval_metrics::swept_error_area(&demo, &repro).unwrap();
        let dtw = eval_metrics::dtw(&demo, &repro).unwrap().mean();
        let end = eval_metrics::endpoint_error(&demo, &repro).unwrap();
        assert_relative_eq!(get(m, "mse"), mse, max_relative = 1e-12);
        assert_relative_eq!(get(m, "sea"), sea, max_relative = 1e-12);
        assert_relative_eq!(get(m, "dtw"), dtw, max_relative = 1e-12);
        assert_relative_eq!(get(m, "endpoint_error"), end, max_relative = 1e-12);
        // Millimetres: squared scale for MSE and SEA, linear for distances.
        assert_relative_eq!(
            get(&per_demo_mm[k], "mse"),
            mse * scale * scale,
            max_relative = 1e-12
        );
        assert_relative_eq!(
            get(&per_demo_mm[k], "dtw"),
            dtw * scale,
            max_relative = 1e-12
        );
        // Each reproduction starts at its demonstration's start.
        assert_relative_eq!(demo[0][0], repro[0][0]);
        mean_mse += mse / demos as f64;
    }
    assert_relative_eq!(
        metrics["normalized"]["mean"]["mse"].as_f64().unwrap(),
        mean_mse,
        max_relative = 1e-12
    );
    // Five Adam steps do lower the loss; the one attempt is the one kept.
    let t = &metrics["training"];
    assert!(t["final_loss"].as_f64().unwrap() < t["initial_loss"].as_f64().unwrap());
    assert_eq!(t["kept_attempt"].as_u64(), Some(0), "{t}");
}

#[test]
fn eval_reproduces_the_training_metrics() {
    let dir = trained();
    let out = run(&[
        "eval",
        "--json",
        "--model",
        dir.join("model.json").to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let evaluated: Value = serde_json::from_slice(&out.stdout).unwrap();
    let trained: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(evaluated["shape"], "Sshape");
    assert_eq!(evaluated["normalized"], trained["normalized"]);
    assert_eq!(evaluated["task"], trained["task"]);
    assert_eq!(
        (evaluated["data"].as_str(), evaluated["unit"].as_str()),
        (Some("Sshape"), Some("mm"))
    );
    assert_eq!(evaluated["training_data"], true);
}

#[test]
fn same_seed_gives_the_same_model() {
    let dir = scratch("determinism");
    let out = odemorph()
        .args(TRAIN_ARGS)
        .args(["3", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let a = std::fs::read(dir.join("model.json")).unwrap();
    let b = std::fs::read(trained().join("model.json")).unwrap();
    assert!(a == b, "two runs with seed 3 wrote different models");
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn field_prints_json_and_vanishes_at_the_target() {
    let model = trained().join("model.json");
    let model = model.to_str().unwrap();
    let mut fs = Vec::new();
    for mode in ["variational", "tangent", "backward-jacobian", "autograd"] {
        let out = run(&["field", "--model", model, "--x", "0.3,-0.1", "--mode", mode]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v: Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(v["mode"], mode);
        let f: Vec<f64> = v["f"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        assert_eq!(f.len(), 2);
        fs.push(f);
    }
    // All push-forward modes agree to solver accuracy.
    for f in &fs[1..] {
        assert_relative_eq!(f[0], fs[0][0], max_relative = 1e-6, epsilon = 1e-9);
        assert_relative_eq!(f[1], fs[0][1], max_relative = 1e-6, epsilon = 1e-9);
    }
    let out = run(&["field", "--model", model, "--x", "0,0"]);
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    for c in v["f"].as_array().unwrap() {
        assert!(c.as_f64().unwrap().abs() < 1e-12, "f(x*) = {v}");
    }
}

#[test]
fn ctrl_c_stops_training_and_saves_the_best_model() {
    let dir = scratch("ctrlc");
    let out = crate::interrupted_run(
        &[
            "train",
            "--shape",
            "Line",
            "--iters",
            "100000",
            "--attempts",
            "1",
        ],
        &dir,
        std::time::Duration::from_millis(500),
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("interrupted after"), "{err}");
    let m: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(m["training"]["termination"], "interrupted");
    assert!(m["training"]["iterations_run"].as_u64().unwrap() < 100000);
    diffeo_ds::SavedModel::load(&dir.join("model.json")).unwrap();
    let _ = std::fs::remove_dir_all(dir);
}

/// A few steps of a tiny field on Line: the settings, and a closure that trains with
/// variations of them and returns the kept model's rollout MSE and area on the training
/// demonstrations with the index of the kept attempt.
fn quick_line_training() -> (
    learn::settings::TrainSettings,
    impl Fn(&learn::settings::TrainSettings) -> (f64, f64, usize),
) {
    use learn::pipeline::{ShapeSet, train_ds};
    use learn::settings::TrainSettings;
    let set = ShapeSet::load(lasa_data::Shape::Line).unwrap();
    let quick = TrainSettings::from_toml(
        "seed = 5\nthreads = 1\n\
         [network]\nlayers = 1\nwidth = 8\n\
         [system]\nsteps = 2\n\
         [optimiser]\niterations = 4\n\
         [monitor]\neval_every = 2\n\
         [data]\npoints_per_demo = 10\n\
         [attempts]\ncount = 1\nselect_by = \"rollout\"\n",
    )
    .unwrap();
    let sets = set.training_sets(&quick).unwrap();
    let scores = move |s: &TrainSettings| {
        let (ds, report) = train_ds(&sets, &[0.0, 0.0], s, |_, _| {
            std::ops::ControlFlow::Continue(())
        })
        .unwrap();
        (
            diffeo_ds::rollout_error(&ds, &sets.data).unwrap(),
            diffeo_ds::rollout_area(&ds, &sets.data).unwrap(),
            report.kept_attempt,
        )
    };
    (quick, scores)
}

/// The scores of single runs from the seeds that attempts 0, 1, 2 of `quick` use.
fn single_attempts(
    quick: &learn::settings::TrainSettings,
    scores: &impl Fn(&learn::settings::TrainSettings) -> (f64, f64, usize),
) -> Vec<(f64, f64, usize)> {
    (0..3)
        .map(|r| {
            scores(&learn::settings::TrainSettings {
                seed: quick.seed + 1_000_003 * r,
                ..quick.clone()
            })
        })
        .collect()
}

/// The index of the lowest of `values` (the first of equals).
fn argmin(values: impl Iterator<Item = f64>) -> usize {
    let v: Vec<f64> = values.collect();
    (0..v.len()).fold(0, |b, i| if v[i] < v[b] { i } else { b })
}

#[test]
fn a_collapsed_run_restarts_and_keeps_the_attempt_with_the_lowest_rollout_error() {
    use learn::settings::TrainSettings;
    let (quick, scores) = quick_line_training();
    let attempts = single_attempts(&quick, &scores);
    // A threshold nothing meets: every attempt counts as collapsed, so all three run.
    let always = TrainSettings {
        attempts: learn::settings::AttemptSettings {
            restarts: 2,
            collapse_fraction: 1e-12,
            ..quick.attempts.clone()
        },
        ..quick.clone()
    };
    let (kept, _, restarts) = scores(&always);
    let best_at = argmin(attempts.iter().map(|a| a.0));
    assert_eq!(
        kept.to_bits(),
        attempts[best_at].0.to_bits(),
        "{attempts:?}"
    );
    assert_eq!(restarts, best_at);
    // A threshold every run meets: no restart, the first attempt is kept.
    let never = TrainSettings {
        attempts: learn::settings::AttemptSettings {
            restarts: 2,
            collapse_fraction: 1e12,
            ..quick.attempts.clone()
        },
        ..quick.clone()
    };
    let (first, _, none) = scores(&never);
    assert_eq!((first.to_bits(), none), (attempts[0].0.to_bits(), 0));
}

#[test]
fn attempts_train_every_seed_and_keep_the_best_by_the_chosen_score() {
    use learn::settings::{AttemptSelection, TrainSettings};
    let (quick, scores) = quick_line_training();
    let singles = single_attempts(&quick, &scores);
    for (select_by, best_at) in [
        (
            AttemptSelection::Rollout,
            argmin(singles.iter().map(|a| a.0)),
        ),
        (
            AttemptSelection::RolloutArea,
            argmin(singles.iter().map(|a| a.1)),
        ),
    ] {
        let kept = scores(&TrainSettings {
            attempts: learn::settings::AttemptSettings {
                count: 3,
                select_by,
                // Sound runs: the collapse rule alone would stop after the first.
                collapse_fraction: 1e12,
                ..quick.attempts.clone()
            },
            ..quick.clone()
        });
        let want = singles[best_at];
        assert_eq!(
            (kept.0.to_bits(), kept.1.to_bits(), kept.2),
            (want.0.to_bits(), want.1.to_bits(), best_at),
            "{select_by:?}: {singles:?}"
        );
    }
}

#[test]
fn successive_halving_goes_on_with_the_best_prefix_and_keeps_its_single_run_bits() {
    use learn::settings::TrainSettings;
    let (quick, scores) = quick_line_training();
    let mut winners = Vec::new();
    // Several base seeds, so that some run goes on with an attempt other than the first.
    for seed in 5..10 {
        let full = TrainSettings {
            seed,
            optimiser: learn::settings::OptimiserSettings {
                iterations: 8,
                ..quick.optimiser.clone()
            },
            attempts: learn::settings::AttemptSettings {
                collapse_fraction: 1e12,
                ..quick.attempts.clone()
            },
            ..quick.clone()
        };
        // The prefix of 4 steps scores as a run of 4 steps does (a constant rate, an
        // evaluation at step 4), so the attempt that goes on is the best of those by swept
        // area.
        let prefixes = single_attempts(
            &TrainSettings {
                optimiser: learn::settings::OptimiserSettings {
                    iterations: 4,
                    ..full.optimiser.clone()
                },
                ..full.clone()
            },
            &scores,
        );
        let winner = argmin(prefixes.iter().map(|a| a.1));
        winners.push(winner);
        let alone = scores(&TrainSettings {
            seed: seed + 1_000_003 * winner as u64,
            ..full.clone()
        });
        for threads in [1, 2] {
            let halved = scores(&TrainSettings {
                threads,
                attempts: learn::settings::AttemptSettings {
                    count: 3,
                    select_after: 4,
                    select_by: learn::settings::AttemptSelection::RolloutArea,
                    ..full.attempts.clone()
                },
                ..full.clone()
            });
            assert_eq!(
                (halved.0.to_bits(), halved.1.to_bits(), halved.2),
                (alone.0.to_bits(), alone.1.to_bits(), winner),
                "seed {seed}, threads {threads}: prefixes {prefixes:?}"
            );
        }
    }
    assert!(winners.iter().any(|&w| w != 0), "{winners:?}");
}

#[test]
fn attempts_side_by_side_keep_the_bits_of_one_thread() {
    use learn::settings::TrainSettings;
    let (quick, scores) = quick_line_training();
    // Three attempts (two side by side, then one), and two attempts followed by a restart.
    for (attempts, restarts, collapse_fraction) in [(3, 0, 1e12), (2, 1, 1e-12)] {
        let with = |threads| {
            scores(&TrainSettings {
                threads,
                attempts: learn::settings::AttemptSettings {
                    count: attempts,
                    restarts,
                    collapse_fraction,
                    select_by: learn::settings::AttemptSelection::RolloutArea,
                    ..quick.attempts.clone()
                },
                ..quick.clone()
            })
        };
        let (one, two) = (with(1), with(2));
        assert_eq!(
            (one.0.to_bits(), one.1.to_bits(), one.2),
            (two.0.to_bits(), two.1.to_bits(), two.2),
            "attempts {attempts}, restarts {restarts}"
        );
    }
}

#[test]
fn a_stop_from_the_observer_ends_every_attempt_side_by_side() {
    use learn::pipeline::{ShapeSet, train_ds};
    use learn::settings::TrainSettings;
    use std::ops::ControlFlow;
    let (quick, _) = quick_line_training();
    // Many more steps than a stop needs, so that attempt 1 stays far from finishing them even
    // when a busy machine (the other tests run beside this one) holds attempt 0 back from its
    // third step.
    let settings = TrainSettings {
        threads: 2,
        attempts: learn::settings::AttemptSettings {
            count: 3,
            ..quick.attempts.clone()
        },
        optimiser: learn::settings::OptimiserSettings {
            iterations: 500,
            ..quick.optimiser.clone()
        },
        ..quick
    };
    let sets = ShapeSet::load(lasa_data::Shape::Line)
        .unwrap()
        .training_sets(&settings)
        .unwrap();
    let mut seen: Vec<(usize, usize)> = Vec::new();
    let (_, report) = train_ds(&sets, &[0.0, 0.0], &settings, |attempt, p| {
        seen.push((attempt, p.iteration));
        if attempt == 0 && p.iteration == 3 {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    })
    .unwrap();
    let of = |a: usize| -> Vec<usize> { seen.iter().filter(|s| s.0 == a).map(|s| s.1).collect() };
    // Attempt 0 stopped at its third step; attempt 1 ran beside it and stopped with it (its
    // steps are consecutive and far fewer than 500); attempt 2 never started.
    assert_eq!(of(0), [1, 2, 3], "{seen:?}");
    let second = of(1);
    assert!(
        second.len() < 500 && second.iter().copied().eq(1..=second.len()),
        "{seen:?}"
    );
    assert!(of(2).is_empty() && seen.iter().all(|s| s.0 < 3), "{seen:?}");
    assert_eq!(
        report.termination,
        diffeo_ds::TerminationReason::Interrupted
    );
}

#[test]
fn attempts_side_by_side_inside_rayon_jobs_finish_with_the_same_bits() {
    use learn::settings::TrainSettings;
    use rayon::prelude::*;
    let (quick, scores) = quick_line_training();
    let side_by_side = TrainSettings {
        threads: 2,
        attempts: learn::settings::AttemptSettings {
            count: 2,
            collapse_fraction: 1e12,
            ..quick.attempts.clone()
        },
        ..quick.clone()
    };
    let alone = scores(&TrainSettings {
        threads: 1,
        ..side_by_side.clone()
    });
    // One run per worker of the global pool, as `lasa-bench` runs its jobs: every worker is
    // busy with a run whose attempts need workers for their rollouts. Attempts on threads of
    // their own would wait for a free worker forever here.
    let runs: Vec<_> = (0..rayon::current_num_threads())
        .into_par_iter()
        .map(|_| scores(&side_by_side))
        .collect();
    for r in runs {
        assert_eq!(
            (r.0.to_bits(), r.1.to_bits(), r.2),
            (alone.0.to_bits(), alone.1.to_bits(), alone.2)
        );
    }
}
