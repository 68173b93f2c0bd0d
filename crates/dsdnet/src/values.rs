//! Value parsers of flags. Flags whose value is one of an enum's names: clap lists the
//! names in `--help` and in its error, from the enum itself (strum's `VariantNames`), and
//! parses through the enum's own `FromStr`, so the message is the library's ("unknown model
//! 'x' (expected dsdnet, ...)"). And `--task` of the commands that make scenes.

use std::ffi::OsStr;
use std::marker::PhantomData;
use std::str::FromStr;

use clap::builder::{PossibleValue, TypedValueParser};
use clap::error::ErrorKind;
use tasks::{TaskError, TaskKind};

/// The value parser of a flag that takes one of `E`'s names:
/// `#[arg(long, value_parser = names::<ModelKind>())]`.
pub fn names<E>() -> Names<E> {
    Names(PhantomData)
}

/// See [`names`].
pub struct Names<E>(PhantomData<E>);

impl<E> Clone for Names<E> {
    fn clone(&self) -> Self {
        Self(PhantomData)
    }
}

impl<E> TypedValueParser for Names<E>
where
    E: FromStr + strum::VariantNames + Clone + Send + Sync + 'static,
    E::Err: std::fmt::Display,
{
    type Value = E;

    fn parse_ref(
        &self,
        cmd: &clap::Command,
        arg: Option<&clap::Arg>,
        value: &OsStr,
    ) -> Result<E, clap::Error> {
        let flag = arg.map(|a| a.to_string()).unwrap_or_default();
        let text = value.to_str().ok_or_else(|| {
            clap::Error::raw(
                ErrorKind::InvalidUtf8,
                format!("invalid UTF-8 in the value of '{flag}'\n"),
            )
            .with_cmd(cmd)
        })?;
        text.parse::<E>().map_err(|e| {
            clap::Error::raw(
                ErrorKind::InvalidValue,
                format!("invalid value '{text}' for '{flag}': {e}\n"),
            )
            .with_cmd(cmd)
        })
    }

    fn possible_values(&self) -> Option<Box<dyn Iterator<Item = PossibleValue> + '_>> {
        Some(Box::new(E::VARIANTS.iter().map(PossibleValue::new)))
    }
}

/// `--task`: a synthetic task (`TaskKind::ALL`). `recorded` names a task too (the one of
/// imported data), but it cannot be generated: it is refused here with the reason.
pub fn synthetic_task(s: &str) -> std::result::Result<TaskKind, TaskError> {
    TaskKind::parse_synthetic(s)
}

#[cfg(test)]
mod tests {
    use clap::{CommandFactory, Parser};

    #[test]
    fn flags_list_their_names_and_keep_the_library_message() {
        let err = match crate::Cli::try_parse_from([
            "dsdnet", "train", "--data", "d", "--out", "o", "--model", "resnet",
        ]) {
            Err(e) => e.to_string(),
            Ok(_) => panic!("an unknown model parsed"),
        };
        assert!(
            err.contains("unknown model 'resnet' (expected dsdnet, cimednet-eq or cimednet-plus)"),
            "{err}"
        );
        let mut cmd = crate::Cli::command();
        let help = cmd
            .find_subcommand_mut("train")
            .expect("train")
            .render_long_help()
            .to_string();
        assert!(
            help.contains("[possible values: dsdnet, cimednet-eq, cimednet-plus]"),
            "{help}"
        );
        assert!(
            help.contains("[possible values: plateau, cosine]"),
            "{help}"
        );
    }
}
