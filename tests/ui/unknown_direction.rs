use symrl::prelude::*;

#[derive(Clone, Copy, GroupAction)]
#[permute(actions)]
enum Move {
    #[dir(up)]
    Up,
}

fn main() {}
