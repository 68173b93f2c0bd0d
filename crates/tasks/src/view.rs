//! How a pick-and-place scene is drawn: our view or the authors' (a dataset's `view`).

names::value_enum! {
    /// How a pick-and-place scene is drawn.
    #[derive(Default, Hash)]
    pub enum View : "view" {
        /// Straight into 150x150 pixels with a one-pixel black frame on all four edges (every
        /// dataset written before views had a name).
        #[default]
        Ours,
        /// As the authors' generator draws it ([`crate::authors_view`]). Named `authors-style` on the
        /// command line, `authors` in files.
        #[strum(to_string = "authors-style")]
        Authors,
    }
}

impl View {
    /// Both views, ours first.
    pub const ALL: [View; 2] = [View::Ours, View::Authors];

    /// The view's name on the command line (`ours`, `authors-style`).
    pub fn name(self) -> &'static str {
        self.into()
    }
}
