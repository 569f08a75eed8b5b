//! Named choices: enums whose values are spelled as strings in settings, files and on
//! the command line (a task, a kernel, a method). [`Choice`] gives each one its list of
//! names and one parser, so a name is written once, next to its variant, and an unknown
//! name is an error that lists the allowed ones (never a silent fallback).
//!
//! [`choices!`](crate::choices) implements the trait for an enum from `Variant = "name"`
//! pairs; the first pair is the name that [`Choice::name`] returns, later pairs of the
//! same variant are accepted aliases.

/// An enum whose values have names.
pub trait Choice: Sized + Copy + PartialEq + 'static {
    /// What the choice is (for messages), e.g. "kernel".
    const WHAT: &'static str;
    /// Every value with its canonical name.
    fn all() -> &'static [(&'static str, Self)];
    /// Accepted aliases with their value (empty unless declared).
    fn aliases() -> &'static [(&'static str, Self)] {
        &[]
    }

    /// The canonical name.
    fn name(self) -> &'static str {
        Self::all()
            .iter()
            .find(|(_, v)| *v == self)
            .map(|(n, _)| *n)
            .expect("every variant is listed in choices!")
    }

    /// The value of a name (canonical or alias), exactly as spelled.
    fn from_name(name: &str) -> Option<Self> {
        Self::all()
            .iter()
            .chain(Self::aliases())
            .find(|(n, _)| *n == name)
            .map(|(_, v)| *v)
    }

    /// Parses a name, or says what is allowed.
    fn parse_choice(name: &str) -> Result<Self, UnknownChoice> {
        Self::from_name(name).ok_or_else(|| UnknownChoice {
            what: Self::WHAT,
            name: name.to_string(),
            allowed: canonical_names::<Self>().join(", "),
        })
    }
}

/// The canonical names of a choice, in declaration order.
pub fn canonical_names<C: Choice>() -> Vec<&'static str> {
    C::all().iter().map(|(n, _)| *n).collect()
}

/// Whether `name` is a canonical name or an alias of the choice.
pub fn accepts<C: Choice>(name: &str) -> bool {
    C::from_name(name).is_some()
}

/// A name that is not one of a choice's.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown {what} '{name}'; allowed: {allowed}")]
pub struct UnknownChoice {
    /// What was being chosen.
    pub what: &'static str,
    /// The name given.
    pub name: String,
    /// The allowed names, comma-separated.
    pub allowed: String,
}

/// Implements [`Choice`] for an enum:
///
/// ```
/// #[derive(Debug, Clone, Copy, PartialEq)]
/// enum Side { Left, Right }
/// doie_base::choices!(Side, "side", { Left = "left", Right = "right" } aliases { Left = "l" });
/// use doie_base::choice::Choice;
/// assert_eq!(Side::parse_choice("l").unwrap(), Side::Left);
/// assert_eq!(Side::Right.name(), "right");
/// assert!(Side::parse_choice("up").unwrap_err().to_string().contains("left, right"));
/// ```
#[macro_export]
macro_rules! choices {
    ($ty:ty, $what:literal, { $($var:ident = $name:literal),+ $(,)? }
     $(aliases { $($avar:ident = $aname:literal),* $(,)? })?) => {
        impl $crate::choice::Choice for $ty {
            const WHAT: &'static str = $what;
            fn all() -> &'static [(&'static str, Self)] {
                &[$(($name, <$ty>::$var)),+]
            }
            fn aliases() -> &'static [(&'static str, Self)] {
                &[$($(($aname, <$ty>::$avar)),*)?]
            }
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, Clone, Copy, PartialEq)]
    enum Abc {
        A,
        B,
    }
    crate::choices!(Abc, "letter", { A = "a", B = "b" } aliases { B = "bee" });

    #[test]
    fn names_parse_both_ways_and_unknown_names_list_the_allowed_ones() {
        assert_eq!(canonical_names::<Abc>(), vec!["a", "b"]);
        assert!(accepts::<Abc>("bee") && !accepts::<Abc>("c"));
        assert_eq!(Abc::parse_choice("bee").unwrap(), Abc::B);
        assert_eq!(Abc::B.name(), "b");
        let e = Abc::parse_choice("c").unwrap_err().to_string();
        assert_eq!(e, "unknown letter 'c'; allowed: a, b");
        assert!(Abc::parse_choice("A").is_err(), "names are case-sensitive");
    }
}
