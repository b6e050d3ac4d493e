use symrl::prelude::*;

#[derive(Clone, Copy, GroupAction)]
#[permute(actions)]
enum Move {
    #[dir(east)]
    East,
    #[dir(north)]
    North,
    Stay,
}

fn main() {}
