//! The evaluation file (`EVAL.json`): what was evaluated, the summary and every sample.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use strum::IntoEnumIterator;

use crate::error::Result;
use crate::evaluate::{SampleResult, Summary};

/// Which samples an evaluation used.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, strum::IntoStaticStr, strum::EnumIter,
)]
#[serde(rename_all = "kebab-case")]
#[strum(serialize_all = "kebab-case")]
pub enum EvalPart {
    /// The training split.
    Train,
    /// The validation split.
    Val,
    /// The test split.
    Test,
    /// Freshly generated scenes.
    Fresh,
}

impl EvalPart {
    /// The part's name (`train`, `val`, `test`, `fresh`).
    pub fn name(self) -> &'static str {
        self.into()
    }

    /// The splits of a dataset (every part but `fresh`).
    fn splits() -> impl Iterator<Item = EvalPart> {
        EvalPart::iter().filter(|&p| p != EvalPart::Fresh)
    }
}

/// A split by its name (`validation` also names `val`); `fresh` is not one, it comes with
/// `--fresh N`.
impl std::str::FromStr for EvalPart {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        if s == "validation" {
            return Ok(EvalPart::Val);
        }
        EvalPart::splits().find(|p| p.name() == s).ok_or_else(|| {
            let names: Vec<&str> = EvalPart::splits().map(EvalPart::name).collect();
            format!(
                "unknown split '{s}' (expected {}; fresh scenes come with --fresh N)",
                names::or_list(&names)
            )
        })
    }
}

/// `EVAL.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvalFile {
    /// `dsdnet-eval`.
    pub format: String,
    /// The model evaluated (`DSDNet`, `CIMEDNet(=)`, ..., or the ground truth).
    pub model: String,
    /// The run folder (absent for the ground truth).
    pub run: Option<PathBuf>,
    /// The dataset the samples come from (for fresh scenes: the one whose settings they share).
    pub data: PathBuf,
    /// Which samples.
    pub part: EvalPart,
    /// Seed of the fresh scenes (part `fresh` only).
    pub fresh_seed: Option<u64>,
    /// How the fresh scenes were drawn, where not as the dataset's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fresh_view: Option<crate::EvalView>,
    /// How the predicted segments were executed, where not rolled out offline from their own
    /// starts.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub execution: Option<ExecutionRecord>,
    /// The figures over every sample.
    pub summary: Summary,
    /// Each sample's figures.
    pub samples: Vec<SampleResult>,
    /// The program that wrote the file (`dsdnet VERSION`).
    pub generator: String,
}

/// The executor settings of an evaluation.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ExecutionRecord {
    /// The executor's settings.
    pub options: dmp::ExecutorConfig,
    /// The controller rate, Hz.
    pub rate_hz: f64,
}

impl EvalFile {
    /// The file of an evaluation of `model` on `part` of `data` (`fresh_seed` is kept for
    /// fresh scenes only).
    pub fn new(
        model: &str,
        run: Option<&Path>,
        data: &Path,
        part: EvalPart,
        fresh_seed: u64,
        summary: &Summary,
        samples: &[SampleResult],
    ) -> Self {
        EvalFile {
            format: "dsdnet-eval".into(),
            model: model.into(),
            run: run.map(Path::to_path_buf),
            data: data.to_path_buf(),
            part,
            fresh_seed: (part == EvalPart::Fresh).then_some(fresh_seed),
            fresh_view: None,
            execution: None,
            summary: summary.clone(),
            samples: samples.to_vec(),
            generator: format!("dsdnet {}", env!("CARGO_PKG_VERSION")),
        }
    }
}

/// Writes a file atomically, making its folder ([`fsio::write_atomic`]).
pub fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    Ok(fsio::write_atomic(path, bytes)?)
}

/// Writes pretty JSON atomically ([`fsio::write_json`]).
pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<()> {
    Ok(fsio::write_json(path, value)?)
}
