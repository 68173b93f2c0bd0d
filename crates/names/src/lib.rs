//! Names of dsdnet's value enums (tasks, presets, schedules, ...): every enum derives strum's
//! `IntoStaticStr`, `EnumIter` and `VariantNames` with kebab-case names, and parses through
//! [`parse`], so a command-line flag, a stored file and a message all use the same names and
//! an unknown one gets the same message everywhere:
//!
//! ```
//! #[derive(Clone, Copy, Debug, PartialEq, strum::IntoStaticStr, strum::EnumIter, strum::VariantNames)]
//! #[strum(serialize_all = "kebab-case")]
//! enum Schedule {
//!     Plateau,
//!     Cosine,
//! }
//! names::impl_from_str!(Schedule, "schedule");
//!
//! assert_eq!("cosine".parse::<Schedule>(), Ok(Schedule::Cosine));
//! let err = "linear".parse::<Schedule>().unwrap_err();
//! assert_eq!(err.given, "linear");
//! assert_eq!(err.to_string(), "unknown schedule 'linear' (expected plateau or cosine)");
//! ```

use strum::{IntoEnumIterator, VariantNames};

/// A name that is none of an enum's.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown {what} '{given}' (expected {})", or_list(expected))]
pub struct UnknownName {
    /// What the name was meant to be ("schedule", "preset", ...).
    pub what: &'static str,
    /// The name given.
    pub given: String,
    /// Every name that would have been taken.
    pub expected: &'static [&'static str],
}

/// `a`, `a or b`, `a, b or c`.
///
/// ```
/// assert_eq!(names::or_list(&["a", "b", "c"]), "a, b or c");
/// ```
pub fn or_list(names: &[&str]) -> String {
    match names.split_last() {
        Some((last, [])) => (*last).to_owned(),
        Some((last, rest)) => format!("{} or {last}", rest.join(", ")),
        None => String::new(),
    }
}

/// The value named `name`, if there is one.
pub fn find<E>(name: &str) -> Option<E>
where
    E: IntoEnumIterator + Copy + Into<&'static str>,
{
    E::iter().find(|&e| e.into() == name)
}

/// The value named `name`, or an [`UnknownName`] that lists the names of `E` for `what`.
pub fn parse<E>(what: &'static str, name: &str) -> Result<E, UnknownName>
where
    E: IntoEnumIterator + VariantNames + Copy + Into<&'static str>,
{
    find(name).ok_or_else(|| UnknownName {
        what,
        given: name.to_owned(),
        expected: E::VARIANTS,
    })
}

/// `FromStr` through [`parse`] for an enum with strum's `IntoStaticStr`, `EnumIter` and
/// `VariantNames`: `impl_from_str!(Type, "what it is")`.
#[macro_export]
macro_rules! impl_from_str {
    ($ty:ty, $what:literal) => {
        impl ::std::str::FromStr for $ty {
            type Err = $crate::UnknownName;
            fn from_str(s: &str) -> ::std::result::Result<Self, Self::Err> {
                $crate::parse($what, s)
            }
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(
        Clone, Copy, Debug, PartialEq, strum::IntoStaticStr, strum::EnumIter, strum::VariantNames,
    )]
    #[strum(serialize_all = "kebab-case")]
    enum Kind {
        One,
        TwoWords,
    }
    impl_from_str!(Kind, "kind");

    #[test]
    fn or_list_joins_names() {
        assert_eq!(or_list(&[]), "");
        assert_eq!(or_list(&["a"]), "a");
        assert_eq!(or_list(&["a", "b"]), "a or b");
        assert_eq!(or_list(&["a", "b", "c"]), "a, b or c");
    }

    #[test]
    fn every_name_parses_back_and_others_are_refused() {
        for k in <Kind as IntoEnumIterator>::iter() {
            let name: &str = k.into();
            assert_eq!(name.parse::<Kind>(), Ok(k));
        }
        assert_eq!("two-words".parse::<Kind>(), Ok(Kind::TwoWords));
        let err = "TwoWords".parse::<Kind>().unwrap_err();
        assert_eq!(
            err,
            UnknownName {
                what: "kind",
                given: "TwoWords".into(),
                expected: &["one", "two-words"],
            }
        );
        assert_eq!(
            err.to_string(),
            "unknown kind 'TwoWords' (expected one or two-words)"
        );
        assert_eq!(find::<Kind>(""), None);
    }
}
