//! Every room the grid world of `examples/grid_world` draws can be solved: its goal is
//! reachable from the start within the time limit, checked by a search of this test's own
//! over many seeds, room sizes and wall counts (the sparse and the crowded rooms alike).

#[allow(dead_code)] // the symmetry tests use the rest
#[path = "../examples/grid_world/env.rs"]
mod grid_world;

use grid_world::{GridWorld, GridWorldState};
use rand::rngs::StdRng;
use rand::SeedableRng;
use symrl::env::Env;
use symrl::prelude::*;

/// Whether the goal of `state` is at most `limit` moves from the agent: the cells within
/// `k` moves, grown one ring of neighbours at a time.
fn reachable_within(state: &GridWorldState, limit: u32) -> bool {
    let free = |p: Pos| state.walls.get(p, 0) == Some(&false);
    let mut reached = vec![state.agent];
    for _ in 0..limit {
        if reached.contains(&state.goal) {
            return true;
        }
        let ring: Vec<Pos> = reached
            .iter()
            .flat_map(|p| [(1, 0), (-1, 0), (0, 1), (0, -1)].map(|(dx, dy)| p.offset(dx, dy)))
            .filter(|&n| free(n) && !reached.contains(&n))
            .collect();
        for n in ring {
            if !reached.contains(&n) {
                reached.push(n);
            }
        }
    }
    reached.contains(&state.goal)
}

#[test]
fn every_room_drawn_is_solvable_within_the_time_limit() {
    // `--size 2 --walls 2` cut about a quarter of the rooms in two before.
    for (size, walls) in [(2, 2), (3, 4), (3, 7), (5, 2), (5, 12), (6, 20), (8, 40)] {
        let time_limit = 4 * size as u32;
        let mut env = GridWorld::new(size, walls, time_limit);
        for seed in 0..300 {
            env.reset(&mut StdRng::seed_from_u64(seed));
            let state = env.state();
            assert_ne!(state.agent, state.goal);
            assert!(
                reachable_within(state, time_limit),
                "size {size}, {walls} walls, seed {seed}: the goal {:?} cannot be reached \
                 from {:?} in {time_limit} moves",
                state.goal,
                state.agent
            );
            assert_eq!(
                state.steps_to_goal().map(|n| n as u32 <= time_limit),
                Some(true)
            );
        }
    }
}
