//! One of a fixed set of names: every setting that takes a name from a closed list (a method, a
//! protocol, a schedule, …) is a [`clap::ValueEnum`], parsed by [`parse`], the one function
//! that command-line flags (through [`NameParser`]) and `config.toml` values share. Parsing
//! trims blanks and ignores ASCII case; an unknown name is an [`UnknownName`] error that lists
//! the valid ones.
//!
//! Settings files hold such values by name: a field of a [`ByName`] type (every [`Named`] is
//! one) reads and writes its canonical name through [`by_name`].
//!
//! ```
//! use learn::names;
//! use learn::settings::MonitorKind;
//! assert_eq!(names::parse::<MonitorKind>(" Rollout-AREA"), Ok(MonitorKind::RolloutArea));
//! let err = names::parse::<MonitorKind>("dtw").unwrap_err();
//! assert_eq!(err.to_string(), "unknown monitor `dtw`; valid: rollout, rollout-area, solution, loss");
//! ```

use std::ffi::OsStr;
use std::marker::PhantomData;

use clap::builder::{PossibleValue, TypedValueParser};
use clap::{Arg, Command, ValueEnum};

/// A closed set of names: a [`ValueEnum`] with the word that error messages call it.
pub trait Named: ValueEnum + Clone + Send + Sync + 'static {
    /// What one of these is called in messages (`method`, `protocol`, …).
    const KIND: &'static str;
}

/// A name that is none of the valid ones.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UnknownName {
    /// What was being parsed (`method`, `protocol`, …).
    pub kind: &'static str,
    /// The text given (trimmed).
    pub given: String,
    /// The valid names, in declaration order (aliases not listed).
    pub valid: Vec<String>,
}

impl std::fmt::Display for UnknownName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "unknown {} `{}`; valid: {}",
            self.kind,
            self.given,
            self.valid.join(", ")
        )
    }
}

impl std::error::Error for UnknownName {}

/// Parses one of `E`'s names or aliases (blanks trimmed, ASCII case ignored).
///
/// # Errors
/// [`UnknownName`], listing the valid names.
pub fn parse<E: Named>(text: &str) -> Result<E, UnknownName> {
    let given = text.trim();
    E::from_str(given, true).map_err(|_| UnknownName {
        kind: E::KIND,
        given: given.to_owned(),
        valid: E::value_variants()
            .iter()
            .filter_map(ValueEnum::to_possible_value)
            .filter(|p| !p.is_hide_set())
            .map(|p| p.get_name().to_owned())
            .collect(),
    })
}

/// The canonical name of `value` (what [`parse`] accepts and the help lists).
pub fn name_of<E: ValueEnum>(value: &E) -> String {
    value
        .to_possible_value()
        .map(|p| p.get_name().to_owned())
        .unwrap_or_default()
}

/// A value that settings give by name: its canonical name, and the parser of its names and
/// aliases. Every [`Named`] is one; other crates' types with names of their own (the
/// activation, the Runge–Kutta method) implement it beside the settings.
pub trait ByName: Sized {
    /// An unknown name; its message names the kind and the valid names.
    type Err: std::error::Error + Send + Sync + 'static;

    /// The canonical name (what the settings file holds).
    fn canonical_name(&self) -> String;

    /// Parses a name or an alias.
    ///
    /// # Errors
    /// An unknown name.
    fn parse_name(text: &str) -> Result<Self, Self::Err>;
}

impl<E: Named> ByName for E {
    type Err = UnknownName;

    fn canonical_name(&self) -> String {
        name_of(self)
    }

    fn parse_name(text: &str) -> Result<Self, UnknownName> {
        parse(text)
    }
}

/// Parses a [`ByName`] value: the value parser of a flag of a type without a [`NameParser`].
///
/// # Errors
/// An unknown name.
pub fn parse_by_name<T: ByName>(text: &str) -> Result<T, T::Err> {
    T::parse_name(text)
}

/// Serde of a [`ByName`] field as its canonical name, `#[serde(with = "names::by_name")]`:
/// written as [`ByName::canonical_name`], read by [`ByName::parse_name`] (so an alias reads as
/// its value, and an unknown name is an error listing the valid ones).
pub mod by_name {
    use serde::de::Error as _;
    use serde::{Deserialize, Deserializer, Serializer};

    use super::ByName;

    /// Writes the canonical name.
    ///
    /// # Errors
    /// The serialiser's.
    pub fn serialize<T: ByName, S: Serializer>(
        value: &T,
        serializer: S,
    ) -> Result<S::Ok, S::Error> {
        serializer.serialize_str(&value.canonical_name())
    }

