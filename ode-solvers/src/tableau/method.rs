//! The [`Method`] names of the shipped tableaus and their parsing.

use std::fmt;
use std::str::FromStr;

use super::Tableau;

/// The eleven methods by name (torchdiffeq spellings).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Method {
    /// `euler`: forward Euler, order 1.
    Euler,
    /// `midpoint`: explicit midpoint, order 2.
    Midpoint,
    /// `heun2`: Heun's method, order 2.
    Heun2,
    /// `heun3`: Heun's third-order method.
    Heun3,
    /// `rk4` (alias `rk4-38`): Kutta's 3/8 rule, order 4 (torchdiffeq's `rk4`).
    Rk4,
    /// `rk4-classic`: the classic RK4.
    Rk4Classic,
    /// `adaptive-heun`: Heun–Euler 2(1).
    AdaptiveHeun,
    /// `fehlberg2`: Fehlberg 2(1).
    Fehlberg2,
    /// `bosh3`: Bogacki–Shampine 3(2).
    Bosh3,
    /// `dopri5`: Dormand–Prince 5(4).
    Dopri5,
    /// `dopri8`: Dormand–Prince 8(7), 13 stages.
    Dopri8,
}

impl Method {
    /// Every method, fixed-step ones first.
    pub const ALL: [Method; 11] = [
        Method::Euler,
        Method::Midpoint,
        Method::Heun2,
        Method::Heun3,
        Method::Rk4,
        Method::Rk4Classic,
        Method::AdaptiveHeun,
        Method::Fehlberg2,
        Method::Bosh3,
        Method::Dopri5,
        Method::Dopri8,
    ];

    /// The name as torchdiffeq spells it (what [`FromStr`] accepts).
    pub fn name(self) -> &'static str {
        match self {
            Method::Euler => "euler",
            Method::Midpoint => "midpoint",
            Method::Heun2 => "heun2",
            Method::Heun3 => "heun3",
            Method::Rk4 => "rk4",
            Method::Rk4Classic => "rk4-classic",
            Method::AdaptiveHeun => "adaptive-heun",
            Method::Fehlberg2 => "fehlberg2",
            Method::Bosh3 => "bosh3",
            Method::Dopri5 => "dopri5",
            Method::Dopri8 => "dopri8",
        }
    }

    /// The method's Butcher tableau.
    pub fn tableau(self) -> Tableau {
        match self {
            Method::Euler => Tableau::euler(),
            Method::Midpoint => Tableau::midpoint(),
            Method::Heun2 => Tableau::heun2(),
            Method::Heun3 => Tableau::heun3(),
            Method::Rk4 => Tableau::rk4_three_eighths(),
            Method::Rk4Classic => Tableau::rk4_classic(),
            Method::AdaptiveHeun => Tableau::adaptive_heun(),
            Method::Fehlberg2 => Tableau::fehlberg2(),
            Method::Bosh3 => Tableau::bosh3(),
            Method::Dopri5 => Tableau::dopri5(),
            Method::Dopri8 => Tableau::dopri8(),
        }
    }

    /// True for the embedded pairs (adaptive step size), read off the tableau.
    pub fn is_adaptive(self) -> bool {
        self.tableau().is_adaptive()
    }

    /// The embedded pairs among [`Method::ALL`], in that order.
    pub fn adaptive() -> impl Iterator<Item = Method> {
        Method::ALL.into_iter().filter(|m| m.is_adaptive())
    }

    /// The names of the embedded pairs, comma separated (for error messages).
    pub fn adaptive_names() -> String {
        Method::adaptive()
            .map(Method::name)
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// Other accepted spellings: `rk4-38` names Kutta's 3/8 rule unambiguously (torchdiffeq's
    /// `rk4` is that rule, not the classic RK4).
    pub fn aliases(self) -> &'static [&'static str] {
        match self {
            Method::Rk4 => &["rk4-38"],
            _ => &[],
        }
    }

    /// All valid names, comma separated (for error messages); aliases in parentheses.
    pub fn valid_names() -> String {
        Method::ALL
            .map(|m| match m.aliases() {
                [] => m.name().to_string(),
                a => format!("{} (or {})", m.name(), a.join(", ")),
            })
            .join(", ")
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// An unknown method name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown method `{name}`; valid methods: {}", Method::valid_names())]
pub struct UnknownMethod {
    /// The name that was given.
    pub name: String,
}

impl FromStr for Method {
    type Err = UnknownMethod;

    /// Parses the torchdiffeq spelling (`rk4_classic`/`adaptive_heun` with underscores too)
    /// or an alias (`rk4-38`).
    ///
    /// ```
    /// use ode_solvers::Method;
    /// assert_eq!("rk4-38".parse::<Method>(), Ok(Method::Rk4));
    /// assert_eq!("RK4_classic".parse::<Method>(), Ok(Method::Rk4Classic));
    /// ```
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let norm = s.trim().to_ascii_lowercase().replace('_', "-");
        Method::ALL
            .into_iter()
            .find(|m| m.name() == norm || m.aliases().contains(&norm.as_str()))
            .ok_or_else(|| UnknownMethod {
                name: s.to_string(),
            })
    }
}
