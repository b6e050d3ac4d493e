//! uavSim's greedy heuristic: the planner whose step counts define the RD metric.

use super::action::CppAction;
use super::bitgrid::BitGrid;
use super::layers::bfs_distances;
use super::scene::Scene;
use super::state::{CppState, Scenario};
use super::CppConfig;
use crate::grid::{Directional, Pos};
use std::collections::VecDeque;
use std::sync::Arc;

/// Distance that stands for "unreachable" when landing cells are ranked.
const UNREACHABLE_TARGET: i32 = 100_000;
/// Value of a neighbour outside the map (or unreachable) when stepping down a distance map.
const BLOCKED_STEP: i32 = 1000;

/// The greedy planner of uavSim, for one scene. It caches breadth-first distances, so
/// reuse one planner for many episodes on the same scene.
///
/// `D(a, b)` is the step distance through non-no-fly cells of the map (`-1` if
/// unreachable; a no-fly cell reaches nothing), `L` the landing map.
///
/// - Landed: take off with a full battery, else charge.
/// - Flying at `p` with battery `b`: a cell `c` is *in reach* when `L(c) + D(p, c) < b` and
///   `D(p, c) > 0`. `T` is the remaining targets plus, for every remaining target out of
///   reach, every cell that sees it. If some cell of `T` is in reach, fly toward the
///   nearest one (ties: first in x-major order). Else, if `T` is empty, land on a landing
///   cell or step down `L`. Else pick the landing cell `l` with `0 <= D(p, l) < b` that
///   minimises `D(l, t)` over `t` in `T` (unreachable counts 100000; first `l`, then first
///   `t` in x-major order, wins ties), and land there or fly toward it.
/// - A step toward a distance map looks at the neighbours east, south, west, north and
///   takes the first smallest value (outside the map or `-1`: 1000).
#[derive(Clone, Debug)]
pub struct GreedyHeuristic {
    scene: Arc<Scene>,
    /// BFS distances from each cell, computed on demand, indexed by frame index.
    from: Vec<Option<Box<[i32]>>>,
    /// Scratch for the multi-source BFS from the target set.
    to_targets: Vec<i32>,
    queue: VecDeque<Pos>,
}

/// A whole heuristic episode.
#[derive(Clone, Debug, PartialEq)]
pub struct HeuristicEpisode {
    /// The actions taken.
    pub actions: Vec<CppAction>,
    /// Whether the episode ended solved.
    pub solved: bool,
    /// The final state.
    pub state: CppState,
}

impl HeuristicEpisode {
    /// Number of steps.
    pub fn steps(&self) -> u32 {
        self.state.steps()
    }
}

impl GreedyHeuristic {
    /// A planner for `scene`.
    pub fn new(scene: Arc<Scene>) -> Self {
        let cells = scene.frame().cells();
        GreedyHeuristic {
            scene,
            from: vec![None; cells],
            to_targets: vec![-1; cells],
            queue: VecDeque::new(),
        }
    }

    /// The scene it plans on.
    pub fn scene(&self) -> &Arc<Scene> {
        &self.scene
    }

    /// Runs the heuristic from `scenario` until the episode terminates or is truncated.
    ///
    /// # Panics
    /// When the scenario is on another scene than the planner's.
    pub fn run(&mut self, config: Arc<CppConfig>, scenario: &Scenario) -> HeuristicEpisode {
        assert!(
            Arc::ptr_eq(&scenario.scene, &self.scene) || *scenario.scene == *self.scene,
            "the scenario is on another scene"
        );
        let mut state = CppState::new(config, scenario);
        let mut actions = Vec::new();
        while !state.terminated() && !state.truncated() {
            let a = self.action(&state);
            actions.push(a);
            state.step(a);
        }
        HeuristicEpisode {
            actions,
            solved: state.task_solved(),
            state,
        }
    }

