//! The training settings: the file and the flags read the same names, the named settings save
//! as they were read, later options override, and the config follows them.

use clap::Parser;

use anyhow::Result;
use clap::ValueEnum;
use diffeo_ds::neural_field::{Activation, Architecture};
use diffeo_ds::ode_solvers::Method;
use diffeo_ds::{LrSchedule, Minibatch, Monitor};
use learn::names::ByName;
use learn::settings::*;

#[derive(Parser)]
struct Cli {
    #[command(flatten)]
    flags: TrainFlags,
}

fn flags(args: &[&str]) -> Result<TrainSettings> {
    let cli = Cli::try_parse_from(std::iter::once("t").chain(args.iter().copied()))?;
    cli.flags.resolve()
}

/// The file and the flags take the same names through the same parser, with the same
/// message for an unknown one.
#[test]
fn named_settings_parse_alike_from_the_file_and_the_flags() {
    let file = TrainSettings::from_toml(
        "architecture = \"FC\"\nsampling = \"fixed\"\nschedule = \"cosine\"\nmonitor = \"loss\"",
    )
    .unwrap();
    let flag = flags(&[
        "--architecture",
        "fc",
        "--sampling",
        "fixed",
        "--schedule",
        "cosine",
        "--monitor",
        "loss",
    ])
    .unwrap();
    for s in [&file, &flag] {
        assert!(matches!(s.network_architecture(), Architecture::Mlp { .. }));
        assert_eq!(s.architecture, ArchitectureKind::Mlp);
        assert_eq!(s.sampling, Sampling::Fixed);
        assert_eq!(s.schedule, Schedule::Cosine);
        assert_eq!(s.monitor, MonitorKind::Loss);
        // Either is saved under the canonical name.
        assert!(s.to_toml().contains("architecture = \"mlp\"\n"));
    }
    let valid = "unknown sampling `random`; valid: stratified, fixed";
    let err = TrainSettings::from_toml("sampling = \"random\"").unwrap_err();
    assert!(format!("{err:#}").contains(valid), "{err:#}");
    let err = flags(&["--sampling", "random"]).err().unwrap();
    assert!(err.to_string().contains(valid), "{err}");
}

#[test]
fn the_train_config_follows_the_named_settings() {
    let s = TrainSettings {
        sampling: Sampling::Fixed,
        batch_size: 16,
        schedule: Schedule::Constant,
        monitor: MonitorKind::Rollout,
        ..TrainSettings::default()
    };
    let c = s.train_config();
    assert!(matches!(c.minibatch, Minibatch::Shuffled { size: 16 }));
    assert!(matches!(c.schedule, LrSchedule::Constant));
    assert!(matches!(c.monitor, Monitor::Rollout));
    let c = TrainSettings {
        sampling: Sampling::Stratified,
        schedule: Schedule::Cosine,
        monitor: MonitorKind::Loss,
        ..s
    }
    .train_config();
    assert!(matches!(
        c.minibatch,
        Minibatch::Stratified { per_demo: 20 }
    ));
    assert!(matches!(c.schedule, LrSchedule::Cosine { .. }));
    assert!(matches!(
        c.monitor,
        Monitor::Loss {
            points_per_demo: Some(MONITOR_POINTS_PER_DEMO)
        }
    ));
}

