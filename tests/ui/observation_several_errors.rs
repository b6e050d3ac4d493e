use symrl::prelude::*;

// An unknown `input` option and a second map field, reported together.
#[derive(Clone, Observation)]
struct Obs {
    #[input(map)]
    terrain: Grid<f32>,
    #[input(mapp)]
    battery: f32,
    #[input(map)]
    heat: Grid<f32>,
}

fn main() {}
