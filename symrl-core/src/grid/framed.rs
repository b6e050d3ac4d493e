//! A grid point bundled with the shape of its frame.

use super::{GridPoint, GridShape};
use crate::action::GroupAction;
use crate::group::GridSymmetry;

/// A [`GridPoint`] together with the shape of the grid it lives in, so that it can act on
/// its own: the point moves and the frame turns with it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Framed<P> {
    /// The point (a [`Pos`](super::Pos), or a collection of them).
    pub point: P,
    /// The shape of the grid the point lives in.
    pub frame: GridShape,
}

impl<P> Framed<P> {
    /// Bundles `point` with its frame.
    pub const fn new(point: P, frame: GridShape) -> Self {
        Framed { point, frame }
    }
}

impl<G: GridSymmetry, P: GridPoint> GroupAction<G> for Framed<P> {
    fn act(&self, g: G) -> Self {
        let g = g.to_d4();
        Framed::new(self.point.act_in(g, self.frame), self.frame.act(g))
    }
}
