use symrl::prelude::*;

#[derive(Clone, Observation)]
struct Obs {
    #[input(map)]
    terrain: Grid<f32>,
    #[input(map)]
    heat: Grid<f32>,
    battery: f32,
}

fn main() {}
