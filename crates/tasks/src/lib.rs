//! The paper's task worlds: scenes, their images, reference motions and success judges.
//!
//! Two synthetic worlds make the data for every model and judge every result:
//! [`cutting`] (2 DoF, one grey 100x100 image, M = 15) and [`pickplace`] (4 DoF, an RGB
//! 150x150 top view, M = 24, fixed or random layout). A third, [`recorded`], holds imported
//! demonstrations and the 3-D cutting judge. A [`Scene`] is everything needed to redraw,
//! re-plan and re-judge a sample later. Motions are row-major `f64` slices, one row
//! of `n_dofs` values per step. This crate has no DMP or ML dependency.

pub mod augment;
pub mod authors_view;
pub mod cutting;
pub mod geometry;
pub mod light;
pub mod pickplace;
mod pickplace_render;
pub mod raster;
pub mod recorded;
mod view;

use rand::Rng;
use serde::{Deserialize, Serialize};
use strum::IntoEnumIterator;

pub use augment::{Augment, Perturbation};
pub use cutting::{CutJudge, CuttingConfig, CuttingScene, LiftRule};
pub use motion::{Motion, Positions};
pub use pickplace::{Layout, PickPlaceConfig, PickPlaceScene, PlaceJudge, View};
pub use raster::{Canvas, Image, Rgb};
pub use recorded::{Camera, Cut3dJudge, CutSite, RecordedScene, RecordedWorld};

/// Errors of the task worlds.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum TaskError {
    /// A motion has another DoF count than the world.
    #[error("a {found}-DoF motion cannot be judged in a {expected}-DoF world")]
    WrongDofs {
        /// The world's DoFs.
        expected: usize,
        /// The motion's DoFs.
        found: usize,
    },
    /// An image of zero pixels.
    #[error("an image needs at least one pixel")]
    EmptyImage,
    /// An image could not be encoded as PNG, or decoded.
    #[error("{0}")]
    Png(String),
    /// An image with neither 1 nor 3 channels.
    #[error("images have 1 (grey) or 3 (RGB) channels, not {0}")]
    Channels(usize),
    /// A task name that is none of the tasks. The expected values are the synthetic tasks,
    /// the ones a user can name (recorded demonstrations come from `dsdnet import`).
    #[error("unknown task '{0}' (expected {expected})", expected = names::or_list(&TaskKind::ALL.map(TaskKind::name)))]
    UnknownTask(String),
    /// A recorded scene or task was asked to be generated or rendered.
    #[error(
        "recorded demonstrations cannot be generated or redrawn: they come from `dsdnet import`"
    )]
    Recorded,
    /// A view was set on a world that is not pick-and-place.
    #[error("a view (ours, authors-style) applies to the pick-and-place tasks only")]
    NoView,
}

names::value_enum! {
    /// The paper's synthetic tasks, and recorded demonstrations.
    #[derive(Hash, strum::Display)]
    pub enum TaskKind {
        /// Object cutting (2 DoF, grey images).
        Cutting,
        /// Pick-and-place with the blocks and target at fixed places.
        PickplaceFixed,
        /// Pick-and-place with the blocks and target placed at random.
        PickplaceRandom,
        /// Imported recordings (`dsdnet import`); never generated.
        Recorded,
    }
}

impl TaskKind {
    /// The synthetic tasks (the ones `dsdnet generate` makes).
    pub const ALL: [TaskKind; 3] = [
        TaskKind::Cutting,
        TaskKind::PickplaceFixed,
        TaskKind::PickplaceRandom,
    ];

