use symrl::prelude::*;

#[derive(Clone, Observation)]
struct Obs {
    #[input(normalize)]
    speed: f32,
    #[input(normalize)]
    steps: u32,
}

fn main() {}
