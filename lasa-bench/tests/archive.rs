//! `Sweep::saved` reads the trials of a directory's `trials.tar.xz` in place.

use std::path::Path;

use clap::Parser;
use lasa_bench::compare::{Job, MethodRun, Trial};
use lasa_bench::sweep::{Sweep, SweepArgs};
use learn::pipeline::DemoMetrics;
use scratch::Scratch;

mod scratch;

#[derive(Parser)]
struct Cli {
    #[command(flatten)]
    sweep: SweepArgs,
}

/// A fresh, empty directory for one test, removed when it passes.
fn temp_dir(name: &str) -> Scratch {
    Scratch::new("archive", name)
}

/// The DMP sweep of two shapes × two seeds writing to `out`, reusing `reuse`.
fn sweep(out: &Path, reuse: &[&Path]) -> Sweep {
    let mut argv = vec![
        "lasa-bench".to_owned(),
        "--methods=dmp".into(),
        "--protocols=reproduction".into(),
        "--shapes=Sshape,Angle".into(),
        "--trials=2".into(),
        format!("--out={}", out.display()),
    ];
    for dir in reuse {
        argv.push(format!("--reuse-from={}", dir.display()));
    }
    Cli::parse_from(argv).sweep.sweep().unwrap()
}

/// A hand-made trial of `job` with `key`, told apart by its `fit_seconds`.
fn trial_json(job: &Job, key: &str, fit_seconds: f64) -> Vec<u8> {
    let m = DemoMetrics {
        mse: 1.0,
        sea: 2.0,
        dtw: 3.0,
        endpoint_error: 4.0,
    };
    let trial = Trial {
        protocol: job.protocol,
        method: job.method,
        shape: job.shape.name().into(),
        seed: job.seed,
        key: key.into(),
        run: MethodRun {
            eval_demos: vec![0],
            per_demo: vec![m],
            mean: m,
            fit_seconds,
            final_loss: None,
            nonfinite_at: None,
            restarts: 0,
            monitor_history: Vec::new(),
            repros: Vec::new(),
            model: None,
        },
    };
    serde_json::to_vec_pretty(&trial).unwrap()
}

/// Writes `dir/trials.tar.xz` with these members (path in the archive, contents).
fn write_archive(dir: &Path, members: &[(String, Vec<u8>)]) -> Vec<u8> {
    let mut builder = tar::Builder::new(Vec::new());
    for (path, contents) in members {
        let mut header = tar::Header::new_gnu();
        header.set_size(contents.len() as u64);
        header.set_mode(0o644);
        header.set_cksum();
        builder
            .append_data(&mut header, path, contents.as_slice())
            .unwrap();
    }
    let tar = builder.into_inner().unwrap();
    let mut xz = Vec::new();
    lzma_rs::xz_compress(&mut tar.as_slice(), &mut xz).unwrap();
    std::fs::write(dir.join("trials.tar.xz"), &xz).unwrap();
    xz
}

fn member(job: &Job, json: Vec<u8>) -> (String, Vec<u8>) {
    (format!("trials/{}.json", job.name()), json)
}

fn fit_seconds(sweep: &Sweep, job: &Job) -> Option<f64> {
    sweep.saved(job).unwrap().map(|t| t.run.fit_seconds)
}

