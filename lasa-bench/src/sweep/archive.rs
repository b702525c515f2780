//! The trials archive of a run directory, `DIR/trials.tar.xz` (made by
//! `tar -cJf trials.tar.xz trials`, as the runs of `results/` keep their trials), read in place:
//! once per sweep and directory, keeping only the members `trials/<name>.json`.

use std::collections::HashMap;
use std::fmt;
use std::io::{BufReader, ErrorKind, Read};
use std::path::{Component, Path, PathBuf};
use std::sync::{Arc, Mutex, OnceLock};

use anyhow::{Context, Result, anyhow};

/// The archive's file name in a run directory.
pub const ARCHIVE: &str = "trials.tar.xz";

/// The trial files of one archive: file name (`<job>.json`) → contents.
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
    /// The contents of member `trials/<file>` of `dir`'s archive; none if `dir` has no
    /// archive or the archive no such member.
    ///
    /// # Errors
    /// An archive that exists but cannot be read (every call for it gives the same error).
    pub(super) fn member(&self, dir: &Path, file: &str) -> Result<Option<Vec<u8>>> {
        let slot = self.slot(dir);
        Ok(Self::members(&slot, dir)?.get(file).cloned())
    }

    /// Reads `dir`'s archive if it has not been read.
    ///
    /// # Errors
    /// As [`member`](Self::member).
    pub(super) fn load(&self, dir: &Path) -> Result<()> {
        Self::members(&self.slot(dir), dir).map(|_| ())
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

/// The members `trials/<name>.json` of the tar archive `tar`, by `<name>.json`.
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

/// `<name>.json` if `path` is `trials/<name>.json` (or `./trials/<name>.json`).
fn trial_name(path: &Path) -> Option<String> {
    let mut parts = path.components().filter(|c| *c != Component::CurDir);
    let (Some(Component::Normal(dir)), Some(Component::Normal(file)), None) =
        (parts.next(), parts.next(), parts.next())
    else {
        return None;
    };
    let file = file.to_str()?;
    (dir == "trials" && file.ends_with(".json")).then(|| file.to_owned())
}

#[cfg(test)]
mod tests {
    use super::*;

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
        for other in [
            "trials",
            "trials/a.csv",
            "a.json",
            "x/trials/a.json",
            "trials/x/a.json",
        ] {
            assert_eq!(trial_name(Path::new(other)), None, "{other}");
        }
    }
}
