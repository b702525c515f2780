//! One of a fixed set of names: every setting that takes a name from a closed list (a method, a
//! protocol, a schedule, …) is a [`clap::ValueEnum`], parsed by [`parse`], the one function
//! that command-line flags (through [`NameParser`]) and `config.toml` values share. Parsing
//! trims blanks and ignores ASCII case; an unknown name is an [`UnknownName`] error that lists
//! the valid ones.
//!
//! ```
//! use odemorph::compare::MethodKind;
//! use odemorph::names;
//! assert_eq!(names::parse::<MethodKind>(" SDSEF"), Ok(MethodKind::SdsEf));
//! let err = names::parse::<MethodKind>("gmr").unwrap_err();
//! assert_eq!(err.to_string(), "unknown method `gmr`; valid: ode, sdsef-release, sdsef, dmp");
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
