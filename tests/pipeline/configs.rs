//! The settings files that `results/` keeps, against the settings type that reads them.

use std::path::Path;

use learn::settings::TrainSettings;

/// Every `config.toml` under `results/` reads and saves again as the text it holds after
/// `lasa-bench`'s header comments. A file saved before the trajectory term's path part had
/// a key gains that one line (the default it reads as), and reads back as the same settings.
#[test]
fn the_configs_saved_in_results_read_and_save_as_they_are() {
    let results = Path::new(env!("CARGO_MANIFEST_DIR")).join("results");
    let mut files: Vec<_> = std::fs::read_dir(&results)
        .unwrap()
        .map(|e| e.unwrap().path().join("config.toml"))
        .filter(|p| p.is_file())
        .collect();
    files.sort();
    assert!(files.len() >= 8, "{files:?}");
    // The lines of `text` without comments (and without a line starting with `skip`).
    let lines = |text: &str, skip: Option<&str>| -> String {
        text.lines()
            .filter(|l| !l.starts_with('#') && skip.is_none_or(|k| !l.starts_with(k)))
            .map(|l| format!("{l}\n"))
            .collect()
    };
    for path in &files {
        let text = std::fs::read_to_string(path).unwrap();
        let s = TrainSettings::from_file(path).unwrap();
        let saved = s.to_toml();
        let path = path.display();
        if text.contains("\ntrajectory_path_weight = ") {
            assert_eq!(saved, lines(&text, None), "{path}");
        } else {
            assert_eq!(
                lines(&saved, Some("trajectory_path_weight = ")),
                lines(&text, None),
                "{path}"
            );
            assert_eq!(TrainSettings::from_toml(&saved).unwrap(), s, "{path}");
        }
    }
}
