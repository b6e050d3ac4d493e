use symrl::prelude::*;

// A direction that does not parse, a swap with no such variant (found by validation) and
// an unknown `action` option of the other derive: every error is reported.
#[derive(Clone, Copy, Debug, PartialEq, Eq, GroupAction, DiscreteAction)]
#[permute(actions)]
enum Move {
    #[dir(est)]
    East,
    #[swap(Rigth)]
    Left,
    Right,
    #[action(nam = "stay")]
    Stay,
}

fn main() {}
