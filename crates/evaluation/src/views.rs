//! Fresh scenes shown another way than the training set's: drawn in the other style, or
//! with one perturbation on every image (`dsdnet evaluate --view`, the robustness tables of
//! `dsdnet reproduce`).

use datasets::{Dataset, DatasetSpec};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use strum::VariantNames;
use tasks::{Perturbation, View};

use crate::error::{EvalError, Result};

/// How a model is shown its fresh scenes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(into = "String", try_from = "String")]
pub enum EvalView {
    /// Pick-and-place scenes drawn in this style (ours or authors-style).
    Drawn(View),
    /// The dataset's own drawing with this perturbation on every image.
    Perturbed(Perturbation),
}

impl EvalView {
    /// Every view that applies to a task: the perturbations, and for pick-and-place both
    /// drawing styles.
    pub fn all_for(task: tasks::TaskKind) -> Vec<EvalView> {
        let pickplace = matches!(
            task,
            tasks::TaskKind::PickplaceFixed | tasks::TaskKind::PickplaceRandom
        );
        let drawn = View::ALL.into_iter().map(EvalView::Drawn);
        let perturbed = Perturbation::ALL.into_iter().map(EvalView::Perturbed);
        if pickplace {
            drawn.chain(perturbed).collect()
        } else {
            perturbed.collect()
        }
    }

    /// The view's name on the command line and in files (`authors-style`, `jpeg`, …).
    pub fn name(self) -> &'static str {
        match self {
            EvalView::Drawn(v) => v.name(),
            EvalView::Perturbed(p) => p.name(),
        }
    }
}

impl std::fmt::Display for EvalView {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for EvalView {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        if let Ok(v) = s.parse::<View>() {
            return Ok(EvalView::Drawn(v));
        }
        s.parse::<Perturbation>()
            .map(EvalView::Perturbed)
            .map_err(|_| {
                let names: Vec<&str> = View::VARIANTS
                    .iter()
                    .chain(Perturbation::VARIANTS)
                    .copied()
                    .collect();
                format!("unknown view '{s}' (expected {})", names::or_list(&names))
            })
    }
}

impl From<EvalView> for String {
    fn from(v: EvalView) -> String {
        v.name().into()
    }
}

impl TryFrom<String> for EvalView {
    type Error = String;
    fn try_from(s: String) -> std::result::Result<Self, String> {
        s.parse()
    }
}

/// Keeps the perturbations' generators apart from the scenes' with the same seed.
const PERTURB_SEED: u64 = 0x9e37_79b9_7f4a_7c15;

/// The settings of `count` fresh scenes like a dataset's (`spec`), drawn with `seed`: what
/// `dsdnet evaluate --fresh N --seed S` and `dsdnet reproduce` evaluate on.
///
/// ```
/// let spec = datasets::DatasetSpec::paper(tasks::TaskKind::Cutting, 1000, 1);
/// let fresh = evaluation::fresh_spec(&spec, 100, 2);
/// assert_eq!((fresh.count, fresh.seed), (100, 2));
/// assert_eq!(fresh.world, spec.world);
/// ```
pub fn fresh_spec(spec: &DatasetSpec, count: usize, seed: u64) -> DatasetSpec {
    let mut fresh = spec.clone();
    fresh.count = count;
    fresh.seed = seed;
    fresh
}

/// `spec`'s scenes as `view` shows them: generated in that style, or generated as the spec
/// says and then perturbed, sample `i` with a generator seeded by the spec's seed and `i`.
pub fn fresh_scenes(
    spec: &DatasetSpec,
    view: Option<EvalView>,
    progress: &(dyn Fn() + Sync),
) -> Result<Dataset> {
    let mut spec = spec.clone();
    if let Some(EvalView::Drawn(style)) = view {
        spec.world
            .set_view(style)
            .map_err(|e| EvalError::Config(format!("view {style:?}: {e}")))?;
    }
    let mut data = datasets::generate(&spec, progress)?;
    if let Some(EvalView::Perturbed(p)) = view {
        perturb(&mut data, p, spec.seed);
    }
    Ok(data)
}

