//! Settings by key: the one way a file, the flags and the Python keywords change
//! [`TrainSettings`]. Each source becomes an [`Overrides`] table of key → value, and
//! [`TrainSettings::overridden`] applies it to a base and validates the result.
//!
//! A key is dotted, `section.name` (`optimiser.learning_rate`), or `seed` and `threads` on
//! their own. The flat names of the files saved before the settings had sections
//! (`learning_rate`, `trajectory_weight`, …, [`FLAT_NAMES`]) name the same settings.

use std::collections::HashMap;
use std::fmt;

use anyhow::{Result, anyhow, bail};
use serde_json::Value;

use super::TrainSettings;

/// Every setting's key with the flat name that files saved before sections gave it, in the
/// order of the saved file.
pub const FLAT_NAMES: [(&str, &str); 36] = [
    ("seed", "seed"),
    ("threads", "threads"),
    ("network.architecture", "architecture"),
    ("network.layers", "layers"),
    ("network.width", "width"),
    ("network.activation", "activation"),
    ("network.zero_init", "zero_init"),
    ("network.speed_layers", "speed_layers"),
    ("network.speed_width", "speed_width"),
    ("system.method", "method"),
    ("system.steps", "steps"),
    ("system.pinned", "pinned"),
    ("system.latent_gain", "latent_gain"),
    ("data.sampling", "sampling"),
    ("data.points_per_demo", "points_per_demo"),
    ("data.batch_size", "batch_size"),
    ("optimiser.iterations", "iterations"),
    ("optimiser.learning_rate", "learning_rate"),
    ("optimiser.schedule", "schedule"),
    ("optimiser.final_lr_fraction", "final_lr_fraction"),
    ("optimiser.grad_clip", "grad_clip"),
    ("optimiser.weight_decay", "weight_decay"),
    ("optimiser.average", "average"),
    ("optimiser.budget_seconds", "budget_seconds"),
    ("optimiser.precision", "precision"),
    ("trajectory.weight", "trajectory_weight"),
    ("trajectory.points_per_demo", "trajectory_points_per_demo"),
    ("trajectory.window", "trajectory_window"),
    ("trajectory.path_weight", "trajectory_path_weight"),
    ("monitor.criterion", "monitor"),
    ("monitor.eval_every", "eval_every"),
    ("attempts.count", "attempts"),
    ("attempts.select_by", "select_by"),
    ("attempts.select_after", "select_after"),
    ("attempts.restarts", "restarts"),
    ("attempts.collapse_fraction", "collapse_fraction"),
];

/// Every key, in the order of the saved file.
pub fn keys() -> impl Iterator<Item = &'static str> {
    FLAT_NAMES.iter().map(|(key, _)| *key)
}

/// The sections, in the order of the saved file.
pub fn sections() -> Vec<&'static str> {
    let mut out: Vec<&str> = Vec::new();
    for section in keys().filter_map(|k| k.split_once('.').map(|(s, _)| s)) {
        if !out.contains(&section) {
            out.push(section);
        }
    }
    out
}

/// The key of a dotted key or flat name.
///
/// # Errors
/// An unknown section or setting; the message lists the valid ones in the style given (the
/// keys of the section for a dotted key, the flat names for a name without a dot).
pub fn resolve(given: &str) -> Result<&'static str> {
    if let Some(key) = keys().find(|k| *k == given) {
        return Ok(key);
    }
    if let Some((_, key)) = FLAT_NAMES
        .iter()
        .map(|(k, f)| (*f, *k))
        .find(|(f, _)| *f == given)
    {
        return Ok(key);
    }
    let sections = sections();
    match given.split_once('.') {
        Some((section, _)) if sections.contains(&section) => {
            let valid: Vec<&str> = keys()
                .filter_map(|k| k.strip_prefix(section)?.strip_prefix('.'))
                .collect();
            bail!(
                "unknown setting `{given}`; valid in [{section}]: {}",
                valid.join(", ")
            )
        }
        Some((section, _)) => bail!(
            "unknown section `{section}` of `{given}`; valid: {}",
            sections.join(", ")
        ),
        None if sections.contains(&given) => bail!(
            "`{given}` is a section, not a setting; give one of its keys, as `{}`",
            keys()
                .find(|k| k.starts_with(&format!("{given}.")))
                .unwrap_or_default()
        ),
        None => {
            let flat: Vec<&str> = FLAT_NAMES.iter().map(|(_, f)| *f).collect();
            bail!(
                "unknown setting `{given}`; valid: {} (or a dotted key such as \
                 `optimiser.learning_rate`)",
                flat.join(", ")
            )
        }
    }
}

/// Where a setting was given, for messages.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Origin {
    /// A line of a settings file.
    Line(usize),
    /// A command-line flag (`--lr`).
    Flag(&'static str),
    /// A keyword argument of the Python package.
    Keyword,
}

impl fmt::Display for Origin {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Origin::Line(n) => write!(f, "line {n}"),
            Origin::Flag(flag) => write!(f, "{flag}"),
            Origin::Keyword => write!(f, "keyword argument"),
        }
    }
}

impl Origin {
    /// Where the setting `given` was given, as messages name it: the line and the key, the
    /// flag, or the keyword.
    fn of(&self, given: &str) -> String {
        match self {
            Origin::Flag(flag) => (*flag).to_owned(),
            other => format!("{other}: `{given}`"),
        }
    }
}

/// Settings by key from one source, each at most once: what [`TrainSettings::overridden`]
/// applies.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Overrides {
    entries: Vec<Entry>,
}

