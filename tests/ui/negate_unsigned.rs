use symrl::prelude::*;

#[derive(Clone, GroupAction)]
struct Obs {
    #[act(negate)]
    count: u32,
}

fn main() {}
