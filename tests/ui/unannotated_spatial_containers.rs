use symrl::prelude::*;

#[derive(Clone, GroupAction)]
struct Obs {
    #[rotate(grid)]
    map: Grid<f32>,
    parcels: Vec<Pos>,
    target: Option<Pos>,
    corners: [Pos; 2],
    headings: Vec<Dir>,
}

fn main() {}