    /// The task's name (kebab-case), as manifests and the command line write it.
    pub fn name(self) -> &'static str {
        self.into()
    }

    /// The synthetic task named `s` (one of [`TaskKind::ALL`], what `dsdnet generate` makes):
    /// `recorded` names a task too, but it is refused with [`TaskError::Recorded`].
    ///
    /// ```
    /// use tasks::{TaskError, TaskKind};
    /// assert_eq!(TaskKind::parse_synthetic("cutting"), Ok(TaskKind::Cutting));
    /// assert_eq!(TaskKind::parse_synthetic("recorded"), Err(TaskError::Recorded));
    /// assert!(TaskKind::parse_synthetic("sorting").is_err());
    /// ```
    pub fn parse_synthetic(s: &str) -> Result<TaskKind, TaskError> {
        match s.parse()? {
            TaskKind::Recorded => Err(TaskError::Recorded),
            task => Ok(task),
        }
    }

    /// What the task's judge counts: `cuts` (cutting, recorded cutting) or `blocks`
    /// (pick-and-place).
    pub fn success_unit(self) -> &'static str {
        match self {
            TaskKind::Cutting | TaskKind::Recorded => "cuts",
            TaskKind::PickplaceFixed | TaskKind::PickplaceRandom => "blocks",
        }
    }

    /// The paper's dataset size for the task.
    pub fn paper_count(self) -> usize {
        match self {
            TaskKind::Cutting => 1000,
            TaskKind::PickplaceFixed => 150,
            TaskKind::PickplaceRandom => 9000,
            TaskKind::Recorded => 60,
        }
    }

    /// The authors' generator settings for the task; for recordings, the shape of the
    /// paper's real cutting data (3 DoF, grey 100x100 images), which an import replaces.
    pub fn world(self) -> WorldConfig {
        match self {
            TaskKind::Cutting => WorldConfig::Cutting(CuttingConfig::default()),
            TaskKind::PickplaceFixed => WorldConfig::PickPlace(PickPlaceConfig::new(Layout::Fixed)),
            TaskKind::PickplaceRandom => {
                WorldConfig::PickPlace(PickPlaceConfig::new(Layout::Random))
            }
            TaskKind::Recorded => WorldConfig::Recorded(RecordedWorld {
                n_dofs: 3,
                dof_names: vec!["x".into(), "y".into(), "z".into()],
                image_shape: [1, 100, 100],
                max_segments: 9,
                camera: None,
            }),
        }
    }
}

/// Every task by its name, `recorded` included (the name manifests store); the commands that
/// make data refuse it themselves.
impl std::str::FromStr for TaskKind {
    type Err = TaskError;
    fn from_str(s: &str) -> Result<Self, TaskError> {
        TaskKind::iter()
            .find(|t| t.name() == s)
            .ok_or_else(|| TaskError::UnknownTask(s.to_owned()))
    }
}

/// A world's generator settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "world")]
pub enum WorldConfig {
    /// The cutting world.
    Cutting(CuttingConfig),
    /// The pick-and-place world (fixed or random layout).
    PickPlace(PickPlaceConfig),
    /// Imported recordings.
    Recorded(RecordedWorld),
}

impl WorldConfig {
    /// Where smooth joining of this world's predicted segments switches by default (a share
    /// of each segment's roll-out), measured with `dsdnet evaluate --joining smooth
    /// --switch-at X` on the runs of `dsdnet reproduce` (docs/dmp.md):
    ///
    /// * cutting (drawn and recorded): 1.0. The predicted strokes reach the cut depth only in
    ///   their last steps (they still move at about 1 unit/s when their roll-out ends), so any
    ///   earlier switch lifts the knife before the bottom: 18 % of the cuts at 0.9, 99.5 % at 1.
    ///   Smooth joining there hands over on arrival by default
    ///   ([`WorldConfig::smooth_on_arrival`]); this share applies when a share is asked for.
    /// * pick-and-place: 0.7, 100 % of the blocks and 27 % shorter motions than stop joining.
    pub fn smooth_switch_at(&self) -> f64 {
        match self {
            WorldConfig::Cutting(_) | WorldConfig::Recorded(_) => 1.0,
            WorldConfig::PickPlace(_) => 0.7,
        }
    }

    /// Whether smooth joining of this world hands a segment over when it **arrives** within
    /// [`WorldConfig::arrival_distance`] of its goal (or at the end of its roll-out) rather
    /// than at the share [`WorldConfig::smooth_switch_at`]: cutting (drawn and recorded),
    /// whose strokes must reach the depth before the knife turns (drawn cutting's corners
    /// over the object are via points: [`WorldConfig::via_points`]); pick-and-place keeps its
    /// measured 0.7.
    pub fn smooth_on_arrival(&self) -> bool {
        !matches!(self, WorldConfig::PickPlace(_))
    }

    /// The distance (Euclidean over the DoFs, the world's units) within which a segment has
    /// arrived at its goal: the cutting judge's depth tolerance (0.01 object units, 1 mm;
    /// the recorded judge's 1 mm), one map unit (1 cm) for pick-and-place.
    pub fn arrival_distance(&self) -> f64 {
        match self {
            WorldConfig::Cutting(_) => CutJudge::default().depth_tolerance,
            WorldConfig::Recorded(_) => Cut3dJudge::default().depth_tolerance,
            WorldConfig::PickPlace(_) => 1.0,
        }
    }

