//! The training settings: sectioned files and the flat files saved before sections read as the
//! same settings, the file, the flags and the Python keywords set a setting through one path,
//! unknown keys and names say what is valid, and the training config follows the settings.

use clap::Parser;

use anyhow::Result;
use clap::ValueEnum;
use diffeo_ds::neural_field::{Activation, Architecture};
use diffeo_ds::ode_solvers::Method;
use diffeo_ds::{LrSchedule, Minibatch, Monitor};
use learn::names::ByName;
use learn::settings::*;
use serde_json::{Value, json};

#[derive(Parser)]
struct Cli {
    #[command(flatten)]
    flags: TrainFlags,
}

fn flags(args: &[&str]) -> Result<TrainSettings> {
    let cli = Cli::try_parse_from(std::iter::once("t").chain(args.iter().copied()))?;
    cli.flags.resolve()
}

/// The defaults with `settings` given as the Python package's keywords are.
fn keywords(settings: &[(&str, Value)]) -> Result<TrainSettings> {
    let mut overrides = Overrides::default();
    for (key, value) in settings {
        overrides.set(key, value.clone(), Origin::Keyword)?;
    }
    TrainSettings::default().overridden(&overrides)
}

/// `results/path-1/config.toml` as `lasa-bench` saved it before the settings had sections
/// (its header comments left out).
const FLAT_FILE: &str = "architecture = \"mlp\"\nlayers = 3\nwidth = 64\nactivation = \"tanh\"\n\
method = \"rk4\"\nsteps = 10\niterations = 1200\nlearning_rate = 0.001\nfinal_lr_fraction = 0.05\n\
sampling = \"stratified\"\npoints_per_demo = 20\nbatch_size = 0\nschedule = \"constant\"\n\
monitor = \"rollout\"\nbudget_seconds = 0.0\nthreads = 1\ngrad_clip = 10.0\nweight_decay = 0.0\n\
eval_every = 100\nzero_init = false\npinned = true\ntrajectory_weight = 1.0\n\
trajectory_points_per_demo = 20\ntrajectory_path_weight = 1.0\nrestarts = 0\n\
collapse_fraction = 0.1\nseed = 0\n";

/// The same settings as the sectioned file saves them.
const SECTIONED_FILE: &str = "seed = 0\nthreads = 1\n\n\
[network]\narchitecture = \"mlp\"\nlayers = 3\nwidth = 64\nactivation = \"tanh\"\n\
zero_init = false\nspeed_layers = 0\nspeed_width = 32\n\n\
[system]\nmethod = \"rk4\"\nsteps = 10\npinned = true\nlatent_gain = 1.0\n\n\
[data]\nsampling = \"stratified\"\npoints_per_demo = 20\nbatch_size = 0\n\n\
[optimiser]\niterations = 1200\nlearning_rate = 0.001\nschedule = \"constant\"\n\
final_lr_fraction = 0.05\ngrad_clip = 10.0\nweight_decay = 0.0\naverage = 0.0\n\
budget_seconds = 0.0\nprecision = \"f64\"\n\n\
[trajectory]\nweight = 1.0\npoints_per_demo = 20\nwindow = 0\npath_weight = 1.0\n\n\
[monitor]\ncriterion = \"rollout\"\neval_every = 100\n\n\
[attempts]\ncount = 1\nselect_by = \"rollout\"\nselect_after = 0\nrestarts = 0\n\
collapse_fraction = 0.1\n";

