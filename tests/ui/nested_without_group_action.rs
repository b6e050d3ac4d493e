use symrl::prelude::*;

#[derive(Clone)]
struct Plain;

#[derive(Clone, GroupAction)]
struct Obs {
    #[rotate(nested)]
    inner: Plain,
    #[rotate(vector)]
    speed: f64,
}

fn main() {}
