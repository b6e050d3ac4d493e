use symrl::prelude::*;

#[derive(Clone, Copy, GroupAction)]
#[permute(actions)]
enum Move {
    #[dir(east)]
    East,
    #[dir(south)]
    South,
    #[dir(west)]
    West,
    #[dir(north)]
    North,
    #[dir(east)]
    Dash,
}

fn main() {}