/// Every setting away from its default (and valid together): `optimiser.precision` is f64, as
/// the learned speed needs ([`precision_f32_is_a_setting_that_refuses_a_learned_speed`]).
fn all_changed() -> TrainSettings {
    TrainSettings::from_toml(
        "seed = 7\nthreads = 3\n\
         [network]\narchitecture = \"resnet-ln\"\nlayers = 2\nwidth = 16\nactivation = \"elu\"\n\
         zero_init = true\nspeed_layers = 2\nspeed_width = 8\n\
         [system]\nmethod = \"midpoint\"\nsteps = 4\npinned = false\nlatent_gain = 2.5\n\
         [data]\nsampling = \"fixed\"\npoints_per_demo = 50\nbatch_size = 16\n\
         [optimiser]\niterations = 30\nlearning_rate = 0.02\nschedule = \"cosine\"\n\
         final_lr_fraction = 0.5\ngrad_clip = 1.0\nweight_decay = 1e-4\naverage = 0.9\n\
         budget_seconds = 60.0\nprecision = \"f64\"\n\
         [trajectory]\nweight = 0.5\npoints_per_demo = 7\nwindow = 3\npath_weight = 0.25\n\
         [monitor]\ncriterion = \"loss\"\neval_every = 5\n\
         [attempts]\ncount = 3\nselect_by = \"rollout\"\nselect_after = 10\nrestarts = 1\n\
         collapse_fraction = 0.3\n",
    )
    .unwrap()
}

/// The flat file of `s`: every key of its sectioned file under its flat name.
fn flat_of(s: &TrainSettings) -> String {
    let mut section = String::new();
    let mut out = String::new();
    for line in s.to_toml().lines().filter(|l| !l.is_empty()) {
        if let Some(name) = line.strip_prefix('[').and_then(|l| l.strip_suffix(']')) {
            section = format!("{name}.");
            continue;
        }
        let (field, value) = line.split_once(" = ").unwrap();
        let key = format!("{section}{field}");
        let flat = FLAT_NAMES.iter().find(|(k, _)| *k == key).unwrap().1;
        out.push_str(&format!("{flat} = {value}\n"));
    }
    out
}

#[test]
fn an_old_flat_file_and_the_new_sectioned_file_give_equal_settings() {
    let flat = TrainSettings::from_toml(FLAT_FILE).unwrap();
    let sectioned = TrainSettings::from_toml(SECTIONED_FILE).unwrap();
    assert_eq!(flat, sectioned);
    // The flat file saves as the sectioned one, which reads back as the same settings.
    assert_eq!(flat.to_toml(), SECTIONED_FILE);
    // Every flat name reads as its setting: all of them away from their defaults.
    let changed = all_changed();
    assert_eq!(
        TrainSettings::from_toml(&flat_of(&changed)).unwrap(),
        changed
    );
}

#[test]
fn settings_round_trip_through_the_saved_file() {
    for s in [
        TrainSettings::default(),
        all_changed(),
        TrainSettings::flat_file_defaults(),
    ] {
        let text = s.to_toml();
        assert_eq!(TrainSettings::from_toml(&text).unwrap(), s, "{text}");
    }
    // Sections in the order of the keys, every key written.
    let text = TrainSettings::default().to_toml();
    let headers: Vec<&str> = text.lines().filter(|l| l.starts_with('[')).collect();
    let sections: Vec<String> = section_names().iter().map(|s| format!("[{s}]")).collect();
    assert_eq!(headers, sections);
    let written = text.lines().filter(|l| l.contains(" = ")).count();
    assert_eq!(written, keys().count());
}

/// The keys are the serialised fields, each with one flat name of its own; the flags set keys.
#[test]
fn every_key_has_one_flat_name_and_every_flag_names_a_key() {
    let tree = serde_json::to_value(TrainSettings::default()).unwrap();
    let mut serialised = Vec::new();
    for (name, value) in tree.as_object().unwrap() {
        match value.as_object() {
            Some(section) => serialised.extend(section.keys().map(|f| format!("{name}.{f}"))),
            None => serialised.push(name.clone()),
        }
    }
    let mut listed: Vec<String> = keys().map(str::to_owned).collect();
    listed.sort();
    serialised.sort();
    assert_eq!(listed, serialised);
    for (i, (key, flat)) in FLAT_NAMES.iter().enumerate() {
        assert_eq!(resolve(flat).unwrap(), *key);
        assert_eq!(resolve(key).unwrap(), *key);
        assert!(FLAT_NAMES[..i].iter().all(|(k, f)| k != key && f != flat));
    }
    for (i, f) in FLAGS.iter().enumerate() {
        assert_eq!(resolve(f.key).unwrap(), f.key, "--{}", f.long);
        assert!(
            FLAGS[..i]
                .iter()
                .all(|g| g.key != f.key && g.long != f.long)
        );
    }
}

