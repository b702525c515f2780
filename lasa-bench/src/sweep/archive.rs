//! The trials archive of a run directory, `DIR/trials.tar.xz` (made by
//! `tar -cJf trials.tar.xz trials`, as the runs of `results/` keep their trials), read in place:
//! once per sweep and directory, keeping only the members `trials/<name>.json`. A directory of
//! several runs may keep all their trials in one archive, as `<run>/trials/<name>.json`
//! (`results/levers-36`): a run directory `DIR/<run>` without an archive of its own reads them
//! from there.

use std::collections::HashMap;
use std::fmt;
use std::io::{BufReader, ErrorKind, Read};
use std::path::{Component, Path, PathBuf};
use std::sync::{Arc, Mutex, OnceLock};

use anyhow::{Context, Result, anyhow};

/// The archive's file name in a run directory.
pub const ARCHIVE: &str = "trials.tar.xz";

/// The trial files of one archive: file name (`<job>.json`, or `<run>/<job>.json` for a run's
/// trials in the archive of the directory above) → contents.
type Members = HashMap<String, Vec<u8>>;

/// One directory's archive once read: its members, or the message of why it could not be.
type Slot = Arc<OnceLock<std::result::Result<Members, String>>>;

/// Each directory's archive, read on first use and kept (or its error) for the life of the
/// sweep; clones share what has been read.
#[derive(Clone, Default)]
pub(super) struct Archives(Arc<Mutex<HashMap<PathBuf, Slot>>>);

impl fmt::Debug for Archives {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let map = self.0.lock().unwrap_or_else(|e| e.into_inner());
        f.debug_set()
            .entries(map.keys().map(|d| d.join(ARCHIVE)))
            .finish()
    }
}

impl Archives {
    /// The contents of member `trials/<file>` of `dir`'s archive or, if it has none, of member
    /// `<run>/trials/<file>` of the archive of the directory above, `dir` being `<above>/<run>`;
    /// none if neither has it.
    ///
    /// # Errors
    /// An archive consulted that exists but cannot be read (every call for it gives the same
    /// error).
    pub(super) fn member(&self, dir: &Path, file: &str) -> Result<Option<Vec<u8>>> {
        let own = self.slot(dir);
        if let Some(contents) = Self::members(&own, dir)?.get(file) {
            return Ok(Some(contents.clone()));
        }
        let Some((above, run)) = above(dir) else {
            return Ok(None);
        };
        let slot = self.slot(&above);
        Ok(Self::members(&slot, &above)?
            .get(&format!("{run}/{file}"))
            .cloned())
    }

    /// Reads the archives [`member`](Self::member) may consult for `dir` if they have not been
    /// read.
    ///
    /// # Errors
    /// As [`member`](Self::member).
    pub(super) fn load(&self, dir: &Path) -> Result<()> {
        Self::members(&self.slot(dir), dir)?;
        if let Some((above, _)) = above(dir) {
            Self::members(&self.slot(&above), &above)?;
        }
        Ok(())
    }

    /// `dir`'s slot, empty until its archive is read.
    fn slot(&self, dir: &Path) -> Slot {
        let mut map = self.0.lock().unwrap_or_else(|e| e.into_inner());
        Arc::clone(map.entry(dir.to_path_buf()).or_default())
    }

    /// The members of `dir`'s archive, read into `slot` if they have not been.
    fn members<'a>(slot: &'a Slot, dir: &Path) -> Result<&'a Members> {
        // Other threads asking for the same directory wait here while one reads it.
        slot.get_or_init(|| read(&dir.join(ARCHIVE)).map_err(|e| format!("{e:#}")))
            .as_ref()
            .map_err(|message| anyhow!("{message}"))
    }
}

/// The directory above `dir` (`.` for a relative path of one component) and `dir`'s name in it.
fn above(dir: &Path) -> Option<(PathBuf, String)> {
    let run = dir.file_name()?.to_str()?.to_owned();
    let above = dir.parent()?;
    let above = if above.as_os_str().is_empty() {
        Path::new(".")
    } else {
        above
    };
    Some((above.to_path_buf(), run))
}

/// The trial files of the archive at `path`; none if there is no file.
fn read(path: &Path) -> Result<Members> {
    let file = match std::fs::File::open(path) {
        Ok(file) => file,
        Err(e) if e.kind() == ErrorKind::NotFound => return Ok(Members::new()),
        Err(e) => return Err(e).with_context(|| format!("cannot open {}", path.display())),
    };
    let mut tar = Vec::new();
    // The decoder's error repeats its cause in its message: the message alone.
    lzma_rs::xz_decompress(&mut BufReader::new(file), &mut tar)
        .map_err(|e| anyhow!("{e}"))
        .with_context(|| format!("{} is not a readable xz file", path.display()))?;
    trial_members(&tar).with_context(|| format!("{} is not a readable tar archive", path.display()))
}

