use symrl::prelude::*;

#[derive(Clone, Copy, Debug, PartialEq, Eq, GroupAction, DiscreteAction)]
#[permute(actions, groups(Mirror))]
enum Move {
    #[dir(east)]
    East,
    #[dir(west)]
    West,
}

fn main() {}
