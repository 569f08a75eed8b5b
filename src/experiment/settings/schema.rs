//! The declaration machinery of settings: what kind of value a key takes ([`Kind`]),
//! one key's declaration ([`KeySpec`]), how a typed field converts from and to TOML
//! ([`Setting`]), and `settings_section!`, which declares a section's
//! typed struct, its defaults and its [`KeySpec`]s from one list, so each key is written
//! once. The sections themselves are in [`super::sections`].

use std::fmt;

use toml::Value;

use super::error::ConfigError;
use crate::choice::Choice;

/// What kind of value a setting takes, with its allowed range.
#[derive(Debug, Clone, Copy)]
pub enum Kind {
    /// A real number in `[min, max]` (or `(min, max]` when `min_open`); infinite
    /// values only when `max` is infinite and `inf_ok`.
    Float {
        /// Lower bound.
        min: f64,
        /// Upper bound.
        max: f64,
        /// Whether `min` itself is excluded.
        min_open: bool,
        /// Whether `+inf` is allowed (e.g. "no clipping").
        inf_ok: bool,
    },
    /// An integer in `[min, max]`.
    Int {
        /// Lower bound.
        min: i64,
        /// Upper bound.
        max: i64,
    },
    /// `true` or `false`.
    Bool,
    /// One of a list of names: the canonical names (for messages) and whether a
    /// name is accepted (canonical or alias).
    Choice {
        /// The canonical names.
        names: fn() -> Vec<&'static str>,
        /// Whether a name is accepted.
        accepts: fn(&str) -> bool,
    },
    /// A positive real number or a non-empty list of them (one per dimension).
    PerDim,
}

impl fmt::Display for Kind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Kind::Float {
                min,
                max,
                min_open,
                inf_ok,
            } => {
                // Within f32's range: every value is used in f32 somewhere.
                let lo = if min_open { "(" } else { "[" };
                let min = min.max(-F32_MAX);
                let max = if inf_ok && max.is_infinite() {
                    max
                } else {
                    max.min(F32_MAX)
                };
                write!(f, "a number in {lo}{}, {}]", fmt_num(min), fmt_num(max))
            }
            Kind::Int { min, max } => {
                if max == i64::MAX {
                    write!(f, "an integer >= {min}")
                } else {
                    write!(f, "an integer in [{min}, {max}]")
                }
            }
            Kind::Bool => write!(f, "true or false"),
            Kind::Choice { names, .. } => write!(f, "one of {}", names().join(", ")),
            Kind::PerDim => write!(
                f,
                "a positive number or a list of positive numbers (each in [1.2e-38, 3.4e38]), e.g. [0.1, 0.1, 0.53, 0.53]"
            ),
        }
    }
}

fn fmt_num(x: f64) -> String {
    if x == f64::INFINITY {
        "inf".into()
    } else if x == f64::NEG_INFINITY {
        "-inf".into()
    } else if x.abs() >= 1e15 || (x != 0.0 && x.abs() < 1e-4) {
        // Bounds such as f32's largest, 3.4e38, rather than 39 digits.
        format!("{x:.1e}")
    } else {
        format!("{x}")
    }
}

/// A real number in `[min, max]`, finite.
pub const fn float(min: f64, max: f64) -> Kind {
    Kind::Float {
        min,
        max,
        min_open: false,
        inf_ok: false,
    }
}
/// A finite real number `> 0`.
pub const fn pos() -> Kind {
    Kind::Float {
        min: 0.0,
        max: f64::INFINITY,
        min_open: true,
        inf_ok: false,
    }
}
/// The largest `f32`, the bound of settings the knownness uses in `f32`.
pub const F32_MAX: f64 = f32::MAX as f64;
/// A real number `> 0` that fits in an `f32`.
pub const fn pos_f32() -> Kind {
    Kind::Float {
        min: 0.0,
        max: F32_MAX,
        min_open: true,
        inf_ok: false,
    }
}
/// A real number `>= 0` that fits in an `f32`.
pub const fn nonneg_f32() -> Kind {
    float(0.0, F32_MAX)
}
/// A real number `> 0`, `inf` allowed.
pub const fn pos_or_inf() -> Kind {
    Kind::Float {
        min: 0.0,
        max: f64::INFINITY,
        min_open: true,
        inf_ok: true,
    }
}
/// A finite real number `>= 0`.
pub const fn nonneg() -> Kind {
    float(0.0, f64::INFINITY)
}
/// Any finite real number.
pub const fn real() -> Kind {
    float(f64::NEG_INFINITY, f64::INFINITY)
}
/// An integer `>= min`.
pub const fn int(min: i64) -> Kind {
    Kind::Int { min, max: i64::MAX }
}
/// An integer in `[min, max]`: settings that drive time or threads, whose end a
/// mistyped value would put out of reach.
pub const fn int_to(min: i64, max: i64) -> Kind {
    Kind::Int { min, max }
}
/// The most threads `run.threads` takes on any machine (a machine's own limit is 4
/// times its cores).
pub const MAX_THREADS: usize = 1024;
/// One of a choice's names.
pub const fn choice<C: Choice>() -> Kind {
    Kind::Choice {
        names: crate::choice::canonical_names::<C>,
        accepts: crate::choice::accepts::<C>,
    }
}

