//! How an image's own background becomes the zero of the network's input (stored in
//! `run.json` with the model; applied by [`crate::Scaler`]).

use serde::{Deserialize, Serialize};

/// How an image's own background becomes the zero of the network's input, so that what a
/// camera or another renderer changes about a scene's *drawing* reaches the network as
/// little as possible (docs/models.md, "Views it did not draw"):
/// - each channel's median byte (the background of a scene of small objects on a plain
///   table) is subtracted, so a brighter or darker background, or a tinted one, gives the
///   same input where nothing is drawn;
/// - the outer `border` pixels are set to the background, so frame lines, spines and
///   borders of up to that width on any edge are not seen at all;
/// - with `flat_field`, each channel is first divided by the light falling on the table
///   ([`camera::flat_field`]), so a gradient across the table, vignetting or a dimmer corner
///   reach the network as an even background (a clean drawing is left as it is).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Background {
    /// Pixels on every edge that are read as background.
    pub border: usize,
    /// Divide out uneven light before the median is taken (runs stored before it existed
    /// read `false`).
    #[serde(default)]
    pub flat_field: bool,
}
