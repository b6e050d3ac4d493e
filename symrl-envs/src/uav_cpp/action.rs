//! The seven actions of the drone.

use symrl_core::{DiscreteAction, GroupAction};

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
    pub const MOVES: [CppAction; 4] = [
        CppAction::East,
        CppAction::South,
        CppAction::West,
        CppAction::North,
    ];

    /// The action with uavSim's index, `None` above 6.
    pub fn from_u8(index: u8) -> Option<Self> {
        Self::from_index(index as usize)
    }
}
