//! Symmetries found, not only declared: the signed-permutation symmetries of an
//! environment, searched for in its dynamics, and the near misses.
//!
//! [`check_symmetry`](crate::env::check_symmetry) confirms a table a user wrote;
//! [`discover`] finds the tables. It drives any environment whose state can be set and read
//! as a flat vector ([`Dynamics`]) and looks for pairs `(P, Q)`: `P` a signed permutation
//! of the state entries, `Q` a permutation of the discrete actions or a signed permutation
//! of the entries of a continuous action, such that from every state `s` and action `a`
//!
//! - the step from `(P s, Q a)` leads to `P s'`, where `s'` follows `(s, a)`;
//! - with the same reward, termination and truncation;
//! - and the observations move by a signed permutation `R` of their own, `h(P s) = R h(s)`.
//!
//! Values agree as in `check_symmetry`: `|x - y| <= tolerance * (1 + max(|x|, |y|))`.
//!
//! A cart on a rail, pushed left or right, is symmetric under the mirror: the search finds
//! the table that negates both state entries and swaps the pushes (symrl-envs implements
//! [`Dynamics`] for its CartPole and Pendulum, which find their mirrors the same way):
//!
//! ```
//! use symrl_core::discover::{discover, Action, ActionSpec, ActionTable, Dynamics, Settings, Step};
//! use symrl_core::Permutation;
//!
//! /// Position and velocity; a push changes the velocity by 0.1, friction slows it.
//! struct Cart([f64; 2]);
//!
//! impl Dynamics for Cart {
//!     type Error = std::convert::Infallible;
//!     fn state_len(&self) -> usize {
//!         2
//!     }
//!     fn action_spec(&self) -> ActionSpec {
//!         ActionSpec::Discrete(2)
//!     }
//!     fn set_state(&mut self, state: &[f64]) -> Result<(), Self::Error> {
//!         self.0 = [state[0], state[1]];
//!         Ok(())
//!     }
//!     fn observe(&mut self) -> Result<Vec<f64>, Self::Error> {
//!         Ok(self.0.to_vec())
//!     }
//!     fn step(&mut self, action: &Action) -> Result<Step, Self::Error> {
//!         let push = if *action == Action::Discrete(1) { 0.1 } else { -0.1 };
//!         let [x, v] = self.0;
//!         let v = 0.9 * v + push;
//!         self.0 = [x + v, v];
//!         let reward = -x * x;
//!         Ok(Step { state: self.0.to_vec(), observation: self.0.to_vec(), reward, terminated: false, truncated: false })
//!     }
//! }
//!
//! let found = discover(&mut Cart([0.0; 2]), &Settings::default())?;
//! assert_eq!(found.generators.len(), 1);
//! let mirror = &found.generators[0].tables;
//! assert_eq!(mirror.state.signs(), [-1.0, -1.0]);
//! assert_eq!(mirror.action, ActionTable::Discrete(Permutation::from_images(vec![1, 0])?));
//! assert!(found.near.is_empty() && found.complete);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! # How it searches
//!
//! Plain enumeration is hopeless (`2^n n!` state tables alone), so the search uses
//! structure and confirms only what survives:
//!
//! 1. **Anchors.** The search looks for the symmetries that fix an *anchor* state
//!    ([`Settings::anchors`], by default zero; for a MuJoCo robot its default pose at rest)
//!    and the anchor actions (every discrete action, or the box's centre). It steps from the
//!    anchor and from the anchor with each state entry, and each action entry, raised and
//!    lowered by a perturbation. With several anchors it searches from each and keeps
//!    every symmetry it finds. A symmetry maps these responses onto each other: the odd
//!    and even parts of the response of entry `i` to entry `j`, in magnitude, are labels of
//!    an edge `j -> i` that every symmetry keeps.
//! 2. **Colour refinement.** The labels are sorted into classes (values within the tolerance
//!    always share one) and the entries are refined as colour refinement does for graph
//!    isomorphism: two entries stay alike only if their edges reach alike entries alike.
//! 3. **Assignment.** Individualizing one entry at a time and refining again walks the
//!    candidate permutations that the colours allow; for each, the signs follow from the
//!    responses (solved as parities), up to whole components that flip together. The search
//!    climbs a stabilizer chain: it looks for one symmetry per orbit of each base entry, so
//!    that the ones found generate the group, however large.
//! 4. **Confirmation.** Every surviving candidate is stepped: from each probe state (the
//!    anchor, states along seeded rollouts from the environment's own starts, states drawn
//!    around the anchor at several scales, and larger ones while some observation entry
//!    never changes) with each probe action (every discrete action; a box's corners, centre,
//!    points off every axis and beyond the bounds). The observation table is read off the
//!    observations of the probes (entries that agree in every probe, such as entries that
//!    are always zero, map to themselves in order). A candidate within `tolerance`
//!    everywhere is a symmetry.
//! 5. **Near misses.** The search runs once more with the labels compared within `near`
//!    of each other (relatively). A candidate whose largest distance lies above `tolerance`
//!    and below `near`, and whose differences stay within `near` of each state entry's
//!    largest change in a step (so that a table whose error hides in a small step, a
//!    position negated without its velocity, is not one), is a [`NearMiss`], reported with
//!    where its largest distance shows. Near misses are never among the generators. A
//!    symmetry broken by a small change of a parameter (a spring 1% stiffer, a push 1%
//!    stronger) is found so; one whose responses at the anchors differ by more than `near`
//!    (a joint with a spring where its mirror image has none) is not.
//!
//! # What it covers
//!
//! - Signed permutations only: of the state, the observation and a continuous action
//!   (a rotation by 45 degrees or a reflection that mixes entries is not found).
//! - States that can be set: the environment's state is a vector that determines its
//!   future; steps from a set state must not depend on what happened before.
//! - Observations that are functions of the state.
//! - Symmetries that fix an anchor and the anchor actions (and their products). A
//!   symmetry that moves every anchor is not looked for: choose anchors that the
//!   symmetries you expect fix (a pose with the robot's joints at zero, a target on the
//!   mirror's axis).
//!
//! # What it costs
//!
//! Measuring an anchor takes `2 n` steps per anchor action plus `2 m` for an `m`-entry box
//! (`n` state entries). The probes take `K` observations and `K A` steps (`K` probe states,
//! about 40 by default, `A` probe actions: every discrete action, or 13 points of a box);
//! each candidate that reaches confirmation costs as many again, fewer when it fails early.
//! Refinement and assignment take no steps; for tens of state entries they take
//! milliseconds. [`Discovery::steps`] counts the steps; symrl-py/README.md lists the steps
//! and seconds of Gymnasium's environments, up to Humanoid-v5 (47 state and 348 observation
//! entries: under a second). [`Settings::time_limit`], [`Settings::max_confirmations`] and
//! [`Settings::max_refinements`] bound a search; one cut short says so
//! ([`Discovery::complete`]).
//!
//! # Evidence, not proof
//!
//! A symmetry that [`discover`] reports commutes on the probed states and actions; that
//! makes it likely, not certain, to commute everywhere. An asymmetry that shows only in
//! states the probes never reach (beyond a joint limit, in a rare contact) is missed; an
//! observation entry that is the same in every probe is mapped to itself whatever the
//! truth. Confirm a found table on the states that matter to you with `check_symmetry`.

