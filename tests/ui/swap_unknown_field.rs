use symrl::prelude::*;

#[derive(Clone, GroupAction)]
struct Legs {
    #[act(swap = rigth)]
    left: [f32; 3],
    right: [f32; 3],
}

fn main() {}