/// Options added after results were saved stay out of the saved file at the values that
/// earlier runs had (off, or one attempt compared by rollout MSE), and a file without them
/// means those values, so the trial keys and config files of earlier runs still match;
/// set, they reach the training config.
#[test]
fn later_options_keep_the_saved_file_and_reach_the_config() {
    let default = TrainSettings::default();
    let text = toml::to_string(&default).unwrap();
    for key in ["trajectory_window", "latent_gain", "average"] {
        assert!(!text.contains(key), "{key} in\n{text}");
    }
    // Three attempts by swept area are the default, so the saved file names them ...
    assert!(text.contains("attempts = 3") && text.contains("select_by = \"rollout-area\""));
    // ... and a file without the keys, as every file saved before they existed, means one
    // attempt by rollout MSE, as it did then.
    let earlier: String = text
        .lines()
        .filter(|l| !l.starts_with("attempts") && !l.starts_with("select_by"))
        .map(|l| format!("{l}\n"))
        .collect();
    let old = TrainSettings::from_toml(&earlier).unwrap();
    assert_eq!(
        (old.attempts, old.select_by),
        (1, AttemptSelection::Rollout)
    );
    let single = TrainSettings {
        attempts: 1,
        select_by: AttemptSelection::Rollout,
        ..default
    };
    assert_eq!(toml::to_string(&single).unwrap(), earlier);
    let s = flags(&[
        "--trajectory-window",
        "5",
        "--trajectory-path-weight",
        "0.5",
        "--latent-gain",
        "2",
        "--average",
        "0.99",
        "--monitor",
        "rollout-area",
        "--attempts",
        "2",
        "--select-by",
        "rollout-area",
    ])
    .unwrap();
    assert_eq!(
        (s.attempts, s.select_by),
        (2, AttemptSelection::RolloutArea)
    );
    let c = s.train_config();
    let t = c.trajectory.unwrap();
    assert_eq!((t.window, t.path_weight), (5, 0.5));
    assert_eq!(c.average, Some(0.99));
    assert!(matches!(c.monitor, Monitor::RolloutArea));
    assert_eq!(
        s.build_ds(&[0.0, 0.0]).unwrap().latent().gain(),
        [2.0, 0.0, 0.0, 2.0]
    );
    assert_eq!(
        TrainSettings::from_toml(&toml::to_string(&s).unwrap()).unwrap(),
        s
    );
    // The path part, on by default, is saved even when off.
    let off = flags(&["--trajectory-path-weight", "0"]).unwrap();
    assert_eq!(
        TrainSettings::from_toml(&toml::to_string(&off).unwrap()).unwrap(),
        off
    );
    for bad in [
        &["--average", "1"][..],
        &["--latent-gain", "0"],
        &["--trajectory-path-weight", "-1"],
        &["--attempts", "0"],
        &["--select-by", "loss"],
    ] {
        assert!(flags(bad).is_err(), "{bad:?}");
    }
}

/// `key = "name"` for every name of `T`: it reads as the value and saves as the same line.
fn every_name_saves_as_read<T: ByName + PartialEq + std::fmt::Debug>(
    key: &str,
    values: &[T],
    get: fn(&TrainSettings) -> &T,
) {
    for value in values {
        let line = format!("{key} = \"{}\"", value.canonical_name());
        let s = TrainSettings::from_toml(&line).unwrap();
        assert_eq!(get(&s), value, "{line}");
        let saved = s.to_toml();
        let omitted = key == "select_by" && line.ends_with("\"rollout\"");
        assert_eq!(
            saved.lines().any(|l| l == line),
            !omitted,
            "{line} in\n{saved}"
        );
        assert_eq!(TrainSettings::from_toml(&saved).unwrap(), s);
    }
}

#[test]
fn every_named_setting_saves_under_the_name_it_was_read_by() {
    every_name_saves_as_read("architecture", ArchitectureKind::value_variants(), |s| {
        &s.architecture
    });
    every_name_saves_as_read("activation", &Activation::ALL, |s| &s.activation);
    every_name_saves_as_read("method", &Method::ALL, |s| &s.method);
    every_name_saves_as_read("sampling", Sampling::value_variants(), |s| &s.sampling);
    every_name_saves_as_read("schedule", Schedule::value_variants(), |s| &s.schedule);
    every_name_saves_as_read("monitor", MonitorKind::value_variants(), |s| &s.monitor);
    every_name_saves_as_read("select_by", AttemptSelection::value_variants(), |s| {
        &s.select_by
    });
}

