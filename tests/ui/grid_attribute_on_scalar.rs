use symrl::prelude::*;

#[derive(Clone, GroupAction)]
struct Obs {
    #[rotate(grid)]
    battery: f32,
}

fn main() {}