/// Keys a flat file leaves out mean what they meant when it was saved: one attempt compared by
/// rollout MSE, f64, the rollout monitor; a sectioned file leaving them out means today's
/// defaults.
#[test]
fn keys_left_out_mean_what_they_meant_when_the_file_was_saved() {
    let flat = TrainSettings::from_toml("iterations = 500\n").unwrap();
    assert_eq!(
        (flat.attempts.count, flat.attempts.select_by),
        (1, AttemptSelection::Rollout)
    );
    assert_eq!(flat.optimiser.precision, PrecisionKind::F64);
    assert_eq!(flat.monitor.criterion, MonitorKind::Rollout);
    assert_eq!(flat.trajectory.path_weight.to_bits(), 1.0f64.to_bits());
    let sectioned = TrainSettings::from_toml("[optimiser]\niterations = 500\n").unwrap();
    assert_eq!(sectioned.attempts, AttemptSettings::default());
    assert_eq!(sectioned.optimiser.precision, PrecisionKind::F32);
    assert_eq!(sectioned.monitor, MonitorSettings::default());
    let mut now = flat.clone();
    now.attempts = AttemptSettings::default();
    now.optimiser.precision = PrecisionKind::F32;
    now.monitor = MonitorSettings::default();
    assert_eq!(now, sectioned);
    // `seed` and `threads` alone (and nothing) are the sectioned form.
    assert_eq!(
        TrainSettings::from_toml("seed = 4\n").unwrap(),
        TrainSettings {
            seed: 4,
            ..TrainSettings::default()
        }
    );
    assert_eq!(
        TrainSettings::from_toml("").unwrap(),
        TrainSettings::default()
    );
}

#[test]
fn an_unknown_key_is_an_error_naming_the_valid_keys() {
    let message = |text: &str| format!("{:#}", TrainSettings::from_toml(text).unwrap_err());
    // Flat: the flat names.
    let err = message("iterations = 3\nlerning_rate = 0.1\n");
    assert!(
        err.starts_with(
            "line 2: unknown setting `lerning_rate`; valid: seed, threads, \
             architecture, layers"
        ) && err.contains("learning_rate")
            && err.contains("collapse_fraction"),
        "{err}"
    );
    // In a section: that section's keys.
    let err = message("[optimiser]\niterations = 3\nlerning_rate = 0.1\n");
    assert_eq!(
        err,
        "line 3: unknown setting `optimiser.lerning_rate`; valid in [optimiser]: iterations, \
         learning_rate, schedule, final_lr_fraction, grad_clip, weight_decay, average, \
         budget_seconds, precision"
    );
    // An unknown section, a section given as a value.
    let err = message("[optimizer]\niterations = 3\n");
    assert!(
        err.contains(
            "unknown section `optimizer` of `optimizer.iterations`; valid: network, system, \
             data, optimiser, trajectory, monitor, attempts"
        ),
        "{err}"
    );
    assert!(message("network = 3\n").contains("`network` is a section"));
    // The flat names of old files and sections in one file.
    let err = message("iterations = 3\n[network]\nlayers = 2\n");
    assert!(
        err.contains("`iterations` is a flat name") && err.contains("in [optimiser]"),
        "{err}"
    );
    // Dotted and flat keywords and `--set` take the same keys.
    for bad in ["optimiser.lerning_rate", "lerning_rate"] {
        let err = keywords(&[(bad, json!(0.1))]).unwrap_err().to_string();
        assert!(
            err.contains(&format!("unknown setting `{bad}`; valid")),
            "{err}"
        );
        let set = format!("{bad}=0.1");
        let err = flags(&["--set", &set]).err().unwrap().to_string();
        assert!(
            err.contains(&format!("unknown setting `{bad}`; valid")),
            "{err}"
        );
    }
    // One setting given twice, by its flat name and its key.
    let err = keywords(&[
        ("learning_rate", json!(0.1)),
        ("optimiser.learning_rate", json!(0.2)),
    ])
    .unwrap_err();
    assert!(
        err.to_string()
            .contains("sets optimiser.learning_rate, which `learning_rate`")
    );
}