/// The aliases and spellings the flags take read from the file (and from the Python
/// package's overrides) as their values, which save under the canonical names.
#[test]
fn aliases_read_as_their_values_and_save_under_the_canonical_names() {
    for (given, saved) in [
        ("architecture = \"fc\"", "architecture = \"mlp\""),
        (
            "architecture = \"resnet_ln\"",
            "architecture = \"resnet-ln\"",
        ),
        (
            "architecture = \" ResNet-LN\"",
            "architecture = \"resnet-ln\"",
        ),
        ("activation = \"silu\"", "activation = \"swish\""),
        ("activation = \"Tanh\"", "activation = \"tanh\""),
        ("method = \"rk4-38\"", "method = \"rk4\""),
        ("method = \"RK4_classic\"", "method = \"rk4-classic\""),
        ("method = \"adaptive_heun\"", "method = \"adaptive-heun\""),
        ("monitor = \"Rollout-Area\"", "monitor = \"rollout-area\""),
        (
            "select_by = \"ROLLOUT-AREA\"",
            "select_by = \"rollout-area\"",
        ),
    ] {
        let text = TrainSettings::from_toml(given).unwrap().to_toml();
        assert!(text.lines().any(|l| l == saved), "{given}: {text}");
    }
    let mut overrides = serde_json::Map::new();
    for (key, name) in [
        ("monitor", "rollout"),
        ("select_by", "rollout"),
        ("method", "rk4-38"),
        ("activation", "silu"),
        ("architecture", "fc"),
        ("sampling", "fixed"),
        ("schedule", "cosine"),
    ] {
        overrides.insert(key.into(), name.into());
    }
    let s = TrainSettings::with_overrides(overrides).unwrap();
    assert_eq!(
        (s.monitor, s.select_by, s.method, s.activation),
        (
            MonitorKind::Rollout,
            AttemptSelection::Rollout,
            Method::Rk4,
            Activation::Swish
        )
    );
    assert_eq!(
        (s.architecture, s.sampling, s.schedule),
        (ArchitectureKind::Mlp, Sampling::Fixed, Schedule::Cosine)
    );
    let flag = flags(&["--activation", "silu", "--method", "rk4-38"]).unwrap();
    assert_eq!(
        (flag.activation, flag.method),
        (Activation::Swish, Method::Rk4)
    );
}

/// An unknown name in the file, in the overrides or in a flag is an error that names the
/// key (the kind of the name) and the valid names; in the file, with its line.
#[test]
fn an_unknown_name_says_which_key_and_what_is_valid() {
    for (key, valid) in [
        ("architecture", "valid: mlp, resnet, resnet-ln"),
        (
            "activation",
            "valid: tanh, softplus, sigmoid, elu, sin, swish (or silu)",
        ),
        (
            "method",
            "valid methods: euler, midpoint, heun2, heun3, rk4 (or rk4-38)",
        ),
        ("sampling", "valid: stratified, fixed"),
        ("schedule", "valid: constant, cosine"),
        ("monitor", "valid: rollout, rollout-area, solution, loss"),
        ("select_by", "valid: rollout, rollout-area"),
    ] {
        let unknown = format!("unknown {key} `bogus`; {valid}");
        let err =
            TrainSettings::from_toml(&format!("iterations = 3\n{key} = \"bogus\"")).unwrap_err();
        let err = format!("{err:#}");
        assert!(
            err.starts_with("line 2: ") && err.contains(&unknown),
            "{err}"
        );
        let mut overrides = serde_json::Map::new();
        overrides.insert(key.into(), "bogus".into());
        let err = TrainSettings::with_overrides(overrides).unwrap_err();
        assert!(err.to_string().contains(&unknown), "{err}");
        let err = TrainSettings::from_toml(&format!("{key} = 3")).unwrap_err();
        assert!(
            format!("{err:#}").contains("invalid type: integer `3`, expected a string"),
            "{err:#}"
        );
        let flag = format!("--{}", key.replace('_', "-"));
        let err = flags(&[&flag, "bogus"]).err().unwrap();
        assert!(err.to_string().contains(&unknown), "{err}");
    }
}