    /// Reads a string and parses it as a name or alias.
    ///
    /// # Errors
    /// Not a string; an unknown name.
    pub fn deserialize<'de, T: ByName, D: Deserializer<'de>>(
        deserializer: D,
    ) -> Result<T, D::Error> {
        let text = String::deserialize(deserializer)?;
        T::parse_name(&text).map_err(D::Error::custom)
    }
}

/// The clap value parser of a [`Named`] flag: [`parse`] for the value, `E`'s names for the
/// help's possible values.
#[derive(Debug)]
pub struct NameParser<E>(PhantomData<fn() -> E>);

impl<E> Clone for NameParser<E> {
    fn clone(&self) -> Self {
        Self(PhantomData)
    }
}

impl<E: Named> NameParser<E> {
    /// The parser of `E`.
    pub fn new() -> Self {
        Self(PhantomData)
    }
}

impl<E: Named> Default for NameParser<E> {
    fn default() -> Self {
        Self::new()
    }
}

impl<E: Named> TypedValueParser for NameParser<E> {
    type Value = E;

    fn parse_ref(&self, cmd: &Command, arg: Option<&Arg>, value: &OsStr) -> Result<E, clap::Error> {
        // A plain `fn(&str) -> Result` parser formats the error as clap does for any invalid
        // value: it names the flag and the value, then gives our message.
        let parse: fn(&str) -> Result<E, UnknownName> = parse::<E>;
        parse.parse_ref(cmd, arg, value)
    }

    fn possible_values(&self) -> Option<Box<dyn Iterator<Item = PossibleValue> + '_>> {
        Some(Box::new(
            E::value_variants()
                .iter()
                .filter_map(ValueEnum::to_possible_value),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
    enum Colour {
        Red,
        #[value(alias = "grey")]
        Gray,
        DarkBlue,
    }

    impl Named for Colour {
        const KIND: &'static str = "colour";
    }

    #[test]
    fn names_aliases_case_and_blanks() {
        assert_eq!(parse::<Colour>("red"), Ok(Colour::Red));
        assert_eq!(parse::<Colour>(" GREY "), Ok(Colour::Gray));
        assert_eq!(parse::<Colour>("dark-blue"), Ok(Colour::DarkBlue));
        assert_eq!(name_of(&Colour::DarkBlue), "dark-blue");
    }

    #[test]
    fn an_unknown_name_lists_the_valid_ones_without_aliases() {
        let err = parse::<Colour>(" green").unwrap_err();
        assert_eq!(
            err.to_string(),
            "unknown colour `green`; valid: red, gray, dark-blue"
        );
    }

    #[derive(Debug, PartialEq, serde::Serialize, serde::Deserialize)]
    struct Paint {
        #[serde(with = "by_name")]
        colour: Colour,
    }

    #[test]
    fn a_field_by_name_writes_the_canonical_name_and_reads_aliases() {
        let paint = Paint {
            colour: Colour::DarkBlue,
        };
        let text = serde_json::to_string(&paint).unwrap();
        assert_eq!(text, r#"{"colour":"dark-blue"}"#);
        assert_eq!(serde_json::from_str::<Paint>(&text).unwrap(), paint);
        let grey: Paint = serde_json::from_str(r#"{"colour":" Grey"}"#).unwrap();
        assert_eq!(grey.colour, Colour::Gray);
        let err = serde_json::from_str::<Paint>(r#"{"colour":"green"}"#).unwrap_err();
        assert!(
            err.to_string()
                .contains("unknown colour `green`; valid: red, gray, dark-blue"),
            "{err}"
        );
        let err = serde_json::from_str::<Paint>(r#"{"colour":3}"#).unwrap_err();
        assert!(err.to_string().contains("expected a string"), "{err}");
    }

    #[test]
    fn the_flag_parser_uses_the_same_function() {
        let cmd = Command::new("t").arg(
            Arg::new("colour")
                .long("colour")
                .value_parser(NameParser::<Colour>::new()),
        );
        let m = cmd
            .clone()
            .try_get_matches_from(["t", "--colour", "Grey"])
            .unwrap();
        assert_eq!(m.get_one::<Colour>("colour"), Some(&Colour::Gray));
        let err = cmd
            .try_get_matches_from(["t", "--colour", "green"])
            .unwrap_err();
        assert_eq!(err.kind(), clap::error::ErrorKind::ValueValidation);
        assert!(
            err.to_string()
                .contains("unknown colour `green`; valid: red, gray, dark-blue"),
            "{err}"
        );
    }
}