/// Every flag with a value other than the default, with the flags some need beside them.
const FLAG_VALUES: [&[(&str, &str)]; 32] = [
    &[("iters", "7")],
    &[("lr", "0.01")],
    &[("layers", "2")],
    &[("width", "16")],
    &[("activation", "silu")],
    &[("architecture", "resnet_ln")],
    &[("method", "rk4-classic")],
    &[("steps", "4")],
    &[("points-per-demo", "30")],
    &[("batch-size", "8")],
    &[("seed", "9")],
    &[("sampling", "fixed")],
    &[("schedule", "cosine")],
    &[("monitor", "loss")],
    &[("budget", "2m")],
    &[("threads", "1")],
    &[("grad-clip", "0")],
    &[("eval-every", "5")],
    &[("pinned", "false")],
    &[("trajectory-weight", "0.5")],
    &[("trajectory-points", "7")],
    &[("trajectory-window", "3")],
    &[("trajectory-path-weight", "0.25")],
    &[("latent-gain", "2")],
    &[("average", "0.9")],
    &[("restarts", "2")],
    &[("attempts", "3")],
    &[("select-by", "rollout")],
    &[("select-after", "5")],
    &[
        ("speed-layers", "1"),
        ("trajectory-weight", "0"),
        ("precision", "f64"),
        ("monitor", "rollout"),
    ],
    &[("speed-width", "16")],
    &[("precision", "f64")],
];