/// One declared setting.
#[derive(Debug, Clone, Copy)]
pub struct KeySpec {
    /// Full key, `section.name`.
    pub key: &'static str,
    /// Type and range.
    pub kind: Kind,
    /// What it does (the field's doc comment).
    pub doc: &'static str,
}

impl KeySpec {
    /// Checks one value against the declaration; the error names the key, the value
    /// and what is allowed.
    pub fn check(&self, v: &Value) -> Result<(), ConfigError> {
        let ok = match self.kind {
            Kind::Float {
                min,
                max,
                min_open,
                inf_ok,
            } => match number(v) {
                Some(x) => {
                    let lo_ok = if min_open { x > min } else { x >= min };
                    let finite_ok = x.is_finite() || (inf_ok && x == f64::INFINITY);
                    // The range shown is f32's: beyond it is out of range; a value that
                    // f32 rounds to 0 or a subnormal gets its own message.
                    let in_range = finite_ok && lo_ok && x <= max;
                    let too_large = x.is_finite() && x.abs() > F32_MAX;
                    if in_range && !too_large && x.is_finite() && !fits_f32(x) {
                        return Err(self.not_f32(v));
                    }
                    in_range && !too_large
                }
                None => false,
            },
            Kind::Int { min, max } => matches!(v, Value::Integer(i) if *i >= min && *i <= max),
            Kind::Bool => matches!(v, Value::Boolean(_)),
            Kind::Choice { accepts, .. } => matches!(v, Value::String(s) if accepts(s)),
            Kind::PerDim => {
                let one = |x: &Value| number(x).is_some_and(|f| f > 0.0 && fits_f32(f));
                match v {
                    Value::Array(a) => !a.is_empty() && a.iter().all(one),
                    x => one(x),
                }
            }
        };
        if ok {
            Ok(())
        } else {
            Err(self.bad(v))
        }
    }

    /// The error for a value in the declared range that f32, the type it is used in,
    /// makes 0, infinite or imprecise (subnormal).
    fn not_f32(&self, v: &Value) -> ConfigError {
        ConfigError::BadValue {
            key: self.key.into(),
            value: show(v),
            expected: format!(
                "{}, and 0 or at least 1.2e-38 in magnitude: it is used as a 32-bit float, where it would be 0 or lose its precision",
                self.kind
            ),
        }
    }

    /// The error for a value that does not fit.
    pub fn bad(&self, v: &Value) -> ConfigError {
        ConfigError::BadValue {
            key: self.key.into(),
            value: show(v),
            expected: self.kind.to_string(),
        }
    }

    /// The doc comment without its leading space.
    pub fn doc(&self) -> &'static str {
        self.doc.trim()
    }
}

/// Whether `x` keeps its meaning in f32: finite there, and 0 or normal (not rounded to
/// 0 or to a subnormal with few significant bits).
pub fn fits_f32(x: f64) -> bool {
    let y = x as f32;
    y.is_finite() && (x == 0.0 || y.is_normal())
}

/// A TOML value as a user wrote it (strings quoted), cut to a readable length.
pub fn show(v: &Value) -> String {
    let text = match v {
        Value::String(s) => format!("\"{s}\""),
        Value::Float(x) if x.is_finite() && *x != 0.0 && (x.abs() >= 1e15 || x.abs() < 1e-4) => {
            format!("{x:e}")
        }
        other => other.to_string(),
    };
    const MAX: usize = 60;
    if text.chars().count() > MAX {
        let cut: String = text.chars().take(MAX - 1).collect();
        format!("{cut}… ({} characters)", text.chars().count())
    } else {
        text
    }
}

