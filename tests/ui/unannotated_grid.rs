use symrl::prelude::*;

#[derive(Clone, GroupAction)]
struct Obs {
    map: Grid<f32>,
    heading: Dir,
}

fn main() {}
