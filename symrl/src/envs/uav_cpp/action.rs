//! The seven actions of the drone.

use crate::grid::Dir;
use crate::{DiscreteAction, GroupAction};

/// An action of the drone, indexed as in uavSim: 0 east (+x), 1 south (+y), 2 west (-x),
/// 3 north (-y), 4 land, 5 take off, 6 charge. Under a grid symmetry the four moves
/// permute like their directions; land, take off and charge are fixed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, GroupAction, DiscreteAction)]
#[permute(actions)]
pub enum CppAction {
    /// Move one cell east (`+x`).
    #[dir(east)]
    East,
    /// Move one cell south (`+y`).
    #[dir(south)]
    South,
    /// Move one cell west (`-x`).
    #[dir(west)]
    West,
    /// Move one cell north (`-y`).
    #[dir(north)]
    North,
    /// Land on the current (landing) cell.
    Land,
    /// Take off from the current cell.
    TakeOff,
    /// Charge the battery while landed.
    Charge,
}

impl CppAction {
    /// The four moves, in index order.
    pub const MOVES: [CppAction; 4] = [CppAction::East, CppAction::South, CppAction::West, CppAction::North];

    /// The direction of a move, `None` for land, take off and charge.
    pub fn direction(self) -> Option<Dir> {
        match self {
            CppAction::East => Some(Dir::East),
            CppAction::South => Some(Dir::South),
            CppAction::West => Some(Dir::West),
            CppAction::North => Some(Dir::North),
            _ => None,
        }
    }

    /// The action with uavSim's index, `None` above 6.
    pub fn from_u8(index: u8) -> Option<Self> {
        Self::from_index(index as usize)
    }
}

// TEMPORARY: replaced by the derives once the derive macros land.
mod temporary {
    use super::CppAction;
    use crate::group::GridSymmetry;
    use crate::{DiscreteAction, GroupAction};

    const ALL: [CppAction; 7] = [
        CppAction::East,
        CppAction::South,
        CppAction::West,
        CppAction::North,
        CppAction::Land,
        CppAction::TakeOff,
        CppAction::Charge,
    ];

    impl DiscreteAction for CppAction {
        const COUNT: usize = 7;
        fn index(self) -> usize {
            self as usize
        }
        fn from_index(index: usize) -> Option<Self> {
            ALL.get(index).copied()
        }
        fn names() -> &'static [&'static str] {
            &["East", "South", "West", "North", "Land", "TakeOff", "Charge"]
        }
    }

    impl<G: GridSymmetry> GroupAction<G> for CppAction {
        fn act(&self, g: G) -> Self {
            match self.direction() {
                Some(d) => {
                    let d = d.act(g);
                    *CppAction::MOVES.iter().find(|m| m.direction() == Some(d)).unwrap()
                }
                None => *self,
            }
        }
    }
}
