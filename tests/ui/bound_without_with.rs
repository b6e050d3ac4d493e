use symrl::prelude::*;

#[derive(Clone, GroupAction)]
struct Wind {
    #[act(bound = GridSymmetry)]
    velocity: [f32; 2],
}

fn main() {}
