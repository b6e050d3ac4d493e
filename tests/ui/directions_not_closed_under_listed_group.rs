use symrl::prelude::*;

#[derive(Clone, Copy, GroupAction)]
#[permute(actions, groups(FlipX, C4))]
enum Slide {
    #[dir(west)]
    Left,
    #[dir(east)]
    Right,
}

fn main() {}