    /// Smooth joining on arrival with the default distance rounds the corners that are no
    /// stroke into the work: `Some((down, within))` says that a segment whose goal lies
    /// below its start along DoF `down` must arrive within [`WorldConfig::arrival_distance`]
    /// and every other one hands over within `within` of its goal.
    ///
    /// * drawn cutting: DoF 1 (the height), within the cutting judge's position tolerance
    ///   (0.1 object units, 1 cm). A down stroke still reaches the depth; the up-and-over
    ///   segment starts down into the next cut up to 1 cm before the point above it. Measured
    ///   in physics on 200 scenes (docs/sim.md): the same share of cuts as stop joining and
    ///   shorter motions; 2 cm lifts the knife into the object's top (82 % of the cuts on 40
    ///   scenes).
    /// * recorded cutting and pick-and-place: `None` (every corner is reached: a gripper
    ///   that rounds the corner above a block knocks it).
    pub fn via_points(&self) -> Option<(usize, f64)> {
        match self {
            WorldConfig::Cutting(_) => Some((1, CutJudge::default().position_tolerance)),
            WorldConfig::Recorded(_) | WorldConfig::PickPlace(_) => None,
        }
    }

    /// Where stop joining's blend zones lie (`dmp::BlendZone`): `Some((dof, above))`, the
    /// boundaries whose point is at least `above` along DoF `dof`.
    ///
    /// * pick-and-place: the height (DoF 2) at half the safe height (25 map units, 25 cm, four
    ///   blocks above the table): the corners above a block or the target blend, the grasps and
    ///   releases at the bottom stay stops. Measured in physics on 200 scenes (docs/sim.md).
    /// * cutting and recorded cutting: `None` (their smooth rule is arrival with via points).
    pub fn blend_zone(&self) -> Option<(usize, f64)> {
        match self {
            WorldConfig::PickPlace(_) => Some((2, pickplace::SAFE_HEIGHT / 2.0)),
            WorldConfig::Cutting(_) | WorldConfig::Recorded(_) => None,
        }
    }

    /// Draw the scenes of a pick-and-place world as `view` says.
    pub fn set_view(&mut self, view: View) -> Result<(), TaskError> {
        match self {
            WorldConfig::PickPlace(c) => {
                c.view = view;
                Ok(())
            }
            _ => Err(TaskError::NoView),
        }
    }

    /// Degrees of freedom of the world's motions.
    pub fn n_dofs(&self) -> usize {
        match self {
            WorldConfig::Cutting(_) => 2,
            WorldConfig::PickPlace(_) => 4,
            WorldConfig::Recorded(r) => r.n_dofs,
        }
    }

    /// Column names of the DoFs, for CSV files and plots.
    pub fn dof_names(&self) -> Vec<String> {
        let names: &[&str] = match self {
            WorldConfig::Cutting(_) => &["x", "y"],
            WorldConfig::PickPlace(_) => &["x", "y", "z", "gripper"],
            WorldConfig::Recorded(r) => return r.dof_names.clone(),
        };
        names.iter().map(|s| s.to_string()).collect()
    }

    /// M: the segment slots of every label.
    pub fn max_segments(&self) -> usize {
        match self {
            WorldConfig::Cutting(c) => c.max_segments(),
            WorldConfig::PickPlace(c) => c.max_segments(),
            WorldConfig::Recorded(r) => r.max_segments,
        }
    }

    /// `[channels, height, width]` of the world's images.
    pub fn image_shape(&self) -> [usize; 3] {
        match self {
            WorldConfig::Cutting(_) => [1, cutting::IMAGE_SIZE, cutting::IMAGE_SIZE],
            WorldConfig::PickPlace(_) => [3, pickplace::IMAGE_SIZE, pickplace::IMAGE_SIZE],
            WorldConfig::Recorded(r) => r.image_shape,
        }
    }

    /// Draws a motion of this world over a canvas made from one of its images (nothing for
    /// a motion of other DoFs than the world's).
    pub fn draw(&self, canvas: &mut Canvas, motion: Positions, color: Rgb) {
        match self {
            WorldConfig::Cutting(_) => cutting::draw_motion(canvas, motion, color),
            WorldConfig::PickPlace(_) => pickplace::draw_motion(canvas, motion, color),
            WorldConfig::Recorded(r) if motion.dofs() == r.n_dofs => {
                recorded::draw_motion(r.camera.as_ref(), None, canvas, motion, color)
            }
            WorldConfig::Recorded(_) => {}
        }
    }

