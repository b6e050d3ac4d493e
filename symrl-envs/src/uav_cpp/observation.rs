//! The observation: uavSim's "plain" map observation.

use super::action::CppAction;
use super::state::CppState;
use symrl::Observation;
use symrl_core::grid::Grid;
use symrl_core::space::ActionMask;
use symrl_core::{DiscreteAction, GroupAction};

/// The channels of the observation's map, in order.
pub mod channel {
    /// Landing zone (also set on padding).
    pub const LANDING: usize = 0;
    /// No-fly zone.
    pub const NFZ: usize = 1;
    /// Obstacles (also set on padding).
    pub const OBSTACLE: usize = 2;
    /// Target cells not seen yet.
    pub const TARGET: usize = 3;
    /// One-hot position of the drone.
    pub const POSITION: usize = 4;
    /// Position history: `decay^k` on a cell last visited `k` steps ago, 0 if never.
    pub const HISTORY: usize = 5;
    /// Number of channels.
    pub const COUNT: usize = 6;
}

/// What the agent sees: the whole (padded) map in six channels ([`channel`]), the scalars
/// `[budget / capacity, landed]` and the action mask.
///
/// The map turns as an image and the mask moves with the actions; the scalars are
/// invariant.
#[derive(Clone, Debug, PartialEq, GroupAction, Observation)]
pub struct CppObservation {
    /// `side x side x 6` feature grid.
    #[rotate(grid)]
    #[input(map)]
    pub map: Grid<f32>,
    /// `[budget / capacity, landed]`.
    pub scalars: Vec<f32>,
    /// The allowed actions (applied to the policy, not read by the network).
    #[rotate(nested)]
    #[input(skip)]
    pub mask: ActionMask<CppAction>,
}

impl CppObservation {
    /// An empty observation, to be filled by [`CppState::observe_into`].
    pub fn empty() -> Self {
        CppObservation {
            map: Grid::filled(symrl_core::grid::GridShape::square(0), channel::COUNT, 0.0),
            scalars: vec![0.0; 2],
            mask: ActionMask::from_fn(|_| false),
        }
    }
}

impl CppState {
    /// The observation of this state.
    pub fn observe(&self) -> CppObservation {
        let mut obs = CppObservation::empty();
        self.observe_into(&mut obs);
        obs
    }

    /// Writes the observation into `obs`, reusing its buffers when the frame keeps its
    /// shape: the static channels are copied from the scene's template, then only the
    /// target cells, the position and the visited cells are written.
    pub fn observe_into(&self, obs: &mut CppObservation) {
        let frame = self.scene.frame();
        if obs.map.shape() != frame || obs.map.channels() != channel::COUNT {
            obs.map = Grid::filled(frame, channel::COUNT, 0.0);
        }
        let data = obs.map.as_mut_slice();
        data.copy_from_slice(self.scene.obs_template());
        let at = |p| {
            frame
                .index_of(p)
                .expect("cells of the state are in the frame")
                * channel::COUNT
        };
        for p in self.remaining.ones() {
            data[at(p) + channel::TARGET] = 1.0;
        }
        data[at(self.position) + channel::POSITION] = 1.0;
        for (p, age) in self.visits() {
            data[at(p) + channel::HISTORY] = self.history_value(age);
        }
        obs.scalars.clear();
        obs.scalars
            .push((self.budget as f64 / self.config.max_budget() as f64) as f32);
        obs.scalars.push(if self.landed { 1.0 } else { 0.0 });
        let bits = self.mask_bits();
        for a in CppAction::all() {
            obs.mask.set(a, bits >> a.index() & 1 == 1);
        }
    }
}
