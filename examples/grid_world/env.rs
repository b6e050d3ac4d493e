//! A small grid world with D4 symmetry: walk to the goal around a few walls.
//!
//! This is the short path to adding symmetries to your own environment: the observation,
//! action and state types derive `GroupAction`, and nothing in this file turns or mirrors
//! anything by hand. The integration tests include this file to check that PPO solves it,
//! with and without the equivariant ensemble, and that its MDP commutes with `D4`.

use rand::{Rng, RngCore};
use symrl::env::{Env, EpisodeStats, Transition};
use symrl::prelude::*;

/// Channels of the observation grid.
const WALL: usize = 0;
const AGENT: usize = 1;
const GOAL: usize = 2;
const CHANNELS: usize = 3;

/// Reward for reaching the goal.
pub const GOAL_REWARD: f64 = 1.0;
/// Reward of every step.
pub const STEP_REWARD: f64 = -0.02;

/// The four moves. Their symmetry comes from the directions they carry.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, GroupAction, DiscreteAction)]
#[permute(actions)]
pub enum Move {
    /// `+x`.
    #[dir(east)]
    East,
    /// `+y`.
    #[dir(south)]
    South,
    /// `-x`.
    #[dir(west)]
    West,
    /// `-y`.
    #[dir(north)]
    North,
}

/// What the agent sees: walls, itself and the goal, plus the share of time left.
#[derive(Clone, Debug, PartialEq, GroupAction, Observation)]
pub struct GridWorldObs {
    /// Channels: wall, agent, goal.
    #[rotate(grid)]
    #[input(map)]
    pub map: Grid<f32>,
    /// Share of the time limit left (invariant).
    pub time_left: [f32; 1],
}

/// The full state of an episode. Stepping is a pure function of it, so the symmetry of
/// the MDP is a property of `step` and the derived action on this type.
#[derive(Clone, Debug, PartialEq, GroupAction)]
pub struct GridWorldState {
    /// `true` where a wall stands.
    #[rotate(grid)]
    pub walls: Grid<bool>,
    /// The agent's cell.
    #[rotate(point(in = walls))]
    pub agent: Pos,
    /// The goal's cell.
    #[rotate(point(in = walls))]
    pub goal: Pos,
    /// Steps taken.
    pub steps: u32,
    /// Whether the goal was reached.
    pub reached: bool,
    /// Sum of rewards.
    pub total_reward: f64,
}

impl GridWorldState {
    /// Whether the agent may step onto `pos`.
    fn free(&self, pos: Pos) -> bool {
        self.walls.get(pos, 0) == Some(&false)
    }

    /// The moves that stay on the grid and off the walls.
    pub fn mask(&self) -> ActionMask<Move> {
        ActionMask::from_fn(|m: Move| {
            let d = m.direction().expect("every move has a direction").offset();
            self.free(self.agent.offset(d.dx, d.dy))
        })
    }

    /// The fewest moves from the agent to the goal around the walls (breadth-first
    /// search), `None` when the walls cut the goal off.
    pub fn steps_to_goal(&self) -> Option<usize> {
        let shape = self.walls.shape();
        let mut distance = vec![None; shape.cells()];
        let index = |p: Pos| shape.index_of(p).expect("a free cell is in the room");
        distance[index(self.agent)] = Some(0);
        let mut queue = std::collections::VecDeque::from([self.agent]);
        while let Some(p) = queue.pop_front() {
            let d = distance[index(p)].expect("queued cells have a distance");
            if p == self.goal {
                return Some(d);
            }
            for m in Move::all() {
                let o = m.direction().expect("every move has a direction").offset();
                let next = p.offset(o.dx, o.dy);
                if self.free(next) && distance[index(next)].is_none() {
                    distance[index(next)] = Some(d + 1);
                    queue.push_back(next);
                }
            }
        }
        None
    }

    /// Applies a move (a masked-out move leaves the agent in place).
    pub fn step(&mut self, action: Move, time_limit: u32) -> Transition {
        let d = action
            .direction()
            .expect("every move has a direction")
            .offset();
        let target = self.agent.offset(d.dx, d.dy);
        if self.free(target) {
            self.agent = target;
        }
        self.steps += 1;
        self.reached = self.agent == self.goal;
        let reward = STEP_REWARD + if self.reached { GOAL_REWARD } else { 0.0 };
        self.total_reward += reward;
        Transition {
            reward,
            terminated: self.reached,
            truncated: !self.reached && self.steps >= time_limit,
        }
    }
}

