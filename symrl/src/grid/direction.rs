//! Frame-free vectors: compass directions and integer offsets.

use super::GridVector;
use crate::action::GroupAction;
use crate::group::{GridSymmetry, D4};
use serde::{Deserialize, Serialize};

/// An integer offset `(dx, dy)` in image coordinates (south is `+dy`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Vec2 {
    /// Offset in `x` (columns, east positive).
    pub dx: i32,
    /// Offset in `y` (rows, south positive).
    pub dy: i32,
}

impl Vec2 {
    /// The offset `(dx, dy)`.
    pub const fn new(dx: i32, dy: i32) -> Self {
        Vec2 { dx, dy }
    }
}

impl GridVector for Vec2 {
    fn act_vector(&self, g: D4) -> Self {
        let (dx, dy) = g.apply_vector(self.dx as i64, self.dy as i64);
        Vec2::new(dx as i32, dy as i32)
    }
}

/// An action that may carry a direction, such as a move.
///
/// `#[derive(GroupAction)]` with `#[permute(actions)]` implements it from the variants'
/// `#[dir(..)]` attributes; the group then moves an action exactly as it moves its
/// direction.
pub trait Directional {
    /// The direction this action moves in, or `None` for an action without one.
    fn direction(&self) -> Option<Dir>;
}

/// The eight compass directions, in counter-clockwise order from east as displayed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Dir {
    /// `+x`.
    East,
    /// `+x, -y`.
    NorthEast,
    /// `-y`.
    North,
    /// `-x, -y`.
    NorthWest,
    /// `-x`.
    West,
    /// `-x, +y`.
    SouthWest,
    /// `+y`.
    South,
    /// `+x, +y`.
    SouthEast,
}

impl Dir {
    /// All eight directions, counter-clockwise from east.
    pub const ALL: [Dir; 8] = [
        Dir::East,
        Dir::NorthEast,
        Dir::North,
        Dir::NorthWest,
        Dir::West,
        Dir::SouthWest,
        Dir::South,
        Dir::SouthEast,
    ];

    /// The four axis directions, counter-clockwise from east.
    pub const AXES: [Dir; 4] = [Dir::East, Dir::North, Dir::West, Dir::South];

    /// The unit offset of the direction (diagonals have both components set).
    pub const fn offset(self) -> Vec2 {
        match self {
            Dir::East => Vec2::new(1, 0),
            Dir::NorthEast => Vec2::new(1, -1),
            Dir::North => Vec2::new(0, -1),
            Dir::NorthWest => Vec2::new(-1, -1),
            Dir::West => Vec2::new(-1, 0),
            Dir::SouthWest => Vec2::new(-1, 1),
            Dir::South => Vec2::new(0, 1),
            Dir::SouthEast => Vec2::new(1, 1),
        }
    }

    /// The direction with the given unit offset, if any.
    pub fn from_offset(offset: Vec2) -> Option<Dir> {
        Dir::ALL.into_iter().find(|d| d.offset() == offset)
    }

    /// Lower-case name, as used by `#[dir(...)]` (`north_east` for `NorthEast`).
    pub const fn name(self) -> &'static str {
        match self {
            Dir::East => "east",
            Dir::NorthEast => "north_east",
            Dir::North => "north",
            Dir::NorthWest => "north_west",
            Dir::West => "west",
            Dir::SouthWest => "south_west",
            Dir::South => "south",
            Dir::SouthEast => "south_east",
        }
    }
}

impl GridVector for Dir {
    fn act_vector(&self, g: D4) -> Self {
        Dir::from_offset(self.offset().act_vector(g)).expect("D4 maps unit offsets to unit offsets")
    }
}

impl<G: GridSymmetry> GroupAction<G> for Dir {
    fn act(&self, g: G) -> Self {
        self.act_vector(g.to_d4())
    }
}

impl<G: GridSymmetry> GroupAction<G> for Vec2 {
    fn act(&self, g: G) -> Self {
        self.act_vector(g.to_d4())
    }
}