/// Applies `p` to every image of `data`, sample `i` with its own generator from `seed`.
pub fn perturb(data: &mut Dataset, p: Perturbation, seed: u64) {
    let shape = data.manifest().image_shape;
    let plane = shape.iter().product::<usize>();
    if let Some(images) = data.images_mut().into_slice() {
        for (i, image) in images.chunks_mut(plane.max(1)).enumerate() {
            let mut rng = ChaCha8Rng::seed_from_u64(seed ^ PERTURB_SEED);
            rng.set_stream(i as u64);
            p.apply(image, shape, &mut rng);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn value_names_and_messages() {
        use crate::{EvalPart, Experiment, ReproducePreset};
        assert_eq!(
            "x".parse::<EvalView>().unwrap_err(),
            "unknown view 'x' (expected ours, authors-style, frame, jpeg, colour, blur, noise, \
             gradient, vignette, shadow or pitch)"
        );
        assert_eq!(
            "x".parse::<EvalPart>().unwrap_err(),
            "unknown split 'x' (expected train, val or test; fresh scenes come with --fresh N)"
        );
        assert!("fresh".parse::<EvalPart>().is_err());
        assert_eq!("validation".parse::<EvalPart>(), Ok(EvalPart::Val));
        assert_eq!("val".parse::<EvalPart>(), Ok(EvalPart::Val));
        assert_eq!(EvalPart::Fresh.name(), "fresh");
        assert_eq!(
            "x".parse::<Experiment>().unwrap_err(),
            "unknown experiment 'x' (expected cutting, cutting-limited, pickplace-fixed, \
             pickplace-random, real-cutting or all)"
        );
        assert!("all".parse::<Experiment>().is_err());
        for e in Experiment::ALL {
            assert_eq!(e.name().parse::<Experiment>(), Ok(e));
            assert_eq!(e.to_string(), e.name());
        }
        assert_eq!(
            "x".parse::<ReproducePreset>().unwrap_err().to_string(),
            "unknown preset 'x' (expected quick or paper)"
        );
        assert_eq!("paper".parse(), Ok(ReproducePreset::Paper));
    }

    #[test]
    fn names_round_trip_and_the_views_follow_the_task() {
        for task in [tasks::TaskKind::Cutting, tasks::TaskKind::PickplaceRandom] {
            for v in EvalView::all_for(task) {
                assert_eq!(v.name().parse::<EvalView>(), Ok(v));
                let json = serde_json::to_string(&v).unwrap();
                assert_eq!(serde_json::from_str::<EvalView>(&json).unwrap(), v);
            }
        }
        assert_eq!(EvalView::all_for(tasks::TaskKind::Cutting).len(), 9);
        assert_eq!(
            EvalView::all_for(tasks::TaskKind::PickplaceRandom).len(),
            11
        );
        assert!("sepia".parse::<EvalView>().is_err());
    }

    #[test]
    fn a_drawing_style_is_refused_for_cutting_and_perturbed_scenes_keep_their_labels() {
        let spec = DatasetSpec::paper(tasks::TaskKind::Cutting, 4, 1);
        assert!(fresh_scenes(&spec, Some(EvalView::Drawn(View::Authors)), &|| {}).is_err());
        let clean = fresh_scenes(&spec, None, &|| {}).unwrap();
        let noisy = fresh_scenes(
            &spec,
            Some(EvalView::Perturbed(Perturbation::Noise)),
            &|| {},
        )
        .unwrap();
        assert_ne!(clean.images(), noisy.images());
        assert_eq!(clean.motion(), noisy.motion());
        let again = fresh_scenes(
            &spec,
            Some(EvalView::Perturbed(Perturbation::Noise)),
            &|| {},
        )
        .unwrap();
        assert_eq!(again.images(), noisy.images());
    }
}
