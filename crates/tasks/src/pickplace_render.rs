//! The top view of a pick-and-place scene in the view it names: ours
//! ([`crate::pickplace`]) or the authors' ([`crate::authors_view`]).

use crate::pickplace::PickPlaceScene;
use crate::raster::Image;
use crate::view::View;

impl PickPlaceScene {
    /// The top view before the motion, `3 x 150 x 150` RGB, drawn as [`PickPlaceScene::view`]
    /// says.
    pub fn render(&self) -> Image {
        match self.view {
            View::Ours => self.render_ours(),
            View::Authors => crate::authors_view::render(self),
        }
    }
}
