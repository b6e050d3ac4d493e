use symrl::prelude::*;

#[derive(Clone, GroupAction)]
struct Legs {
    #[act(swap = right)]
    left: [f32; 3],
    #[act(negate)]
    right: [f32; 3],
}

fn main() {}