mod confirm;
mod driver;
mod dynamics;
mod outcome;
mod probes;
mod refine;
mod report;
mod responses;
mod search;
mod signs;
mod tester;

pub use dynamics::{Action, ActionSpec, Dynamics, Step};
pub use outcome::{ActionTable, Discovery, Discrepancy, NearMiss, Part, Symmetry, Tables};
pub use report::Names;

use crate::SignedPermutation;
use driver::Driver;
use probes::{Anchor, Probes};
use std::time::{Duration, Instant};
use tester::Tester;

/// How [`discover`] searches.
#[derive(Clone, Debug, PartialEq)]
pub struct Settings {
    /// Values agree when `|x - y| <= tolerance * (1 + max(|x|, |y|))`.
    pub tolerance: f64,
    /// Candidates whose largest distance lies above `tolerance` and below `near` are near
    /// misses (no second search when `near <= tolerance`).
    pub near: f64,
    /// The seed of the rollouts, the drawn states and the drawn probe actions.
    pub seed: u64,
    /// The anchor states (zero when empty); the probe states are drawn around the first.
    pub anchors: Vec<Vec<f64>>,
    /// By how much each entry of the anchor state is raised and lowered.
    pub perturbation: f64,
    /// Rollouts from the environment's own starts.
    pub rollouts: usize,
    /// Random steps along each rollout.
    pub rollout_steps: usize,
    /// The standard deviations of the states drawn around the anchor.
    pub noise_scales: Vec<f64>,
    /// States drawn at each scale.
    pub states_per_scale: usize,
    /// Larger scales, drawn from one at a time while some observation entry is the same in
    /// every probe.
    pub excite_scales: Vec<f64>,
    /// At most this many components of free signs are enumerated at one candidate
    /// permutation (`2^max_free_signs` sign choices).
    pub max_free_signs: u32,
    /// At most this many candidates are confirmed.
    pub max_confirmations: usize,
    /// At most this many pairs of colourings are refined in one search (one per anchor,
    /// and again for the near misses).
    pub max_refinements: usize,
    /// The search stops after this long (its result then says it is incomplete).
    pub time_limit: Option<Duration>,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            tolerance: 1e-6,
            near: 0.05,
            seed: 0,
            anchors: Vec::new(),
            perturbation: 0.1,
            rollouts: 4,
            rollout_steps: 5,
            noise_scales: vec![0.1, 0.3, 1.0],
            states_per_scale: 4,
            excite_scales: vec![2.0, 4.0, 8.0],
            max_free_signs: 8,
            max_confirmations: 1000,
            max_refinements: 100_000,
            time_limit: None,
        }
    }
}

