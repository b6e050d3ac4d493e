use symrl::prelude::*;

#[derive(Clone, Observation)]
struct Obs {
    #[input(normalise)]
    battery: f32,
}

fn main() {}