#[test]
fn trials_are_read_from_the_archive_with_their_key() {
    let run = temp_dir("key");
    let out = temp_dir("key-out");
    let s = sweep(&out, &[&run]);
    let jobs = s.jobs();
    assert_eq!(jobs.len(), 4);
    let (right, wrong, elsewhere, absent) = (&jobs[0], &jobs[1], &jobs[2], &jobs[3]);
    let key = s.trial_key(right);
    write_archive(
        &run,
        &[
            (
                "trials".into(),
                Vec::new(), // a file named like the directory: not a trial
            ),
            member(right, trial_json(right, &key, 1.5)),
            member(wrong, trial_json(wrong, "other settings", 2.5)),
            // Not under trials/: ignored.
            (
                format!("old/{}.json", elsewhere.name()),
                trial_json(elsewhere, &key, 3.5),
            ),
            ("config.toml".into(), b"# not a trial".to_vec()),
        ],
    );
    s.read_archives().unwrap();
    assert_eq!(fit_seconds(&s, right), Some(1.5));
    assert_eq!(fit_seconds(&s, wrong), None);
    assert_eq!(fit_seconds(&s, elsewhere), None);
    assert_eq!(fit_seconds(&s, absent), None);

    // The output directory's own archive is read too (`--resume` in a run of `results/`).
    let own = sweep(&run, &[]);
    assert_eq!(fit_seconds(&own, right), Some(1.5));

    // Each archive is read once: the sweep (and its clones) keeps what it read.
    let clone = s.clone();
    std::fs::remove_file(run.join("trials.tar.xz")).unwrap();
    assert_eq!(fit_seconds(&clone, right), Some(1.5));
    assert_eq!(fit_seconds(&sweep(&out, &[&run]), right), None);
}

#[test]
fn a_file_in_trials_comes_before_the_archive() {
    let run = temp_dir("prec");
    let out = temp_dir("prec-out");
    let s = sweep(&out, &[&run]);
    let jobs = s.jobs();
    let key = s.trial_key(&jobs[0]);
    write_archive(
        &run,
        &jobs
            .iter()
            .map(|j| member(j, trial_json(j, &key, 1.0)))
            .collect::<Vec<_>>(),
    );
    std::fs::create_dir_all(run.join("trials")).unwrap();
    let file = |job: &Job, json| {
        std::fs::write(
            run.join("trials").join(format!("{}.json", job.name())),
            json,
        )
        .unwrap();
    };
    file(&jobs[0], trial_json(&jobs[0], &key, 2.0));
    // A file of other settings hides the archive's member too: the file is the newer.
    file(&jobs[1], trial_json(&jobs[1], "other settings", 2.0));
    assert_eq!(fit_seconds(&s, &jobs[0]), Some(2.0));
    assert_eq!(fit_seconds(&s, &jobs[1]), None);
    assert_eq!(fit_seconds(&s, &jobs[2]), Some(1.0));

    // The output directory comes before the reuse directories, file or archive.
    write_archive(&out, &[member(&jobs[2], trial_json(&jobs[2], &key, 3.0))]);
    let s = sweep(&out, &[&run]);
    assert_eq!(fit_seconds(&s, &jobs[2]), Some(3.0));
    assert_eq!(fit_seconds(&s, &jobs[3]), Some(1.0));
}

#[test]
fn an_unreadable_archive_is_an_error() {
    let run = temp_dir("bad");
    let out = temp_dir("bad-out");
    let s = sweep(&out, &[&run]);
    let jobs = s.jobs();
    let key = s.trial_key(&jobs[0]);
    let xz = write_archive(
        &run,
        &jobs
            .iter()
            .map(|j| member(j, trial_json(j, &key, 1.0)))
            .collect::<Vec<_>>(),
    );
    let archive = run.join("trials.tar.xz");
    let bad_contents = [xz[..xz.len() / 2].to_vec(), b"not xz at all".to_vec()];
    for bad in bad_contents {
        std::fs::write(&archive, bad).unwrap();
        let s = sweep(&out, &[&run]);
        let e = s.saved(&jobs[0]).unwrap_err();
        let message = format!("{e:#}");
        assert!(message.contains("trials.tar.xz"), "{message}");
        // The same error every time, and from read_archives.
        assert_eq!(format!("{:#}", s.saved(&jobs[1]).unwrap_err()), message);
        assert_eq!(format!("{:#}", s.read_archives().unwrap_err()), message);
    }
    // An archive is not consulted for a trial found before it: here in the output directory.
    std::fs::create_dir_all(out.join("trials")).unwrap();
    std::fs::write(
        out.join("trials").join(format!("{}.json", jobs[0].name())),
        trial_json(&jobs[0], &key, 4.0),
    )
    .unwrap();
    assert_eq!(fit_seconds(&sweep(&out, &[&run]), &jobs[0]), Some(4.0));

    // A valid xz file that does not hold a tar archive.
    let mut xz = Vec::new();
    lzma_rs::xz_compress(&mut &[7u8; 700][..], &mut xz).unwrap();
    std::fs::write(&archive, xz).unwrap();
    let e = sweep(&out, &[&run]).saved(&jobs[1]).unwrap_err();
    assert!(format!("{e:#}").contains("tar"), "{e:#}");
}