/// A flag, the key in a sectioned file, the flat name in an old file's style, the Python
/// keyword (flat or dotted) and `--set KEY=VALUE` give the same settings, for every flag.
#[test]
fn a_flag_a_file_key_and_a_keyword_set_a_setting_alike() {
    let key_of = |long: &str| FLAGS.iter().find(|f| f.long == long).unwrap().key;
    for f in &FLAGS {
        assert!(FLAG_VALUES.iter().any(|v| v[0].0 == f.long), "--{}", f.long);
    }
    for given in FLAG_VALUES {
        let args: Vec<String> = given
            .iter()
            .flat_map(|(long, text)| [format!("--{long}"), text.to_string()])
            .collect();
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let by_flag = flags(&args).unwrap();
        assert_ne!(by_flag, TrainSettings::default(), "{args:?}");
        // The values the flags gave, by key.
        let tree = serde_json::to_value(&by_flag).unwrap();
        let value = |key: &str| -> Value {
            match key.split_once('.') {
                Some((s, f)) => tree[s][f].clone(),
                None => tree[key].clone(),
            }
        };
        let literal = |key: &str| toml::Value::try_from(value(key)).unwrap().to_string();
        let mut file = String::new();
        let mut set = Vec::new();
        let (mut flat, mut dotted) = (Vec::new(), Vec::new());
        for (long, _) in given.iter() {
            let key = key_of(long);
            let (section, field) = key.split_once('.').unwrap_or(("", key));
            if section.is_empty() {
                file.insert_str(0, &format!("{field} = {}\n", literal(key)));
            } else {
                file.push_str(&format!("[{section}]\n{field} = {}\n", literal(key)));
            }
            set.extend(["--set".to_owned(), format!("{key}={}", literal(key))]);
            let name = FLAT_NAMES.iter().find(|(k, _)| *k == key).unwrap().1;
            flat.push((name, value(key)));
            dotted.push((key, value(key)));
        }
        let set: Vec<&str> = set.iter().map(String::as_str).collect();
        assert_eq!(TrainSettings::from_toml(&file).unwrap(), by_flag, "{file}");
        assert_eq!(keywords(&flat).unwrap(), by_flag, "{flat:?}");
        assert_eq!(keywords(&dotted).unwrap(), by_flag, "{dotted:?}");
        assert_eq!(flags(&set).unwrap(), by_flag, "{set:?}");
    }
    // One by hand.
    let want = TrainSettings {
        optimiser: OptimiserSettings {
            learning_rate: 0.01,
            ..OptimiserSettings::default()
        },
        ..TrainSettings::default()
    };
    assert_eq!(flags(&["--lr", "0.01"]).unwrap(), want);
    assert_eq!(
        flags(&["--set", "optimiser.learning_rate=1e-2"]).unwrap(),
        want
    );
    assert_eq!(
        TrainSettings::from_toml("[optimiser]\nlearning_rate = 0.01").unwrap(),
        want
    );
    assert_eq!(keywords(&[("learning_rate", json!(0.01))]).unwrap(), want);
    // A flag and `--set` of the same setting are one setting given twice.
    assert!(flags(&["--lr", "0.01", "--set", "learning_rate=0.02"]).is_err());
    // The flags apply over the file's settings.
    let dir = std::env::temp_dir().join(format!("learn-settings-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("c.toml");
    std::fs::write(&path, "[optimiser]\nlearning_rate = 0.5\niterations = 9\n").unwrap();
    let s = flags(&["--config", path.to_str().unwrap(), "--lr", "0.01"]).unwrap();
    assert_eq!(
        (s.optimiser.learning_rate, s.optimiser.iterations),
        (0.01, 9)
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A value out of range is one message, whichever source gave it.
#[test]
fn invalid_values_are_refused_alike_from_every_source() {
    for (flag, key, text) in [
        ("--average", "optimiser.average", "1"),
        ("--latent-gain", "system.latent_gain", "0"),
        ("--attempts", "attempts.count", "0"),
        ("--trajectory-path-weight", "trajectory.path_weight", "-1"),
    ] {
        let err = flags(&[&format!("{flag}={text}")])
            .err()
            .unwrap()
            .to_string();
        assert!(err.contains(key), "{err}");
        let (section, field) = key.split_once('.').unwrap();
        let file = format!("[{section}]\n{field} = {text}\n");
        let from_file = TrainSettings::from_toml(&file).unwrap_err().to_string();
        let value = Value::from(text.parse::<i64>().unwrap());
        let from_keyword = keywords(&[(key, value)]).unwrap_err().to_string();
        assert_eq!(err, from_file);
        assert_eq!(err, from_keyword);
    }
    assert!(flags(&["--select-by", "loss"]).is_err());
}

/// The file and the flags take the same names through the same parser, with the same
/// message for an unknown one.
#[test]
fn named_settings_parse_alike_from_the_file_and_the_flags() {
    let file = TrainSettings::from_toml(
        "[network]\narchitecture = \"FC\"\n[data]\nsampling = \"fixed\"\n\
         [optimiser]\nschedule = \"cosine\"\n[monitor]\ncriterion = \"loss\"",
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
    assert_eq!(file, flag);
    assert!(matches!(
        file.network_architecture(),
        Architecture::Mlp { .. }
    ));
    assert_eq!(file.network.architecture, ArchitectureKind::Mlp);
    assert_eq!(file.data.sampling, Sampling::Fixed);
    assert_eq!(file.optimiser.schedule, Schedule::Cosine);
    assert_eq!(file.monitor.criterion, MonitorKind::Loss);
    // Either is saved under the canonical name.
    assert!(
        file.to_toml()
            .contains("[network]\narchitecture = \"mlp\"\n")
    );
    let valid = "unknown sampling `random`; valid: stratified, fixed";
    let err = TrainSettings::from_toml("[data]\nsampling = \"random\"").unwrap_err();
    assert!(format!("{err:#}").contains(valid), "{err:#}");
    let err = flags(&["--sampling", "random"]).err().unwrap();
    assert!(err.to_string().contains(valid), "{err}");
}

#[test]
fn the_train_config_follows_the_settings() {
    let mut s = TrainSettings::default();
    s.data.sampling = Sampling::Fixed;
    s.data.batch_size = 16;
    let c = s.train_config();
    assert!(matches!(c.minibatch, Minibatch::Shuffled { size: 16 }));
    assert!(matches!(c.schedule, LrSchedule::Constant));
    assert!(matches!(c.monitor, Monitor::Solution));
    assert_eq!(
        c.trajectory.unwrap().path_weight.to_bits(),
        1.0f64.to_bits()
    );
    s.data.sampling = Sampling::Stratified;
    s.optimiser.schedule = Schedule::Cosine;
    s.monitor.criterion = MonitorKind::Loss;
    let c = s.train_config();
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
    ])
    .unwrap();
    let c = s.train_config();
    let t = c.trajectory.unwrap();
    assert_eq!((t.window, t.path_weight), (5, 0.5));
    assert_eq!(c.average, Some(0.99));
    assert!(matches!(c.monitor, Monitor::RolloutArea));
    assert_eq!(
        s.build_ds(&[0.0, 0.0]).unwrap().latent().gain(),
        [2.0, 0.0, 0.0, 2.0]
    );
}

/// `key = "name"` in its section for every name of `T`: it reads as the value and saves as
/// the same line.
fn every_name_saves_as_read<T: ByName + PartialEq + std::fmt::Debug>(
    key: &str,
    values: &[T],
    get: fn(&TrainSettings) -> &T,
) {
    let (section, field) = key.split_once('.').unwrap();
    for value in values {
        let line = format!("{field} = \"{}\"", value.canonical_name());
        let s = TrainSettings::from_toml(&format!("[{section}]\n{line}")).unwrap();
        assert_eq!(get(&s), value, "{line}");
        let saved = s.to_toml();
        assert!(saved.lines().any(|l| l == line), "{line} in\n{saved}");
        assert_eq!(TrainSettings::from_toml(&saved).unwrap(), s);
    }
}

#[test]
fn every_named_setting_saves_under_the_name_it_was_read_by() {
    every_name_saves_as_read(
        "network.architecture",
        ArchitectureKind::value_variants(),
        |s| &s.network.architecture,
    );
    every_name_saves_as_read("network.activation", &Activation::ALL, |s| {
        &s.network.activation
    });
    every_name_saves_as_read("system.method", &Method::ALL, |s| &s.system.method);
    every_name_saves_as_read("data.sampling", Sampling::value_variants(), |s| {
        &s.data.sampling
    });
    every_name_saves_as_read("optimiser.schedule", Schedule::value_variants(), |s| {
        &s.optimiser.schedule
    });
    every_name_saves_as_read("monitor.criterion", MonitorKind::value_variants(), |s| {
        &s.monitor.criterion
    });
    every_name_saves_as_read(
        "optimiser.precision",
        PrecisionKind::value_variants(),
        |s| &s.optimiser.precision,
    );
    every_name_saves_as_read(
        "attempts.select_by",
        AttemptSelection::value_variants(),
        |s| &s.attempts.select_by,
    );
}

/// The aliases and spellings the flags take read from the file (and from the Python
/// package's keywords) as their values, which save under the canonical names.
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
        ("monitor = \"Rollout-Area\"", "criterion = \"rollout-area\""),
        (
            "select_by = \"ROLLOUT-AREA\"",
            "select_by = \"rollout-area\"",
        ),
    ] {
        let text = TrainSettings::from_toml(given).unwrap().to_toml();
        assert!(text.lines().any(|l| l == saved), "{given}: {text}");
    }
    let s = keywords(&[
        ("monitor", json!("rollout")),
        ("select_by", json!("rollout")),
        ("method", json!("rk4-38")),
        ("activation", json!("silu")),
        ("architecture", json!("fc")),
        ("sampling", json!("fixed")),
        ("schedule", json!("cosine")),
    ])
    .unwrap();
    assert_eq!(
        (
            s.monitor.criterion,
            s.attempts.select_by,
            s.system.method,
            s.network.activation
        ),
        (
            MonitorKind::Rollout,
            AttemptSelection::Rollout,
            Method::Rk4,
            Activation::Swish
        )
    );
    assert_eq!(
        (
            s.network.architecture,
            s.data.sampling,
            s.optimiser.schedule
        ),
        (ArchitectureKind::Mlp, Sampling::Fixed, Schedule::Cosine)
    );
}

/// An unknown name in the file, in the keywords or in a flag is an error that names the
/// key (the kind of the name) and the valid names; in the file, with its line.
#[test]
fn an_unknown_name_says_which_key_and_what_is_valid() {
    for (key, kind, valid) in [
        (
            "network.architecture",
            "architecture",
            "valid: mlp, resnet, resnet-ln",
        ),
        (
            "network.activation",
            "activation",
            "valid: tanh, softplus, sigmoid, elu, sin, swish (or silu)",
        ),
        (
            "system.method",
            "method",
            "valid methods: euler, midpoint, heun2, heun3, rk4 (or rk4-38)",
        ),
        ("data.sampling", "sampling", "valid: stratified, fixed"),
        ("optimiser.schedule", "schedule", "valid: constant, cosine"),
        (
            "monitor.criterion",
            "monitor",
            "valid: rollout, rollout-area, solution, loss",
        ),
        (
            "attempts.select_by",
            "select_by",
            "valid: rollout, rollout-area",
        ),
    ] {
        let unknown = format!("unknown {kind} `bogus`; {valid}");
        let (section, field) = key.split_once('.').unwrap();
        let file = format!("seed = 1\n[{section}]\n{field} = \"bogus\"");
        let err = format!("{:#}", TrainSettings::from_toml(&file).unwrap_err());
        assert!(
            err.starts_with(&format!("line 3: `{key}`: ")) && err.contains(&unknown),
            "{err}"
        );
        let err = keywords(&[(key, json!("bogus"))]).unwrap_err();
        assert!(err.to_string().contains(&unknown), "{err}");
        let err = TrainSettings::from_toml(&format!("[{section}]\n{field} = 3")).unwrap_err();
        assert!(
            format!("{err:#}").contains("invalid type: integer `3`, expected a string"),
            "{err:#}"
        );
        let flag = FLAGS.iter().find(|f| f.key == key).unwrap().long;
        let err = flags(&[&format!("--{flag}"), "bogus"]).err().unwrap();
        assert!(err.to_string().contains(&unknown), "{err}");
    }
}

#[test]
fn precision_f32_is_a_setting_that_refuses_a_learned_speed() {
    // A flat file (saved before the key) trains in f64, as does the sectioned file saying so;
    // a sectioned file without the key takes the default, f32.
    for (file, precision) in [
        (FLAT_FILE, diffeo_ds::Precision::F64),
        (SECTIONED_FILE, diffeo_ds::Precision::F64),
        ("[optimiser]\niterations = 5\n", diffeo_ds::Precision::F32),
    ] {
        let s = TrainSettings::from_toml(file).unwrap();
        assert_eq!(s.train_config().precision, precision, "{file}");
    }
    let s = flags(&["--precision", "f32"]).unwrap();
    assert_eq!(s, TrainSettings::default());
    assert_eq!(s.train_config().precision, diffeo_ds::Precision::F32);
    let file = "[optimiser]\nprecision = \"f32\"\n";
    assert_eq!(TrainSettings::from_toml(file).unwrap(), s);
    let s = flags(&["--precision", "f64"]).unwrap();
    assert_eq!(s.train_config().precision, diffeo_ds::Precision::F64);
    // The flat name too (with a flat file's own defaults for the rest).
    let flat = TrainSettings::from_toml("precision = \"f32\"\n").unwrap();
    assert_eq!(flat.optimiser.precision, PrecisionKind::F32);
    let err = flags(&["--precision", "f16"]).unwrap_err().to_string();
    assert!(err.contains("f64") && err.contains("f32"), "{err}");
    // A learned speed is not on the f32 tape: refused by the validation, from every source.
    let refused = flags(&[
        "--precision",
        "f32",
        "--speed-layers",
        "1",
        "--trajectory-weight",
        "0",
    ])
    .unwrap_err()
    .to_string();
    assert!(
        refused.contains("optimiser.precision = f32") && refused.contains("--precision f64"),
        "{refused}"
    );
    let file = "[network]\nspeed_layers = 1\n[trajectory]\nweight = 0.0\n\
                [optimiser]\nprecision = \"f32\"\n";
    assert_eq!(
        TrainSettings::from_toml(file).unwrap_err().to_string(),
        refused
    );
    // f32 is the default, so a learned speed with the precision left out is refused alike.
    let by_default = flags(&["--speed-layers", "1", "--trajectory-weight", "0"]).unwrap_err();
    assert_eq!(by_default.to_string(), refused);
}
