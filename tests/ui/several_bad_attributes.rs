use symrl::prelude::*;

// Two attributes that do not parse: both are reported.
#[derive(Clone, GroupAction)]
struct Obs {
    #[rotate(gird)]
    map: Grid<f32>,
    #[rotate(point(on = map))]
    pos: Pos,
}

fn main() {}
