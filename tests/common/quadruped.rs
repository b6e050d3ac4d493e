//! A toy quadruped under its two mirrors (left-right, front-back): the group `K4 = C2 x C2`
//! generated at run time from the mirrors' tables, as a user whose group the library does
//! not ship writes it, with the public API only.
#![allow(dead_code)] // each test binary uses a different subset

use rand::{Rng, RngCore};
use std::sync::OnceLock;
use symrl::env::{Env, EpisodeCounter, EpisodeStats, StatefulEnv, Transition};
use symrl::group::{Element, GroupSlot};
use symrl::prelude::*;
use symrl::tables::{signed_from_gather, Closure, Representation};
use symrl::{Permutation, SignedPermutation};

symrl::group_slot! {
    /// Where the quadruped's mirror group lives.
    pub Mirrors
}

/// The quadruped's mirror group.
pub type K4 = Element<Mirrors>;

/// Episode length.
pub const STEPS: u32 = 20;

fn signed(indices: &[usize], negated: &[usize]) -> SignedPermutation {
    let signs: Vec<f32> = (0..indices.len())
        .map(|i| if negated.contains(&i) { -1.0 } else { 1.0 })
        .collect();
    signed_from_gather(indices, &signs).expect("a permutation")
}

/// The group and its tables, closed once and installed in [`Mirrors`]: observations (four
/// leg heights front-left, front-right, hind-left, hind-right; a lateral and a
/// longitudinal velocity) and the four lift actions (in leg order).
pub fn closure() -> &'static Closure {
    static CLOSURE: OnceLock<Closure> = OnceLock::new();
    CLOSURE.get_or_init(|| {
        let obs = vec![
            signed(&[1, 0, 3, 2, 4, 5], &[4]),
            signed(&[2, 3, 0, 1, 4, 5], &[5]),
        ];
        let perm = |images: Vec<usize>| Permutation::from_images(images).expect("a permutation");
        let actions = vec![perm(vec![1, 0, 3, 2]), perm(vec![2, 3, 0, 1])];
        let closure = Closure::new(
            Some(vec!["left_right".into(), "front_back".into()]),
            vec![
                Representation::signed("observation", obs),
                Representation::permutations("action", actions),
            ],
        )
        .expect("the mirrors are one group");
        Mirrors::install(closure.group()).expect("the slot holds this group only");
        closure
    })
}

/// The action tables, one permutation per element.
fn action_tables() -> &'static [Permutation] {
    static TABLES: OnceLock<Vec<Permutation>> = OnceLock::new();
    TABLES.get_or_init(|| closure().permutations(1))
}

/// Closes the group and installs it (before [`K4`]'s elements are used).
pub fn install() {
    closure();
}

/// What the quadruped sees: its state.
#[derive(Clone, Debug, PartialEq, Observation)]
pub struct QuadObs {
    /// Leg heights (front-left, front-right, hind-left, hind-right), lateral and
    /// longitudinal velocity.
    pub values: [f32; 6],
}

impl GroupAction<K4> for QuadObs {
    fn act(&self, g: K4) -> Self {
        let moved = closure().signed(0)[g.index()].apply(&self.values);
        QuadObs {
            values: moved.try_into().expect("six entries"),
        }
    }
}

/// Lift one leg.
#[derive(Clone, Copy, Debug, PartialEq, Eq, DiscreteAction)]
pub enum Lift {
    /// The front-left leg.
    FrontLeft,
    /// The front-right leg.
    FrontRight,
    /// The hind-left leg.
    HindLeft,
    /// The hind-right leg.
    HindRight,
}

impl GroupAction<K4> for Lift {
    fn act(&self, g: K4) -> Self {
        Lift::from_index(action_tables()[g.index()].apply(self.index())).expect("four lifts")
    }
}

/// The quadruped: a lifted leg rises, the legs sag, the body drifts toward the side and end
/// with the higher legs. Every sum pairs the legs so that the mirrors permute its terms
/// without reordering the floating-point additions: the dynamics commute exactly.
#[derive(Clone, Debug)]
pub struct Quadruped {
    state: QuadObs,
    episode: EpisodeCounter,
}

impl Quadruped {
    /// A quadruped at rest.
    pub fn new() -> Self {
        Quadruped {
            state: QuadObs { values: [0.0; 6] },
            episode: EpisodeCounter::default(),
        }
    }
}

impl Default for Quadruped {
    fn default() -> Self {
        Self::new()
    }
}

impl Env for Quadruped {
    type Obs = QuadObs;
    type Action = Lift;

    fn reset(&mut self, rng: &mut dyn RngCore) {
        self.state.values = [0.0; 6].map(|_| rng.gen_range(-0.5..0.5));
        self.episode.restart();
    }

    fn step(&mut self, action: Lift) -> Transition {
        let v = &mut self.state.values;
        v[action.index()] += 0.2;
        for h in &mut v[..4] {
            *h *= 0.9;
        }
        let lateral = (v[0] + v[2]) - (v[1] + v[3]);
        let longitudinal = (v[0] + v[1]) - (v[2] + v[3]);
        v[4] = 0.9 * v[4] + 0.1 * lateral;
        v[5] = 0.9 * v[5] + 0.1 * longitudinal;
        let height = (v[0] + v[1]) + (v[2] + v[3]);
        let reward = f64::from(0.1 * height - (v[4] * v[4] + v[5] * v[5]));
        self.episode.record(reward);
        Transition {
            reward,
            terminated: false,
            truncated: self.episode.steps() >= STEPS,
        }
    }

    fn observe(&self) -> QuadObs {
        self.state.clone()
    }

    fn action_mask(&self) -> ActionMask<Lift> {
        ActionMask::all_allowed()
    }

    fn stats(&self) -> EpisodeStats {
        self.episode.stats(false, 0.0)
    }
}

impl StatefulEnv for Quadruped {
    type State = QuadObs;

    fn state(&self) -> QuadObs {
        self.state.clone()
    }

    fn set_state(&mut self, state: &QuadObs) {
        self.state = state.clone();
        self.episode.restart();
    }
}
