use symrl::prelude::*;

#[derive(Clone, GroupAction)]
struct Obs {
    #[rotate(point)]
    agent: Pos,
    #[rotate(point(in = battery))]
    goal: Pos,
    battery: f32,
}

fn main() {}
