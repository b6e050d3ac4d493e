//! The environment: a set of maps, random scenarios, and the [`Env`] interface.

use super::action::CppAction;
use super::config::{ConfigError, CppConfig};
use super::dynamics::StepOutcome;
use super::map::MapLayers;
use super::observation::CppObservation;
use super::scene::{FrameError, Scene};
use super::state::{CppState, Scenario};
use super::targets::random_target;
use rand::{Rng, RngCore, SeedableRng};
use std::sync::Arc;
use symrl_core::env::{Env, EpisodeStats, Transition};
use symrl_core::group::{GridSymmetry, C4};
use symrl_core::space::ActionMask;
use symrl_core::GroupAction;

/// The maps of one environment, placed in a common square frame.
#[derive(Clone, Debug, PartialEq)]
pub struct MapSet {
    side: usize,
    scenes: Vec<Arc<Scene>>,
}

impl MapSet {
    /// The maps padded to one square frame whose side is the largest map side, and at least
    /// `config.min_size` (uavSim pads every map to 50x50).
    ///
    /// # Errors
    /// As [`with_side`](Self::with_side).
    pub fn new(maps: &[MapLayers], config: &CppConfig) -> Result<Self, FrameError> {
        let largest = maps
            .iter()
            .map(|m| m.shape().rows.max(m.shape().cols))
            .max()
            .unwrap_or(0);
        Self::with_side(maps, largest.max(config.min_size), config)
    }

    /// The maps padded to a `side x side` frame.
    ///
    /// # Errors
    /// When `maps` is empty or a map does not fit (see [`Scene::new`]).
    pub fn with_side(
        maps: &[MapLayers],
        side: usize,
        config: &CppConfig,
    ) -> Result<Self, FrameError> {
        if maps.is_empty() {
            return Err(FrameError::NoMaps);
        }
        let scenes = maps
            .iter()
            .map(|m| Scene::new(m, side, config).map(Arc::new))
            .collect::<Result<_, _>>()?;
        Ok(MapSet { side, scenes })
    }

    /// Every scene followed by its images under the other elements of `G`, named
    /// `name@g` (for `C4`: `manhattan32@rot90`, ...). With `C4`, this is the training set of
    /// the `augment` configuration.
    pub fn with_transforms<G: GridSymmetry>(&self) -> Self {
        let scenes = self
            .scenes
            .iter()
            .flat_map(|s| G::elements().iter().map(move |&g| transform_scene(s, g)))
            .collect();
        MapSet {
            side: self.side,
            scenes,
        }
    }

    /// Every scene and its three rotations: [`with_transforms`](Self::with_transforms) over
    /// `C4`.
    pub fn with_rotations(&self) -> Self {
        self.with_transforms::<C4>()
    }

    /// Every scene transformed by `g` (named `name@g` unless `g` is the identity).
    pub fn transformed<G: GridSymmetry>(&self, g: G) -> Self {
        let scenes = self.scenes.iter().map(|s| transform_scene(s, g)).collect();
        MapSet {
            side: self.side,
            scenes,
        }
    }

    /// The side of the common frame.
    pub fn side(&self) -> usize {
        self.side
    }

    /// The scenes.
    pub fn scenes(&self) -> &[Arc<Scene>] {
        &self.scenes
    }

    /// Number of maps.
    pub fn len(&self) -> usize {
        self.scenes.len()
    }

    /// Whether there is no map (never true for a constructed set).
    pub fn is_empty(&self) -> bool {
        self.scenes.is_empty()
    }

    /// The scene called `name`.
    pub fn get(&self, name: &str) -> Option<&Arc<Scene>> {
        self.scenes.iter().find(|s| s.name() == name)
    }

    /// The map names, in order.
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.scenes.iter().map(|s| s.name())
    }
}

/// The image of a scene under `g`, named `name@g` unless `g` is the identity.
fn transform_scene<G: GridSymmetry>(scene: &Arc<Scene>, g: G) -> Arc<Scene> {
    if g == G::identity() {
        return scene.clone();
    }
    let name = format!("{}@{:?}", scene.name(), g.to_d4());
    Arc::new(scene.as_ref().act(g).renamed(name))
}