/// The environment: a `size x size` room with a few random walls, a random start and goal.
#[derive(Clone, Debug)]
pub struct GridWorld {
    size: usize,
    walls: usize,
    time_limit: u32,
    state: GridWorldState,
}

impl GridWorld {
    /// A room of `size x size` cells with `walls` wall cells and a time limit.
    ///
    /// # Panics
    /// When the walls leave fewer than two free cells.
    pub fn new(size: usize, walls: usize, time_limit: u32) -> Self {
        assert!(
            size * size >= walls + 2,
            "too many walls for a {size}x{size} room"
        );
        let shape = GridShape::square(size);
        GridWorld {
            size,
            walls,
            time_limit,
            state: GridWorldState {
                walls: Grid::filled(shape, 1, false),
                agent: Pos::new(0, 0),
                goal: Pos::new(size as i32 - 1, size as i32 - 1),
                steps: 0,
                reached: false,
                total_reward: 0.0,
            },
        }
    }

    /// The current state.
    pub fn state(&self) -> &GridWorldState {
        &self.state
    }

    /// Replaces the current state (for tests of the MDP's symmetry).
    pub fn set_state(&mut self, state: GridWorldState) {
        self.state = state;
    }

    /// Draws walls, a start and a goal (another free cell).
    fn draw_room(&mut self, rng: &mut dyn RngCore) {
        let shape = GridShape::square(self.size);
        let mut walls = Grid::filled(shape, 1, false);
        for _ in 0..self.walls {
            let cell = shape.pos_of(rng.gen_range(0..shape.cells()));
            *walls.get_mut(cell, 0).expect("inside") = true;
        }
        self.state.walls = walls;
        self.state.agent = self.free_cell(rng);
        self.state.goal = loop {
            let goal = self.free_cell(rng);
            if goal != self.state.agent {
                break goal;
            }
        };
    }

    /// Draws a free cell uniformly.
    fn free_cell(&self, rng: &mut dyn RngCore) -> Pos {
        loop {
            let pos = Pos::new(
                rng.gen_range(0..self.size as i32),
                rng.gen_range(0..self.size as i32),
            );
            if self.state.free(pos) {
                return pos;
            }
        }
    }
}

impl Env for GridWorld {
    type Obs = GridWorldObs;
    type Action = Move;

    /// Draws rooms (walls, start and goal) until the goal can be reached within the time
    /// limit. Solvability is the same for a room and its turned and mirrored copies, so the
    /// rooms drawn stay `D4`-symmetric in distribution; a room that was solvable as first
    /// drawn is the room it always was.
    fn reset(&mut self, rng: &mut dyn RngCore) {
        loop {
            self.draw_room(rng);
            let steps = self.state.steps_to_goal();
            if steps.is_some_and(|n| n <= self.time_limit as usize) {
                break;
            }
        }
        self.state.steps = 0;
        self.state.reached = false;
        self.state.total_reward = 0.0;
    }

    fn step(&mut self, action: Move) -> Transition {
        self.state.step(action, self.time_limit)
    }

    fn observe(&self) -> GridWorldObs {
        let s = &self.state;
        let map = Grid::from_fn(s.walls.shape(), CHANNELS, |p, c| {
            let on = match c {
                WALL => s.walls.get(p, 0) == Some(&true),
                AGENT => p == s.agent,
                GOAL => p == s.goal,
                _ => unreachable!("three channels"),
            };
            f32::from(u8::from(on))
        });
        let left = 1.0 - s.steps as f32 / self.time_limit as f32;
        GridWorldObs {
            map,
            time_left: [left],
        }
    }

    fn action_mask(&self) -> ActionMask<Move> {
        self.state.mask()
    }

    fn stats(&self) -> EpisodeStats {
        EpisodeStats {
            steps: self.state.steps,
            total_reward: self.state.total_reward,
            solved: self.state.reached,
            progress: f64::from(u8::from(self.state.reached)),
        }
    }
}
