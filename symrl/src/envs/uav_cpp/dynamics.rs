//! One step of the environment and the action mask, as uavSim's `CPPGym` defines them.

use super::action::CppAction;
use super::state::CppState;
use crate::grid::Pos;
use crate::space::ActionMask;
use crate::DiscreteAction;

/// What one step did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepOutcome {
    /// The reward, in float64, summed in uavSim's order.
    pub reward: f64,
    /// Target cells seen for the first time.
    pub new_cells: u32,
    /// The action was infeasible (it crashes the drone).
    pub infeasible: bool,
    /// The episode has terminated (crashed, or landed with every target seen).
    pub terminated: bool,
    /// The step counter has reached the timeout.
    pub truncated: bool,
}

/// The unit offset of the move with index `0..4` (east, south, west, north).
const MOVE_OFFSETS: [(i32, i32); 4] = [(1, 0), (0, 1), (-1, 0), (0, -1)];

impl CppState {
    /// Applies `action`, in uavSim's order:
    ///
    /// 1. After a crash nothing moves and the step counter stays; the reward is still paid.
    /// 2. Land succeeds on a landing cell while flying; take off while landed; charge while
    ///    landed adds `charge_amount + 1` (capped at capacity + 1); a move while flying into
    ///    a cell that is in the frame and not blocked. Any other action is infeasible.
    /// 3. The battery always drops by one (not below 0).
    /// 4. The drone crashes when the action was infeasible or the battery is empty in the air.
    /// 5. The step counter advances; terminated = crashed or (landed with nothing left).
    /// 6. Flying and not crashed: the camera covers its (shadowed) footprint.
    /// 7. The reward (see [`CppConfig`](super::CppConfig)); truncated = steps >= timeout.
    pub fn step(&mut self, action: CppAction) -> StepOutcome {
        let mut new_cells = 0;
        let mut infeasible = self.crashed;
        if !self.crashed {
            infeasible = !self.apply(action);
            self.boundary_counter += infeasible as u32;
            self.budget = self.budget.saturating_sub(1);
            self.crashed = infeasible || (self.budget == 0 && !self.landed);
            self.steps += 1;
            self.visit();
            self.terminated = self.crashed || (self.landed && self.remaining_count == 0);
            if !self.crashed && !self.landed {
                new_cells = self.cover();
            }
        }
        let rewards = &self.config.rewards;
        let mut reward = -rewards.movement_penalty;
        if self.crashed {
            // After a crash uavSim's `infeasible` flag stays set, so both penalties apply.
            reward -= rewards.boundary_penalty;
            reward -= rewards.crash_penalty;
        }
        reward += new_cells as f64 * rewards.cell_reward;
        if self.remaining_count == 0 && self.landed {
            reward += rewards.completion_reward;
        }
        self.episodic_reward += reward;
        self.truncated = self.steps >= self.config.timeout_steps;
        StepOutcome {
            reward,
            new_cells,
            infeasible,
            terminated: self.terminated,
            truncated: self.truncated,
        }
    }

    /// Carries out the action; `false` when it is infeasible.
    #[inline]
    fn apply(&mut self, action: CppAction) -> bool {
        let frame = self.scene.frame();
        match action {
            CppAction::Land => {
                let index = frame
                    .index_of(self.position)
                    .expect("the drone is in the frame");
                let ok = !self.landed && self.scene.cell(index).landing;
                self.landed |= ok;
                ok
            }
            CppAction::TakeOff => std::mem::replace(&mut self.landed, false),
            CppAction::Charge => {
                if self.landed {
                    // Saturating: a configuration that was never validated cannot wrap.
                    let cap = self.config.max_budget().saturating_add(1);
                    self.budget = self
                        .budget
                        .saturating_add(self.config.charge_amount)
                        .saturating_add(1)
                        .min(cap);
                    self.charging_steps += 1;
                }
                self.landed
            }
            mv => {
                if self.landed {
                    return false;
                }
                let (dx, dy) = MOVE_OFFSETS[mv.index()];
                let target = self.position.offset(dx, dy);
                match frame.index_of(target) {
                    Some(i) if !self.scene.cell(i).blocked => {
                        self.position = target;
                        true
                    }
                    _ => false,
                }
            }
        }
    }

    /// Covers the camera's view from the current cell; returns the number of new cells.
    #[inline]
    fn cover(&mut self) -> u32 {
        let frame = self.scene.frame();
        let index = frame
            .index_of(self.position)
            .expect("the drone is in the frame");
        let view = self.scene.cell(index).view;
        let window = self.scene.window();
        let (h, side) = (window.half(), window.side());
        let row_mask = (1u64 << side) - 1;
        let mut new_cells = 0;
        for r in 0..side {
            let want = view >> (r * side) & row_mask;
            if want == 0 {
                continue;
            }
            let (y, x0) = (self.position.y - h + r as i32, self.position.x - h);
            let seen = self.remaining.row_bits(y, x0, side) & want;
            if seen != 0 {
                new_cells += seen.count_ones();
                self.remaining.clear_row_bits(y, x0, seen);
            }
        }
        self.remaining_count -= new_cells;
        new_cells
    }

    /// The target cells the camera would see for the first time from the current cell, in
    /// uavSim's order (x ascending, then y).
    pub fn newly_visible(&self) -> Vec<Pos> {
        let mut cells: Vec<Pos> = self
            .scene
            .visible_cells(self.position)
            .filter(|&p| self.remaining.get(p))
            .collect();
        cells.sort_by_key(|p| (p.x, p.y));
        cells
    }

    /// The action mask as bits (bit `i` allows the action with index `i`), at uavSim's
    /// "invariant" level:
    ///
    /// - landed: take off iff `budget >= 2`, charge iff `budget < capacity`;
    /// - flying: land iff on a landing cell; a move iff the target cell is in the map, not
    ///   blocked, and `budget > L(target)` (enough battery left to return to a landing cell).
    #[inline]
    pub fn mask_bits(&self) -> u8 {
        if self.landed {
            let take_off = (self.budget >= 2) as u8;
            let charge = (self.budget < self.config.max_budget()) as u8;
            return take_off << CppAction::TakeOff.index() | charge << CppAction::Charge.index();
        }
        let frame = self.scene.frame();
        let index = frame
            .index_of(self.position)
            .expect("the drone is in the frame");
        let mut bits = (self.scene.cell(index).landing as u8) << CppAction::Land.index();
        for (a, (dx, dy)) in MOVE_OFFSETS.iter().enumerate() {
            if let Some(i) = frame.index_of(self.position.offset(*dx, *dy)) {
                if (self.budget as i64) > self.scene.cell(i).move_limit as i64 {
                    bits |= 1 << a;
                }
            }
        }
        bits
    }

    /// The action mask.
    pub fn action_mask(&self) -> ActionMask<CppAction> {
        let bits = self.mask_bits();
        ActionMask::from_fn(|a: CppAction| bits >> a.index() & 1 == 1)
    }
}
