use symrl::prelude::*;

#[derive(Clone, Copy, Debug, PartialEq, Eq, GroupAction, DiscreteAction)]
#[permute(actions)]
enum Push {
    #[swap(Rihgt)]
    Left,
    Right,
}

fn main() {}