/// Why [`discover`] cannot search.
#[derive(Debug, thiserror::Error)]
pub enum DiscoverError<E> {
    /// The environment failed.
    #[error("{0}")]
    Env(E),
    /// A setting out of its range.
    #[error("{name} is {value}; {expected}")]
    Setting {
        /// The setting.
        name: &'static str,
        /// Its value.
        value: f64,
        /// What it must be.
        expected: &'static str,
    },
    /// An anchor of another length than the state.
    #[error("the anchor has {got} entries, the state has {expected}")]
    AnchorLength {
        /// The state's length.
        expected: usize,
        /// The anchor's.
        got: usize,
    },
    /// The environment's state has no entries.
    #[error("the environment's state has no entries")]
    EmptyState,
    /// The environment has no actions (or a box of no entries).
    #[error("the environment has no actions")]
    NoActions,
    /// A box whose bounds differ in length.
    #[error("the action box has {low} lower and {high} upper bounds")]
    Bounds {
        /// The lower bounds' length.
        low: usize,
        /// The upper bounds'.
        high: usize,
    },
    /// A state of another length than the environment's.
    #[error("the environment returned a state of {got} entries; its state has {expected}")]
    StateLength {
        /// The state's length.
        expected: usize,
        /// The length returned.
        got: usize,
    },
    /// An observation of another length than the first.
    #[error(
        "the environment returned an observation of {got} entries, earlier ones had {expected}"
    )]
    ObservationLength {
        /// The first observation's length.
        expected: usize,
        /// This one's.
        got: usize,
    },
    /// A value that is not finite, where the search needs one (the anchor, the probes).
    #[error("{0}")]
    NotFinite(String),
}
/// Whether `p` moves no entry.
fn is_identity(p: &SignedPermutation) -> bool {
    (0..p.len()).all(|i| p.perm().apply(i) == i && p.signs()[i] > 0.0)
}