impl Scenario {
    /// A random scenario on `scene`, as uavSim's reset draws one: a uniformly random start
    /// cell, a battery of `round(uniform(budget_range))` and a random target zone.
    pub fn random(scene: &Arc<Scene>, config: &CppConfig, rng: &mut impl Rng) -> Self {
        let starts = scene.start_cells();
        let position = starts[rng.gen_range(0..starts.len())];
        let (lo, hi) = config.budget_range;
        let budget = rng.gen_range(lo as f64..=hi as f64).round_ties_even() as u32;
        Scenario {
            scene: scene.clone(),
            position,
            budget,
            target: random_target(scene, &config.targets, rng),
        }
    }
}

/// The UAV coverage path planning environment over a set of maps.
///
/// `reset` draws a random map and scenario; [`reset_to`](Self::reset_to) starts a given one
/// (for evaluation and replay).
#[derive(Clone, Debug)]
pub struct CppEnv {
    maps: Arc<MapSet>,
    state: CppState,
}

impl CppEnv {
    /// An environment over `maps`, starting in a scenario on the first map drawn from a
    /// fixed seed (call [`Env::reset`] before use).
    ///
    /// # Errors
    /// When the configuration is invalid.
    pub fn new(config: CppConfig, maps: Arc<MapSet>) -> Result<Self, ConfigError> {
        config.validate()?;
        let mut rng = rand::rngs::SmallRng::seed_from_u64(0);
        let scenario = Scenario::random(&maps.scenes()[0], &config, &mut rng);
        let state = CppState::new(Arc::new(config), &scenario);
        Ok(CppEnv { maps, state })
    }

    /// The maps.
    pub fn maps(&self) -> &Arc<MapSet> {
        &self.maps
    }

    /// The configuration.
    pub fn config(&self) -> &CppConfig {
        self.state.config()
    }

    /// The current state.
    pub fn state(&self) -> &CppState {
        &self.state
    }

    /// A random scenario on a uniformly drawn map.
    pub fn random_scenario(&self, rng: &mut impl Rng) -> Scenario {
        let scene = &self.maps.scenes()[rng.gen_range(0..self.maps.len())];
        Scenario::random(scene, self.state.config(), rng)
    }

    /// Starts the episode of `scenario` (whose scene need not belong to the map set).
    pub fn reset_to(&mut self, scenario: &Scenario) {
        self.state.reset(scenario);
    }

    /// Applies one action and reports everything about the step.
    pub fn step_outcome(&mut self, action: CppAction) -> StepOutcome {
        self.state.step(action)
    }

    /// The action mask as bits (bit `i`: action `i` allowed).
    pub fn mask_bits(&self) -> u8 {
        self.state.mask_bits()
    }

    /// A uniformly random allowed action (any action when none is allowed).
    pub fn random_valid_action(&self, rng: &mut impl Rng) -> CppAction {
        random_allowed(self.state.mask_bits(), rng)
    }
}

/// A uniformly random action among the set bits of `mask` (any action when it is empty).
pub fn random_allowed(mask: u8, rng: &mut impl Rng) -> CppAction {
    let mask = if mask == 0 { 0x7f } else { mask };
    let mut k = rng.gen_range(0..mask.count_ones());
    let mut bits = mask;
    loop {
        let b = bits.trailing_zeros();
        if k == 0 {
            return CppAction::from_u8(b as u8).expect("mask bits are action indices");
        }
        k -= 1;
        bits &= bits - 1;
    }
}

impl Env for CppEnv {
    type Obs = CppObservation;
    type Action = CppAction;

    fn reset(&mut self, mut rng: &mut dyn RngCore) {
        let scenario = self.random_scenario(&mut rng);
        self.reset_to(&scenario);
    }

    fn step(&mut self, action: CppAction) -> Transition {
        let out = self.state.step(action);
        Transition {
            reward: out.reward,
            terminated: out.terminated,
            truncated: out.truncated,
        }
    }

    fn observe(&self) -> CppObservation {
        self.state.observe()
    }

    fn observe_into(&self, obs: &mut CppObservation) {
        self.state.observe_into(obs);
    }

    fn action_mask(&self) -> ActionMask<CppAction> {
        self.state.action_mask()
    }

    fn stats(&self) -> EpisodeStats {
        EpisodeStats {
            steps: self.state.steps(),
            total_reward: self.state.episodic_reward(),
            solved: self.state.task_solved(),
            progress: self.state.collection_ratio(),
        }
    }
}