    /// The heuristic's action in `state`.
    pub fn action(&mut self, state: &CppState) -> CppAction {
        if state.landed() {
            return if state.budget() >= state.config().max_budget() {
                CppAction::TakeOff
            } else {
                CppAction::Charge
            };
        }
        let scene = self.scene.clone();
        let frame = scene.frame();
        let (p, budget) = (
            state.position(),
            i32::try_from(state.budget()).unwrap_or(i32::MAX),
        );
        let index = |c: Pos| frame.index_of(c).expect("map cells are in the frame");
        let landing = scene.landing_distance();
        let dp = self.distances_from(p).to_vec();
        let reach = |c: Pos| {
            let (l, d) = (landing[index(c)], dp[index(c)]);
            l + d < budget && d > 0
        };

        let mut wanted = state.remaining().clone();
        for t in state.remaining().ones().filter(|&t| !reach(t)) {
            for c in self.seers(t) {
                wanted.set(c, true);
            }
        }
        let goal = wanted
            .ones_x_major()
            .filter(|&c| reach(c))
            .min_by_key(|&c| dp[index(c)]);
        if let Some(goal) = goal {
            return self.step_toward_cell(p, goal);
        }
        let on_landing = scene.layers().landing.get(p);
        if !wanted.any() {
            return if on_landing {
                CppAction::Land
            } else {
                step_down(&scene, p, landing)
            };
        }
        self.distances_to(&wanted);
        let to_targets = &self.to_targets;
        let best = landing_cells(&scene)
            .filter(|&l| (0..budget).contains(&dp[index(l)]))
            .min_by_key(|&l| match to_targets[index(l)] {
                -1 => UNREACHABLE_TARGET,
                d => d,
            });
        match best {
            Some(l) if l == p => CppAction::Land,
            Some(l) => self.step_toward_cell(p, l),
            None if on_landing => CppAction::Land,
            None => step_down(&scene, p, landing),
        }
    }

    /// The cells whose view contains `t`.
    fn seers(&self, t: Pos) -> Vec<Pos> {
        let window = self.scene.window();
        let h = window.half();
        (-h..=h)
            .flat_map(|dy| (-h..=h).map(move |dx| t.offset(-dx, -dy)))
            .filter(|&c| self.scene.visible_cells(c).any(|v| v == t))
            .collect()
    }

    /// One step from `p` toward `goal`, down the distances to `goal`.
    fn step_toward_cell(&mut self, p: Pos, goal: Pos) -> CppAction {
        let scene = self.scene.clone();
        step_down(&scene, p, self.distances_from(goal))
    }

    /// `D(source, ·)`, cached.
    fn distances_from(&mut self, source: Pos) -> &[i32] {
        let i = self
            .scene
            .frame()
            .index_of(source)
            .expect("map cells are in the frame");
        let walls = self.scene.walls();
        self.from[i].get_or_insert_with(|| bfs_distances(walls, source).into_boxed_slice())
    }

    /// Fills `to_targets` with, for every cell, the distance to the nearest cell of
    /// `targets` that is not a wall (`-1` if none is reachable): `min_t D(·, t)`.
    fn distances_to(&mut self, targets: &BitGrid) {
        let frame = self.scene.frame();
        let walls = self.scene.walls();
        let dist = &mut self.to_targets;
        dist.fill(-1);
        self.queue.clear();
        for t in targets.ones().filter(|&t| !walls.get(t)) {
            dist[frame.index_of(t).expect("targets are in the frame")] = 0;
            self.queue.push_back(t);
        }
        while let Some(c) = self.queue.pop_front() {
            let d = dist[frame.index_of(c).expect("queued cells are in the frame")];
            for a in CppAction::MOVES {
                let o = a.direction().expect("moves have directions").offset();
                let n = c.offset(o.dx, o.dy);
                if let Some(j) = frame.index_of(n) {
                    if dist[j] < 0 && !walls.get(n) {
                        dist[j] = d + 1;
                        self.queue.push_back(n);
                    }
                }
            }
        }
    }
}

/// The landing cells of the map, in x-major order.
fn landing_cells(scene: &Scene) -> impl Iterator<Item = Pos> + '_ {
    let layers = scene.layers();
    layers
        .landing
        .ones_x_major()
        .filter(|&c| layers.inside.get(c))
}

/// The move from `p` to the neighbour with the smallest value of `map` (east, south, west,
/// north; first wins; outside the map or `-1` counts as 1000).
fn step_down(scene: &Scene, p: Pos, map: &[i32]) -> CppAction {
    let frame = scene.frame();
    let inside = &scene.layers().inside;
    let value = |a: CppAction| {
        let o = a.direction().expect("moves have directions").offset();
        let n = p.offset(o.dx, o.dy);
        match frame.index_of(n) {
            Some(i) if inside.get(n) && map[i] != -1 => map[i],
            _ => BLOCKED_STEP,
        }
    };
    CppAction::MOVES
        .into_iter()
        .min_by_key(|&a| value(a))
        .expect("four moves")
}
