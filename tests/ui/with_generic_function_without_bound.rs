use symrl::prelude::*;

/// Turns a float vector under any grid group.
fn turn<G: GridSymmetry>(v: &[f32; 2], g: G) -> [f32; 2] {
    v.act_vector(g.to_d4())
}

#[derive(Clone, GroupAction)]
struct Wind {
    #[act(with = turn)]
    velocity: [f32; 2],
}

fn main() {}
