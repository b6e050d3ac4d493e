//! The grid world of `examples/grid_world` is a D4-symmetric MDP: stepping, masks and
//! observations commute with every group element.

mod common;

#[path = "../examples/grid_world/env.rs"]
mod grid_world;

use grid_world::{GridWorld, Move};
use proptest::prelude::*;
use rand::SeedableRng;
use symrl::env::Env;
use symrl::prelude::*;

proptest! {
    #![proptest_config(common::config("grid_world_symmetry", 200))]

    #[test]
    fn stepping_commutes_with_d4(seed in any::<u64>(), walk in proptest::collection::vec(0..Move::count(), 0..12), action in 0..Move::count()) {
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let mut env = GridWorld::new(6, 5, 30);
        env.reset(&mut rng);
        for a in walk {
            env.step(Move::from_index(a).unwrap());
        }
        let action = Move::from_index(action).unwrap();
        let state = env.state().clone();
        let obs = env.observe();
        let mask = env.action_mask();
        let mut after = env.clone();
        let transition = after.step(action);
        for &g in D4::elements() {
            let mut turned = env.clone();
            turned.set_state(state.act(g));
            prop_assert_eq!(turned.observe(), obs.act(g));
            prop_assert_eq!(turned.action_mask(), mask.act(g));
            let t = turned.step(action.act(g));
            prop_assert_eq!(t, transition);
            prop_assert_eq!(turned.state(), &after.state().act(g));
        }
    }
}
