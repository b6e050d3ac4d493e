use symrl::prelude::*;

#[derive(Clone, GroupAction)]
struct Obs {
    #[rotate(gird)]
    map: Grid<f32>,
}

fn main() {}
