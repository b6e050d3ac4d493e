use symrl::prelude::*;

#[derive(Clone, Copy, GroupAction)]
#[permute(actions)]
enum Move {
    Go(Dir),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, DiscreteAction)]
enum Speed {
    Fast(u8),
}

fn main() {}