/// `p v` for a vector of `f64`: entry `i` moves to `p.perm().apply(i)` with its sign.
pub(crate) fn apply(p: &SignedPermutation, v: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; v.len()];
    for (i, x) in v.iter().enumerate() {
        out[p.perm().apply(i)] = f64::from(p.signs()[i]) * x;
    }
    out
}
/// Searches the signed-permutation symmetries of `env` and its near misses.
///
/// # Errors
/// A setting out of range, an anchor of the wrong length, an environment without state
/// entries or actions, an error of the environment, or a value that is not finite from the
/// anchor or a probe state.
pub fn discover<D: Dynamics>(
    env: &mut D,
    settings: &Settings,
) -> Result<Discovery, DiscoverError<D::Error>> {
    validate(settings)?;
    let started = Instant::now();
    let mut driver = Driver::new(env)?;
    let n = driver.state_len();
    let mut anchors = settings.anchors.clone();
    if anchors.is_empty() {
        anchors.push(vec![0.0; n]);
    }
    if let Some(bad) = anchors.iter().find(|a| a.len() != n) {
        return Err(DiscoverError::AnchorLength {
            expected: n,
            got: bad.len(),
        });
    }
    let mut measured = Vec::with_capacity(anchors.len());
    for anchor in anchors {
        measured.push(Anchor::measure(&mut driver, anchor, settings)?);
    }
    let probes = Probes::collect(&mut driver, &measured[0].state, settings)?;
    let deadline = settings.time_limit.map(|t| started + t);
    let mut tester = Tester::new(driver, &probes, settings, deadline);
    let mut generators: Vec<Symmetry> = Vec::new();
    let mut complete = true;
    for anchor in &measured {
        let found = tester.search(anchor, 0.0, Vec::new())?;
        complete &= found.complete;
        let mut known = found.generators;
        if settings.near > settings.tolerance && complete {
            let near = tester.search(anchor, settings.near, known)?;
            complete &= near.complete;
            known = near.generators;
        }
        for g in known {
            keep(&mut generators, g.found);
        }
    }
    Ok(Discovery {
        generators,
        near: tester.near,
        complete: complete && !tester.cut,
        probe_states: probes.states.len(),
        probe_actions: probes.actions.len(),
        unexcited: probes.unexcited(),
        confirmed: tester.confirmed,
        steps: tester.driver.steps(),
        elapsed: started.elapsed(),
        tolerance: settings.tolerance,
        near_limit: settings.near,
        state_len: n,
        observation_len: probes.observations[0].len(),
        actions: tester.driver.spec().clone(),
    })
}

/// Adds `found` to `generators` unless it moves neither the observation nor the action
/// (the sign of a state entry that nothing observes or depends on: invisible to an agent),
/// or does to both what a generator already does: the group is keyed by what it does to the
/// observation.
fn keep(generators: &mut Vec<Symmetry>, found: Symmetry) {
    let t = &found.tables;
    let visible = !is_identity(&t.observation) || !t.action.is_identity();
    let new = !generators
        .iter()
        .any(|h| h.tables.observation == t.observation && h.tables.action == t.action);
    if visible && new {
        generators.push(found);
    }
}

fn validate<E>(s: &Settings) -> Result<(), DiscoverError<E>> {
    let check = |name: &'static str, value: f64, ok: bool, expected: &'static str| {
        if ok {
            Ok(())
        } else {
            Err(DiscoverError::Setting {
                name,
                value,
                expected,
            })
        }
    };
    check(
        "tolerance",
        s.tolerance,
        s.tolerance >= 0.0 && s.tolerance.is_finite(),
        "it must be finite and at least 0",
    )?;
    check(
        "near",
        s.near,
        s.near >= 0.0 && s.near.is_finite(),
        "it must be finite and at least 0",
    )?;
    check(
        "perturbation",
        s.perturbation,
        s.perturbation > 0.0 && s.perturbation.is_finite(),
        "it must be finite and positive",
    )?;
    if let Some(bad) = s
        .noise_scales
        .iter()
        .chain(&s.excite_scales)
        .find(|x| !(x.is_finite() && **x > 0.0))
    {
        check(
            "a noise scale",
            *bad,
            false,
            "scales must be finite and positive",
        )?;
    }
    if let Some(bad) = s.anchors.iter().flatten().find(|x| !x.is_finite()) {
        check("an anchor entry", *bad, false, "anchors must be finite")?;
    }
    check(
        "max_free_signs",
        f64::from(s.max_free_signs),
        s.max_free_signs <= 20,
        "it must be at most 20",
    )
}
#[cfg(test)]
mod tests;
