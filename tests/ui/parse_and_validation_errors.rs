use symrl::prelude::*;

// An attribute that does not parse and a misuse found by validation, reported together.
#[derive(Clone, GroupAction)]
struct Obs {
    #[rotate(vectr)]
    wind: Vec2,
    #[rotate(point)]
    pos: Pos,
}

fn main() {}