    /// Draws the scene of sample `index` (which fixes the block count in pick-and-place).
    ///
    /// ```
    /// use rand::SeedableRng;
    /// let world = tasks::TaskKind::PickplaceRandom.world();
    /// let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    /// let scene = world.generate(&mut rng, 1).unwrap();
    /// let image = scene.render().unwrap();
    /// assert_eq!([image.channels, image.height, image.width], world.image_shape());
    /// // Sample 1 has two blocks; the reference motion places both.
    /// let judged = scene.judge(scene.full_path().positions(), &tasks::Judges::default()).unwrap();
    /// assert_eq!((judged.successes(), judged.total()), (2, 2));
    /// ```
    pub fn generate<R: Rng + ?Sized>(&self, rng: &mut R, index: usize) -> Result<Scene, TaskError> {
        Ok(match self {
            WorldConfig::Cutting(c) => Scene::Cutting(cutting::generate(rng, c)),
            WorldConfig::PickPlace(c) => {
                let objects = 1 + index % c.max_objects.max(1);
                Scene::PickPlace(pickplace::generate(rng, c, objects))
            }
            WorldConfig::Recorded(_) => return Err(TaskError::Recorded),
        })
    }
}

/// The success judges of both worlds, with their tolerances.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Judges {
    /// The cutting judge.
    pub cutting: CutJudge,
    /// The pick-and-place judge.
    pub pickplace: PlaceJudge,
    /// Recorded cutting demonstrations (absent from datasets written before it existed).
    #[serde(default)]
    pub cutting3d: Cut3dJudge,
}

/// Which of a scene's cuts or blocks a motion achieved.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Judgement {
    /// One entry per real cut (cutting) or per block in pick order (pick-and-place).
    pub passed: Vec<bool>,
}

impl Judgement {
    /// The cuts or blocks achieved.
    pub fn successes(&self) -> usize {
        self.passed.iter().filter(|&&p| p).count()
    }

    /// The cuts or blocks asked for.
    pub fn total(&self) -> usize {
        self.passed.len()
    }
}

/// One sample's world: what it looks like and what the motion must do.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "world")]
pub enum Scene {
    /// A cutting scene.
    Cutting(CuttingScene),
    /// A pick-and-place scene.
    PickPlace(PickPlaceScene),
    /// An imported demonstration.
    Recorded(RecordedScene),
}

impl Scene {
    /// Degrees of freedom of the scene's motions.
    pub fn n_dofs(&self) -> usize {
        match self {
            Scene::Cutting(_) => 2,
            Scene::PickPlace(_) => 4,
            Scene::Recorded(r) => r.n_dofs,
        }
    }

    /// The polyline of each segment of the reference motion, row-major, real segments
    /// first; cutting adds the authors' virtual cuts past the object up to M.
    pub fn segment_paths(&self) -> Vec<Vec<f64>> {
        match self {
            Scene::Cutting(s) => s
                .segments
                .iter()
                .map(|seg| seg.iter().flat_map(|p| [p[0], p[1]]).collect())
                .collect(),
            Scene::PickPlace(s) => s
                .waypoints
                .windows(2)
                .map(|w| w[0].iter().chain(&w[1]).copied().collect())
                .collect(),
            Scene::Recorded(r) => r.segments.clone(),
        }
    }

    /// n: how many of [`Scene::segment_paths`] are the motion.
    pub fn num_segments(&self) -> usize {
        match self {
            Scene::Cutting(s) => s.num_segments,
            Scene::PickPlace(s) => s.waypoints.len() - 1,
            Scene::Recorded(r) => r.segments.len(),
        }
    }

    /// The recorded motion itself (the segments joined, pauses removed), for scenes that
    /// come from a recording: their ground truth is what was demonstrated, not a DMP fit.
    pub fn recorded_motion(&self) -> Option<Vec<f64>> {
        match self {
            Scene::Recorded(r) => Some(r.segments.concat()),
            _ => None,
        }
    }

