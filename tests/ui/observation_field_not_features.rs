use symrl::prelude::*;

#[derive(Clone)]
struct Name(String);

#[derive(Clone, Observation)]
struct Obs {
    name: Name,
    #[input(map)]
    heat: Vec<f32>,
}

fn main() {}
