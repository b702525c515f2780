//! The settings files that `results/` and `assets/` keep, against the settings type that reads
//! them.

use std::path::Path;

use learn::settings::{FLAT_NAMES, TrainSettings};

/// The settings at `key` of a settings tree.
fn at<'a>(tree: &'a serde_json::Value, key: &str) -> &'a serde_json::Value {
    match key.split_once('.') {
        Some((section, field)) => &tree[section][field],
        None => &tree[key],
    }
}

/// Every flat `config.toml` under `results/` and `assets/` (saved before the settings had
/// sections), reads as what its lines say: each flat name's value in its setting, and the keys
/// it leaves out at what they meant then ([`TrainSettings::flat_file_defaults`]). Saved again,
/// sectioned, it reads back as the same settings.
#[test]
fn the_configs_saved_in_results_read_as_their_lines_say() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    for dir in ["results", "assets"] {
        for e in std::fs::read_dir(root.join(dir)).unwrap() {
            let path = e.unwrap().path().join("config.toml");
            // Sectioned files (runs saved since) are `settings_round_trip_through_the_saved_file`'s.
            let flat = std::fs::read_to_string(&path).is_ok_and(|t| !t.contains("\n["));
            if flat {
                files.push(path);
            }
        }
    }
    files.sort();
    assert!(files.len() >= 7, "{files:?}");
    let then = serde_json::to_value(TrainSettings::flat_file_defaults()).unwrap();
    for path in &files {
        let text = std::fs::read_to_string(path).unwrap();
        let s = TrainSettings::from_file(path).unwrap();
        let tree = serde_json::to_value(&s).unwrap();
        let shown = path.display();
        let mut given = Vec::new();
        for line in text
            .lines()
            .filter(|l| !l.starts_with('#') && !l.is_empty())
        {
            let (name, value) = line.split_once(" = ").unwrap();
            let key = FLAT_NAMES.iter().find(|(_, f)| *f == name).unwrap().0;
            let value: toml::Table = toml::from_str(&format!("v = {value}")).unwrap();
            let value = serde_json::to_value(&value["v"]).unwrap();
            assert_eq!(at(&tree, key), &value, "{shown}: {line}");
            given.push(key);
        }
        for (key, _) in FLAT_NAMES.iter().filter(|(k, _)| !given.contains(k)) {
            assert_eq!(at(&tree, key), at(&then, key), "{shown}: {key} left out");
        }
        let saved = s.to_toml();
        assert!(saved.contains("\n[optimiser]\n"), "{shown}");
        assert_eq!(TrainSettings::from_toml(&saved).unwrap(), s, "{shown}");
    }
}