    /// The whole reference motion as one polyline (the real segments joined end to end, with
    /// the repeated junction points the authors' CIMEDNet labels were fitted to), each real
    /// segment a segment of the [`Motion`].
    pub fn full_path(&self) -> Motion {
        let d = self.n_dofs().max(1);
        let mut values = Vec::new();
        let mut boundaries = vec![0];
        for path in self.segment_paths().into_iter().take(self.num_segments()) {
            values.extend_from_slice(&path[..path.len() - path.len() % d]);
            boundaries.push(values.len() / d);
        }
        Motion::segmented(values, d, boundaries).unwrap_or_else(|_| Motion::default())
    }

    /// The input image, channels first (a recording's image is the one recorded).
    pub fn render(&self) -> Result<Image, TaskError> {
        match self {
            Scene::Cutting(s) => Ok(s.render()),
            Scene::PickPlace(s) => Ok(s.render()),
            Scene::Recorded(_) => Err(TaskError::Recorded),
        }
    }

    /// Judges a motion of [`Scene::n_dofs`] DoFs ([`TaskError::WrongDofs`] for others).
    pub fn judge(&self, motion: Positions, judges: &Judges) -> Result<Judgement, TaskError> {
        match self {
            Scene::Cutting(s) => s.judge(motion, &judges.cutting),
            Scene::PickPlace(s) => s.judge(motion, &judges.pickplace),
            Scene::Recorded(s) => s.judge(motion, &judges.cutting3d),
        }
    }

    /// Draws a motion over a canvas made from this scene's image (nothing for a motion of
    /// other DoFs than the scene's).
    pub fn draw(&self, canvas: &mut Canvas, motion: Positions, color: Rgb) {
        match self {
            Scene::Cutting(s) => s.draw(canvas, motion, color),
            Scene::PickPlace(s) => s.draw(canvas, motion, color),
            Scene::Recorded(s) => s.draw(canvas, motion, color),
        }
    }
}

/// `motion`'s values, if it has the `expected` DoFs of a world.
pub(crate) fn expect_dofs(motion: Positions<'_>, expected: usize) -> Result<&[f64], TaskError> {
    if motion.dofs() != expected {
        return Err(TaskError::WrongDofs {
            expected,
            found: motion.dofs(),
        });
    }
    Ok(motion.as_slice())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn task_names_round_trip_through_from_str_and_serde() {
        for task in TaskKind::iter() {
            assert_eq!(task.name().parse::<TaskKind>(), Ok(task));
            assert_eq!(task.to_string(), task.name());
            let json = serde_json::to_string(&task).unwrap();
            assert_eq!(json, format!("\"{}\"", task.name()));
        }
        // Serde writes "recorded" into the manifests of imported data; parsing it back works.
        assert_eq!("recorded".parse::<TaskKind>(), Ok(TaskKind::Recorded));
        assert!(!TaskKind::ALL.contains(&TaskKind::Recorded));
    }

    #[test]
    fn unknown_task_lists_the_synthetic_tasks() {
        let err = "sorting".parse::<TaskKind>().unwrap_err();
        assert_eq!(err, TaskError::UnknownTask("sorting".into()));
        assert_eq!(
            err.to_string(),
            "unknown task 'sorting' (expected cutting, pickplace-fixed or pickplace-random)"
        );
    }

    #[test]
    fn value_names_and_messages() {
        assert_eq!(View::Authors.name(), "authors-style");
        assert_eq!("authors-style".parse::<View>(), Ok(View::Authors));
        assert_eq!(
            "x".parse::<View>().unwrap_err().to_string(),
            "unknown view 'x' (expected ours or authors-style)"
        );
        assert_eq!(
            "x".parse::<Perturbation>().unwrap_err().to_string(),
            "unknown perturbation 'x' (expected frame, jpeg, colour, blur, noise, gradient, vignette, shadow or pitch)"
        );
        assert_eq!(
            "x".parse::<Augment>().unwrap_err().to_string(),
            "unknown augmentation 'x' (expected none, default or strong)"
        );
        assert_eq!(
            "x".parse::<LiftRule>().unwrap_err().to_string(),
            "unknown lift rule 'x' (expected authors or highest-closest)"
        );
        assert_eq!(
            "highest-closest".parse::<LiftRule>(),
            Ok(LiftRule::HighestClosest)
        );
        for p in Perturbation::ALL {
            assert_eq!(p.name().parse::<Perturbation>(), Ok(p));
        }
        for a in Augment::ALL {
            assert_eq!(a.name().parse::<Augment>(), Ok(a));
        }
    }
}
