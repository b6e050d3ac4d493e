use symrl::prelude::*;

#[derive(Clone, GroupAction)]
struct Obs {
    #[act(permute)]
    speed: f32,
}

fn main() {}
