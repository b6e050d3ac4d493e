use symrl::prelude::*;

#[derive(Clone, Copy, GroupAction)]
enum Move {
    #[dir(east)]
    East,
    Stay,
}

fn main() {}