/// One setting of an [`Overrides`].
#[derive(Debug, Clone, PartialEq)]
struct Entry {
    /// Its key ([`keys`]).
    key: &'static str,
    /// The key or name it was given by.
    given: String,
    /// Its value, as TOML, JSON or a flag's parser gives it.
    value: Value,
    /// Where it was given.
    origin: Origin,
}

impl Entry {
    /// Whether a sectioned setting was given by its flat name.
    fn by_flat_name(&self) -> bool {
        self.key.contains('.') && !self.given.contains('.')
    }
}

impl Overrides {
    /// Sets the setting of `given` (a key or a flat name) to `value`.
    ///
    /// # Errors
    /// An unknown key (naming the valid ones); a setting given twice.
    pub fn set(&mut self, given: &str, value: impl Into<Value>, origin: Origin) -> Result<()> {
        let key = resolve(given).map_err(|e| anyhow!("{origin}: {e}"))?;
        if let Some(first) = self.entries.iter().find(|e| e.key == key) {
            bail!(
                "{origin}: `{given}` sets {key}, which `{}` ({}) sets already",
                first.given,
                first.origin
            );
        }
        self.entries.push(Entry {
            key,
            given: given.to_owned(),
            value: value.into(),
            origin,
        });
        Ok(())
    }

    /// Sets `key` unless it is set already (a default of the caller's own).
    ///
    /// # Errors
    /// An unknown key.
    pub fn set_unless_given(&mut self, key: &str, value: impl Into<Value>) -> Result<()> {
        if self.get(key)?.is_none() {
            self.set(key, value, Origin::Keyword)?;
        }
        Ok(())
    }

    /// The value set for `key` (a key or a flat name), if any.
    ///
    /// # Errors
    /// An unknown key.
    pub fn get(&self, key: &str) -> Result<Option<&Value>> {
        let key = resolve(key)?;
        Ok(self.entries.iter().find(|e| e.key == key).map(|e| &e.value))
    }

    /// Whether nothing is set.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Whether some setting was given by a flat name (other than `seed` and `threads`, which
    /// have no section).
    pub fn has_flat_names(&self) -> bool {
        self.entries.iter().any(Entry::by_flat_name)
    }

    /// The settings of a TOML text, sectioned (`[network]` …) or flat (saved before sections),
    /// each with its line.
    ///
    /// # Errors
    /// TOML syntax, with the line; unknown keys or sections; flat keys mixed with sections.
    pub fn from_toml(text: &str) -> Result<Self> {
        let table: toml::Table = toml::from_str(text).map_err(|e| {
            let msg = e.message().trim().replace('\n', " ");
            match e.span() {
                Some(span) => {
                    let l = line_of(text, span.start);
                    let src = text.lines().nth(l - 1).unwrap_or("").trim();
                    anyhow!("line {l}: {msg} (in `{src}`)")
                }
                None => anyhow!("{msg}"),
            }
        })?;
        let lines = key_lines(text);
        let origin = |key: &str| Origin::Line(lines.get(key).copied().unwrap_or(0));
        let mut out = Self::default();
        for (name, value) in table {
            match value {
                toml::Value::Table(section) => {
                    for (field, value) in section {
                        let key = format!("{name}.{field}");
                        out.set(&key, json(value)?, origin(&key))?;
                    }
                }
                value => out.set(&name, json(value)?, origin(&name))?,
            }
        }
        let first_flat = out.entries.iter().find(|e| e.by_flat_name());
        let first_dotted = out.entries.iter().find(|e| e.given.contains('.'));
        if let (Some(flat), Some(dotted)) = (first_flat, first_dotted) {
            bail!(
                "{}: `{}` is a flat name (files saved before sections) but {} has sections \
                 (`{}`): write it as `{}` in [{}]",
                flat.origin,
                flat.given,
                dotted.origin,
                dotted.given,
                flat.key.split_once('.').map_or(flat.key, |(_, f)| f),
                flat.key.split_once('.').map_or("", |(s, _)| s),
            );
        }
        Ok(out)
    }
}

/// A TOML value as the JSON value the settings read.
fn json(value: toml::Value) -> Result<Value> {
    Ok(serde_json::to_value(value)?)
}

/// The 1-based line of byte `offset` of `text`.
fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

/// The line of every key of a TOML text (dotted for a section's keys).
fn key_lines(text: &str) -> HashMap<String, usize> {
    let mut lines = HashMap::new();
    let Ok(doc) = toml::de::DeTable::parse(text) else {
        return lines;
    };
    for (name, value) in doc.get_ref().iter() {
        let name: &str = name.get_ref();
        match value.get_ref() {
            toml::de::DeValue::Table(section) => {
                for (field, _) in section.iter() {
                    let key = format!("{name}.{}", field.get_ref());
                    lines.insert(key, line_of(text, field.span().start));
                }
            }
            _ => {
                lines.insert(name.to_owned(), line_of(text, value.span().start));
            }
        }
    }
    lines
}

impl TrainSettings {
    /// These settings with `overrides` applied, then checked: the one path of a file, the
    /// flags and the Python keywords.
    ///
    /// # Errors
    /// A wrongly typed value or unknown name (with where it was given); invalid settings.
    pub fn overridden(&self, overrides: &Overrides) -> Result<Self> {
        let mut tree = serde_json::to_value(self)?;
        for e in &overrides.entries {
            let slot = match e.key.split_once('.') {
                Some((section, field)) => &mut tree[section][field],
                None => &mut tree[e.key],
            };
            *slot = e.value.clone();
            // One at a time, so that an error names its key.
            serde_json::from_value::<Self>(tree.clone())
                .map_err(|err| anyhow!("{}: {err}", e.origin.of(&e.given)))?;
        }
        let out: Self = serde_json::from_value(tree)?;
        out.validate()?;
        Ok(out)
    }
}