/// The members `trials/<name>.json` of the tar archive `tar`, by `<name>.json`, and
/// `<run>/trials/<name>.json`, by `<run>/<name>.json`.
fn trial_members(tar: &[u8]) -> Result<Members> {
    let mut archive = tar::Archive::new(tar);
    let mut members = Members::new();
    for entry in archive.entries()? {
        let mut entry = entry?;
        if !entry.header().entry_type().is_file() {
            continue;
        }
        let Some(name) = trial_name(&entry.path()?) else {
            continue;
        };
        let mut contents = Vec::new();
        entry
            .read_to_end(&mut contents)
            .with_context(|| format!("cannot read member trials/{name}"))?;
        members.insert(name, contents);
    }
    Ok(members)
}

/// `<name>.json` if `path` is `trials/<name>.json`, `<run>/<name>.json` if it is
/// `<run>/trials/<name>.json` (either with a leading `./`).
fn trial_name(path: &Path) -> Option<String> {
    let parts: Vec<&str> = path
        .components()
        .filter(|c| *c != Component::CurDir)
        .map(|c| match c {
            Component::Normal(part) => part.to_str(),
            _ => None,
        })
        .collect::<Option<_>>()?;
    let (run, dir, file) = match parts[..] {
        [dir, file] => (None, dir, file),
        [run, dir, file] => (Some(run), dir, file),
        _ => return None,
    };
    if dir != "trials" || !file.ends_with(".json") {
        return None;
    }
    Some(match run {
        Some(run) => format!("{run}/{file}"),
        None => file.to_owned(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_trial_of_every_committed_archive_reads() {
        // The runs of `results/`, as `--resume` and `--report-only` read them: the archive in
        // place, then each member as a trial (with the key it was saved with).
        let results = Path::new(env!("CARGO_MANIFEST_DIR")).join("../results");
        let mut archives = 0;
        for dir in std::fs::read_dir(&results).unwrap() {
            let dir = dir.unwrap().path();
            if !dir.join(ARCHIVE).exists() {
                continue;
            }
            archives += 1;
            let members = read(&dir.join(ARCHIVE)).unwrap();
            assert!(!members.is_empty(), "{}", dir.display());
            let reader = Archives::default();
            for name in members.keys() {
                // A run's own trial, or one of `dir/<run>` (results/levers-36).
                let (run_dir, file) = match name.split_once('/') {
                    Some((run, file)) => (dir.join(run), file),
                    None => (dir.clone(), name.as_str()),
                };
                let json = reader.member(&run_dir, file).unwrap();
                let json = json.unwrap_or_else(|| panic!("{}: {name}", dir.display()));
                let saved: serde_json::Value = serde_json::from_slice(&json).unwrap();
                let key = saved["key"].as_str().unwrap();
                let trial = crate::compare::trial_from_json(&json, key);
                let trial = trial.unwrap_or_else(|| panic!("{}: {name}", dir.display()));
                let (p, m) = (trial.protocol.name(), trial.method.name());
                let stem = format!("{p}-{m}-{}-seed{}", trial.shape, trial.seed);
                assert_eq!(format!("{stem}.json"), file);
            }
        }
        assert!(
            archives >= 8,
            "{archives} archives in {}",
            results.display()
        );
    }

    #[test]
    fn only_trials_json_members_are_kept() {
        assert_eq!(
            trial_name(Path::new("trials/a-seed0.json")).as_deref(),
            Some("a-seed0.json")
        );
        assert_eq!(
            trial_name(Path::new("./trials/a.json")).as_deref(),
            Some("a.json")
        );
        // A run's trials in the archive of the directory above.
        assert_eq!(
            trial_name(Path::new("rk4x5/trials/a.json")).as_deref(),
            Some("rk4x5/a.json")
        );
        assert_eq!(
            trial_name(Path::new("./rk4x5/trials/a.json")).as_deref(),
            Some("rk4x5/a.json")
        );
        for other in [
            "trials",
            "trials/a.csv",
            "a.json",
            "x/a.json",
            "trials/x/a.json",
            "y/x/trials/a.json",
            "x/trials/a.csv",
            "../trials/a.json",
            "/trials/a.json",
        ] {
            assert_eq!(trial_name(Path::new(other)), None, "{other}");
        }
    }
}