/// The sweep of a saved run's command (its `--out` the run's directory), with `extra` flags.
fn sweep_of_command(dir: &Path, command: &str, extra: &[&str]) -> Sweep {
    let (_, flags) = command.split_once("lasa-bench ").unwrap();
    let mut argv = vec!["lasa-bench".to_owned()];
    let mut words = flags.split_whitespace();
    while let Some(word) = words.next() {
        if word == "--out" {
            words.next();
        } else {
            argv.push(word.to_owned());
        }
    }
    argv.push(format!("--out={}", dir.display()));
    argv.extend(extra.iter().map(|s| s.to_string()));
    Cli::parse_from(argv).sweep.sweep().unwrap()
}

/// The ODE keys of every run in `results/` (flat TOML saved before the settings had sections,
/// or sectioned) read as settings and match the key of the settings its command gives today
/// (for a flat key, a sectioned key of another text), and `--resume` finds its trials in its
/// archive; one setting more does not. The runs of a directory of several
/// (`results/reproduction`) find theirs in its archive too.
#[test]
fn the_saved_runs_keys_read_as_the_settings_of_their_commands() {
    use lasa_bench::compare::{MethodKind, same_settings, saved_ode_settings};
    let results = Path::new(env!("CARGO_MANIFEST_DIR")).join("../results");
    let (mut runs, mut flat_keys) = (0, 0);
    for entry in std::fs::read_dir(&results).unwrap() {
        let dir = entry.unwrap().path();
        let Ok(text) = std::fs::read_to_string(dir.join("manifest.json")) else {
            continue;
        };
        let manifest: serde_json::Value = serde_json::from_str(&text).unwrap();
        let no_keys = Vec::new();
        let of_dir = match manifest["settings_keys"]["Ode"].as_array() {
            Some(keys) => vec![(dir.clone(), manifest["command"].clone(), keys)],
            None => match manifest["runs"].as_object() {
                Some(several) => several
                    .iter()
                    .map(|(name, run)| (dir.join(name), run["command"].clone(), &no_keys))
                    .collect(),
                None => continue,
            },
        };
        for (dir, command, keys) in of_dir {
            let command = command.as_str().unwrap();
            let sweep = sweep_of_command(&dir, command, &[]);
            let job = *sweep
                .jobs()
                .iter()
                .find(|j| j.method == MethodKind::Ode)
                .unwrap();
            let key = sweep.trial_key(&job);
            let changed = sweep_of_command(&dir, command, &["--grad-clip=9.5"]);
            for saved in keys {
                let saved = saved.as_str().unwrap();
                let (_, own) = saved.split_once("; ").unwrap();
                let then = saved_ode_settings(own).unwrap();
                assert_eq!(then.optimiser.iterations, 1200, "{}", dir.display());
                flat_keys += usize::from(saved != key);
                assert!(
                    same_settings(MethodKind::Ode, saved, &key),
                    "{}: {command}\n{saved}\n{key}",
                    dir.display()
                );
                assert!(!same_settings(
                    MethodKind::Ode,
                    saved,
                    &changed.trial_key(&job)
                ));
            }
            let trial = sweep.saved(&job).unwrap();
            assert!(trial.is_some(), "{}: {}", dir.display(), job.name());
            assert!(changed.saved(&job).unwrap().is_none());
            runs += 1;
        }
    }
    assert!(runs >= 14, "{runs}");
    // The flat keys saved before sections match sectioned keys of another text.
    assert!(flat_keys >= 5, "{flat_keys}");
}
