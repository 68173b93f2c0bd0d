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

/// A value enum with dsdnet's names: the derives every one has (`Clone`, `Copy`, `Debug`,
/// `PartialEq`, `Eq`, serde's `Serialize` and `Deserialize`, strum's `IntoStaticStr`,
/// `EnumIter` and `VariantNames`), kebab-case names in files and on the command line, and,
/// with `: "what"` after the name, `FromStr` through [`parse`] ([`impl_from_str!`]). Further
/// derives and attributes go before `enum` and on the variants as usual. The crate that uses
/// it depends on `serde` and `strum` itself.
///
/// ```
/// names::value_enum! {
///     /// How the learning rate moves.
///     #[derive(Default)]
///     pub enum Schedule: "schedule" {
///         /// Constant.
///         #[default]
///         Plateau,
///         /// Down to a hundredth.
///         Cosine,
///         WarmRestarts,
///     }
/// }
/// assert_eq!("warm-restarts".parse(), Ok(Schedule::WarmRestarts));
/// assert_eq!(serde_json::to_string(&Schedule::Cosine).unwrap(), "\"cosine\"");
/// assert_eq!(Schedule::default(), Schedule::Plateau);
/// ```
#[macro_export]
macro_rules! value_enum {
    (
        $(#[$meta:meta])*
        $vis:vis enum $name:ident : $what:literal { $($body:tt)* }
    ) => {
        $crate::value_enum! { $(#[$meta])* $vis enum $name { $($body)* } }
        $crate::impl_from_str!($name, $what);
    };
    (
        $(#[$meta:meta])*
        $vis:vis enum $name:ident { $($body:tt)* }
    ) => {
        $(#[$meta])*
        #[derive(
            Clone,
            Copy,
            Debug,
            PartialEq,
            Eq,
            ::serde::Serialize,
            ::serde::Deserialize,
            ::strum::IntoStaticStr,
            ::strum::EnumIter,
            ::strum::VariantNames,
        )]
        #[serde(rename_all = "kebab-case")]
        #[strum(serialize_all = "kebab-case")]
        $vis enum $name { $($body)* }
    };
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