fn number(v: &Value) -> Option<f64> {
    match v {
        Value::Float(x) => Some(*x),
        Value::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

/// A typed setting field: converts from a (checked) TOML value and back.
pub trait Setting: Sized {
    /// The value, or None when the TOML value has another type.
    fn from_value(v: &Value) -> Option<Self>;
    /// The TOML value (what `config.toml` holds).
    fn to_value(&self) -> Value;
}

impl Setting for f64 {
    fn from_value(v: &Value) -> Option<Self> {
        number(v)
    }
    fn to_value(&self) -> Value {
        Value::Float(*self)
    }
}

/// An integer as TOML holds it; one beyond TOML's range becomes a float, which no
/// integer setting accepts, so checking names it instead of capping it silently.
fn integer_value(x: u64) -> Value {
    match i64::try_from(x) {
        Ok(i) => Value::Integer(i),
        Err(_) => Value::Float(x as f64),
    }
}

impl Setting for usize {
    fn from_value(v: &Value) -> Option<Self> {
        v.as_integer().and_then(|i| usize::try_from(i).ok())
    }
    fn to_value(&self) -> Value {
        integer_value(*self as u64)
    }
}

impl Setting for u64 {
    fn from_value(v: &Value) -> Option<Self> {
        v.as_integer().and_then(|i| u64::try_from(i).ok())
    }
    fn to_value(&self) -> Value {
        integer_value(*self)
    }
}

impl Setting for bool {
    fn from_value(v: &Value) -> Option<Self> {
        v.as_bool()
    }
    fn to_value(&self) -> Value {
        Value::Boolean(*self)
    }
}

/// A named choice as TOML holds it: its name. (One impl per type: the `Choice` trait
/// lives in `doie-base`, so a blanket impl would overlap the numbers'.)
macro_rules! choice_settings {
    ($($ty:ty),* $(,)?) => {$(
        impl $crate::experiment::settings::schema::Setting for $ty {
            fn from_value(v: &toml::Value) -> Option<Self> {
                v.as_str().and_then(<$ty as $crate::choice::Choice>::from_name)
            }
            fn to_value(&self) -> toml::Value {
                toml::Value::String($crate::choice::Choice::name(*self).to_string())
            }
        }
    )*};
}
pub(crate) use choice_settings;

/// A factor per dimension: one number for every dimension, or one each.
#[derive(Debug, Clone, PartialEq)]
pub enum PerDim {
    /// The same factor for every dimension.
    All(f64),
    /// One factor per dimension.
    Each(Vec<f64>),
}

impl PerDim {
    /// The factors for `n` dimensions, or None when a list has another length.
    pub fn resolve(&self, n: usize) -> Option<Vec<f64>> {
        match self {
            PerDim::All(x) => Some(vec![*x; n]),
            PerDim::Each(v) if v.len() == n => Some(v.clone()),
            PerDim::Each(_) => None,
        }
    }
}

impl Setting for PerDim {
    fn from_value(v: &Value) -> Option<Self> {
        match v {
            Value::Array(a) => a
                .iter()
                .map(number)
                .collect::<Option<_>>()
                .map(PerDim::Each),
            x => number(x).map(PerDim::All),
        }
    }
    fn to_value(&self) -> Value {
        match self {
            PerDim::All(x) => Value::Float(*x),
            PerDim::Each(v) => Value::Array(v.iter().map(|&x| Value::Float(x)).collect()),
        }
    }
}

/// Declares a settings section: a struct with one public field per key, its
/// `Default` (the key's default), its [`KeySpec`]s (`KEYS`, in declaration order) and
/// by-name access (`set`, `get`) for files and `--set`. Each entry is
///
/// ```text
/// /// doc (the key's description)
/// name: Type = default, kind;
/// ```
macro_rules! settings_section {
    ($(#[doc = $sdoc:literal])* $Name:ident, $sec:literal {
        $( #[doc = $doc:literal] $field:ident : $ty:ty = $default:expr, $kind:expr; )*
    }) => {
        $(#[doc = $sdoc])*
        #[derive(Debug, Clone, PartialEq)]
        pub struct $Name {
            $( #[doc = $doc] pub $field: $ty, )*
        }

        impl Default for $Name {
            fn default() -> Self {
                $Name { $( $field: $default, )* }
            }
        }

        impl $Name {
            /// The section's name in files and keys.
            pub const SECTION: &'static str = $sec;
            /// Every key of the section, in declaration order.
            pub const KEYS: &'static [$crate::experiment::settings::schema::KeySpec] = &[
                $( $crate::experiment::settings::schema::KeySpec {
                    key: concat!($sec, ".", stringify!($field)),
                    kind: $kind,
                    doc: $doc,
                }, )*
            ];

            /// Sets the field `name` from a TOML value (checked against its
            /// declaration); `Ok(false)` when the section has no such key.
            pub fn set(
                &mut self,
                name: &str,
                v: &toml::Value,
            ) -> Result<bool, $crate::experiment::settings::error::ConfigError> {
                use $crate::experiment::settings::schema::Setting as _;
                let mut i = 0usize;
                $(
                    if name == stringify!($field) {
                        let spec = &Self::KEYS[i];
                        spec.check(v)?;
                        self.$field = <$ty>::from_value(v).ok_or_else(|| spec.bad(v))?;
                        return Ok(true);
                    }
                    i += 1;
                )*
                let _ = i;
                Ok(false)
            }

            /// The field `name` as a TOML value.
            pub fn get(&self, name: &str) -> Option<toml::Value> {
                use $crate::experiment::settings::schema::Setting as _;
                $( if name == stringify!($field) { return Some(self.$field.to_value()); } )*
                None
            }
        }
    };
}
pub(crate) use settings_section;

/// Levenshtein distance, for "did you mean" hints.
pub fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = vec![i + 1; b.len() + 1];
        for (j, &cb) in b.iter().enumerate() {
            cur[j + 1] = (prev[j] + usize::from(ca != cb))
                .min(prev[j + 1] + 1)
                .min(cur[j] + 1);
        }
        prev = cur;
    }
    prev[b.len()]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(kind: Kind) -> KeySpec {
        KeySpec {
            key: "s.k",
            kind,
            doc: " doc",
        }
    }

    #[test]
    fn kinds_check_their_edges_and_say_what_is_allowed() {
        let f = |x: f64| Value::Float(x);
        let p = spec(pos());
        assert!(p.check(&f(1e-30)).is_ok() && p.check(&f(0.0)).is_err());
        assert!(p.check(&f(f64::INFINITY)).is_err() && p.check(&f(f64::NAN)).is_err());
        assert_eq!(pos().to_string(), "a number in (0, 3.4e38]");
        // Values that f32 makes 0, infinite or subnormal are refused, saying why.
        let e = p.check(&f(1e-50)).unwrap_err().to_string();
        assert!(e.contains("1.2e-38") && e.contains("32-bit float"), "{e}");
        assert!(p.check(&f(1e-39)).is_err() && p.check(&f(1e39)).is_err());
        assert!(spec(real()).check(&f(-1e300)).is_err());
        assert_eq!(real().to_string(), "a number in [-3.4e38, 3.4e38]");
        assert!(spec(Kind::PerDim).check(&f(1e-40)).is_err());
        let pi = spec(pos_or_inf());
        assert!(pi.check(&f(f64::INFINITY)).is_ok() && pi.check(&f(f64::NEG_INFINITY)).is_err());
        assert_eq!(pos_or_inf().to_string(), "a number in (0, inf]");
        assert!(pi.check(&f(1e300)).is_err(), "finite values fit in f32");
        let p32 = spec(pos_f32());
        assert!(p32.check(&f(F32_MAX)).is_ok() && p32.check(&f(1e39)).is_err());
        assert!(p32.check(&f(0.0)).is_err());
        assert_eq!(pos_f32().to_string(), "a number in (0, 3.4e38]");
        let n32 = spec(nonneg_f32());
        assert!(n32.check(&f(0.0)).is_ok() && n32.check(&f(1e39)).is_err());
        let u = spec(float(0.0, 1.0));
        assert!(u.check(&f(0.0)).is_ok() && u.check(&f(1.0)).is_ok() && u.check(&f(1.01)).is_err());
        assert!(u.check(&Value::Integer(1)).is_ok(), "integers are numbers");
        assert!(u.check(&Value::String("0.5".into())).is_err());
        let i = spec(int(1));
        assert!(i.check(&Value::Integer(1)).is_ok() && i.check(&Value::Integer(0)).is_err());
        assert!(i.check(&f(2.0)).is_err(), "a float is not an integer");
        assert_eq!(int(1).to_string(), "an integer >= 1");
        let d = spec(Kind::PerDim);
        assert!(d
            .check(&Value::Array(vec![f(0.1), Value::Integer(2)]))
            .is_ok());
        assert!(d.check(&Value::Array(vec![])).is_err() && d.check(&f(-1.0)).is_err());
        let e = d
            .check(&Value::String("1,2".into()))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("s.k") && e.contains("\"1,2\"") && e.contains("[0.1, 0.1"),
            "{e}"
        );
        assert_eq!(spec(Kind::Bool).doc(), "doc");
        // Echoed values are cut to a readable length.
        let long = Value::String("x".repeat(5000));
        let e = spec(Kind::Bool).check(&long).unwrap_err().to_string();
        assert!(e.len() < 200 && e.contains("5002 characters"), "{e}");
    }

    #[test]
    fn per_dimension_factors_resolve_or_refuse() {
        assert_eq!(PerDim::All(2.0).resolve(3), Some(vec![2.0; 3]));
        assert_eq!(
            PerDim::Each(vec![1.0, 2.0]).resolve(2),
            Some(vec![1.0, 2.0])
        );
        assert_eq!(PerDim::Each(vec![1.0, 2.0]).resolve(3), None);
        // Counts beyond TOML's integers do not pass as integers.
        assert_eq!(u64::MAX.to_value(), Value::Float(u64::MAX as f64));
        assert!(spec(int(0)).check(&u64::MAX.to_value()).is_err());
        assert_eq!(7u64.to_value(), Value::Integer(7));
    }
}
