use symrl::prelude::*;

#[derive(Clone, Copy, Debug, PartialEq, Eq, GroupAction, DiscreteAction)]
#[permute(actions)]
enum Pick {
    #[entry(0)]
    First,
    #[entry(2)]
    Second,
    Wait,
}

fn main() {}
