//! What a search returns: the tables of each symmetry and near miss, where a near miss
//! fails, and the group the symmetries generate.

use super::{apply, is_identity, Action, ActionSpec};
use crate::tables::{Closure, ClosureError, Representation};
use crate::{Permutation, SignedPermutation};
use std::time::Duration;

/// How a candidate moves the actions.
#[derive(Clone, Debug, PartialEq)]
pub enum ActionTable {
    /// Discrete action `a` becomes `perm.apply(a)`.
    Discrete(Permutation),
    /// A continuous action moves as the signed permutation does.
    Continuous(SignedPermutation),
}

impl ActionTable {
    /// Whether it moves no action (no entry).
    pub fn is_identity(&self) -> bool {
        match self {
            ActionTable::Discrete(p) => (0..p.len()).all(|a| p.apply(a) == a),
            ActionTable::Continuous(p) => is_identity(p),
        }
    }

    /// The image of `action`.
    pub fn apply(&self, action: &Action) -> Action {
        match (self, action) {
            (ActionTable::Discrete(p), Action::Discrete(a)) => Action::Discrete(p.apply(*a)),
            (ActionTable::Continuous(p), Action::Continuous(v)) => Action::Continuous(apply(p, v)),
            _ => action.clone(),
        }
    }
}

/// The tables of one candidate: on the state, the observation and the actions.
#[derive(Clone, Debug, PartialEq)]
pub struct Tables {
    /// On the state: entry `i` moves to `state.perm().apply(i)` with sign
    /// `state.signs()[i]`.
    pub state: SignedPermutation,
    /// On the observation, as read off the probes.
    pub observation: SignedPermutation,
    /// On the actions.
    pub action: ActionTable,
}

/// A symmetry: a candidate that commutes within the tolerance on every probe.
#[derive(Clone, Debug, PartialEq)]
pub struct Symmetry {
    /// Its tables.
    pub tables: Tables,
    /// The largest distance seen, at most the tolerance.
    pub max_error: f64,
}

/// What part of a step disagrees.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Part {
    /// An entry of the next state.
    State,
    /// An entry of the observation (of a probe state, or after a step).
    Observation,
    /// The reward.
    Reward,
    /// The termination.
    Terminated,
    /// The truncation.
    Truncated,
}

/// Where a candidate's images disagree with what they should be.
#[derive(Clone, Debug, PartialEq)]
pub struct Discrepancy {
    /// What disagrees.
    pub part: Part,
    /// Its entry (`0` for the reward and the flags).
    pub entry: usize,
    /// The probe state `s`.
    pub state: Vec<f64>,
    /// The probe action `a` (`None` for the observation of the state itself).
    pub action: Option<Action>,
    /// The value from the moved state and action, `(P s, Q a)`.
    pub moved: f64,
    /// The value it should be: the moved value of the step from `(s, a)`.
    pub expected: f64,
    /// Their distance.
    pub error: f64,
}

/// A candidate that commutes only nearly: its largest distance lies above the tolerance
/// and below `near`.
#[derive(Clone, Debug, PartialEq)]
pub struct NearMiss {
    /// Its tables.
    pub tables: Tables,
    /// The largest distance of a state, observation or reward entry.
    pub max_error: f64,
    /// The largest difference of a next-state entry, relative to the largest change of
    /// that entry in a step (below `near` for every near miss).
    pub change_error: f64,
    /// Where the largest distance shows (`None` when every value agrees and only the flags
    /// differ).
    pub worst: Option<Discrepancy>,
    /// How many steps terminated or truncated on one side only.
    pub flag_mismatches: usize,
    /// The first of them.
    pub first_flag_mismatch: Option<Discrepancy>,
}

/// What [`discover`](super::discover()) found.
#[derive(Clone, Debug, PartialEq)]
pub struct Discovery {
    /// Symmetries that generate the group found (empty: only the identity commutes). Each
    /// moves the observation or the action; of symmetries that do the same to both, one is
    /// kept.
    pub generators: Vec<Symmetry>,
    /// Near misses, never among the generators.
    pub near: Vec<NearMiss>,
    /// Whether the search finished (`false`: out of time or budget; the generators then
    /// generate a subgroup of what a finished search would find).
    pub complete: bool,
    /// The number of probe states.
    pub probe_states: usize,
    /// The number of probe actions.
    pub probe_actions: usize,
    /// Observation entries that were the same in every probe (mapped to themselves).
    pub unexcited: Vec<usize>,
    /// The number of candidates confirmed with the dynamics.
    pub confirmed: usize,
    /// The steps taken.
    pub steps: usize,
    /// The time taken.
    pub elapsed: Duration,
    /// The settings' tolerance.
    pub tolerance: f64,
    /// The settings' `near`.
    pub near_limit: f64,
    /// The number of state entries.
    pub state_len: usize,
    /// The number of observation entries.
    pub observation_len: usize,
    /// The actions.
    pub actions: ActionSpec,
}

impl Discovery {
    /// The group the generators generate, closed with its tables on the observation, the
    /// action and the state (in that order; with no generator, the trivial group).
    ///
    /// # Errors
    /// When the closure refuses the tables (more elements than
    /// [`MAX_ORDER`](crate::group::MAX_ORDER), or tables that break a relation of the
    /// observation's).
    pub fn group(&self) -> Result<Closure, ClosureError> {
        let identity = || Tables {
            state: SignedPermutation::identity(self.state_len),
            observation: SignedPermutation::identity(self.observation_len),
            action: match &self.actions {
                ActionSpec::Discrete(k) => ActionTable::Discrete(Permutation::identity(*k)),
                ActionSpec::Continuous { low, .. } => {
                    ActionTable::Continuous(SignedPermutation::identity(low.len()))
                }
            },
        };
        let tables: Vec<Tables> = if self.generators.is_empty() {
            vec![identity()]
        } else {
            self.generators.iter().map(|g| g.tables.clone()).collect()
        };
        let signed = |f: fn(&Tables) -> &SignedPermutation| tables.iter().map(f).cloned().collect();
        let action = match &self.actions {
            ActionSpec::Discrete(_) => Representation::permutations(
                "action",
                tables
                    .iter()
                    .map(|t| match &t.action {
                        ActionTable::Discrete(p) => p.clone(),
                        ActionTable::Continuous(p) => p.perm().clone(),
                    })
                    .collect(),
            ),
            ActionSpec::Continuous { .. } => Representation::signed(
                "action",
                tables
                    .iter()
                    .map(|t| match &t.action {
                        ActionTable::Continuous(p) => p.clone(),
                        ActionTable::Discrete(p) => {
                            SignedPermutation::new(p.clone(), vec![1.0; p.len()])
                        }
                    })
                    .collect(),
            ),
        };
        Closure::new(
            None,
            vec![
                Representation::signed("observation", signed(|t| &t.observation)),
                action,
                Representation::signed("state", signed(|t| &t.state)),
            ],
        )
    }
}
