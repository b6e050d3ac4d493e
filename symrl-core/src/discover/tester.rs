//! The leaf test of the search: a candidate permutation's signs solved from the anchor's
//! responses, each sign choice confirmed with the dynamics, the near misses recorded.

use super::driver::Driver;
use super::probes::{Anchor, Probes};
use super::refine::Tolerance;
use super::responses::Responses;
use super::search::{self, Generator, LeafTest};
use super::{
    confirm, signs, ActionTable, DiscoverError, Dynamics, NearMiss, Settings, Symmetry, Tables,
};
use crate::{Permutation, SignedPermutation};
use std::collections::HashMap;
use std::time::Instant;

/// The leaf test of the search: solves a candidate's signs and confirms it.
pub(crate) struct Tester<'a, 'e, D: Dynamics> {
    /// The environment.
    pub driver: Driver<'e, D>,
    /// The responses of the anchor searched from.
    responses: Option<Responses>,
    probes: &'a Probes,
    settings: &'a Settings,
    state: Tolerance,
    reward: Tolerance,
    deadline: Option<Instant>,
    /// Every candidate confirmed, and whether it is a symmetry.
    tested: HashMap<CandidateKey, Option<Symmetry>>,
    /// The near misses found.
    pub near: Vec<NearMiss>,
    /// The candidates confirmed with the dynamics.
    pub confirmed: usize,
    /// Whether a candidate permutation had more free signs than were tried.
    pub cut: bool,
}

impl<'a, 'e, D: Dynamics> Tester<'a, 'e, D> {
    /// A test that confirms candidates on `probes` until `deadline`.
    pub fn new(
        driver: Driver<'e, D>,
        probes: &'a Probes,
        settings: &'a Settings,
        deadline: Option<Instant>,
    ) -> Self {
        let unset = Tolerance {
            absolute: 0.0,
            relative: 0.0,
        };
        Tester {
            driver,
            responses: None,
            probes,
            settings,
            state: unset,
            reward: unset,
            deadline,
            tested: HashMap::new(),
            near: Vec::new(),
            confirmed: 0,
            cut: false,
        }
    }

    /// Searches from `anchor`, the labels compared within the tolerance plus `relative`
    /// (`near` for the near misses), starting from the generators `known`.
    ///
    /// Values agree within twice the tolerance (the rounding of two steps) at the scale of
    /// the anchor's state or reward, and for the near misses also within `relative` of the
    /// smaller value.
    pub fn search(
        &mut self,
        anchor: &Anchor,
        relative: f64,
        known: Vec<Generator<Symmetry>>,
    ) -> Result<search::Generators<Symmetry>, DiscoverError<D::Error>> {
        let t = self.settings.tolerance;
        let tolerance = |scale: f64| Tolerance {
            absolute: 2.0 * t * (1.0 + scale),
            relative: 2.0 * t + relative,
        };
        self.state = tolerance(anchor.state_scale());
        self.reward = tolerance(anchor.reward_scale());
        let responses = Responses::of(anchor);
        let graph = responses.graph(self.state, self.reward);
        self.responses = Some(responses);
        search::search(&graph, self, known, self.settings.max_refinements)
    }

    /// Confirms one candidate; `Some` when it is a symmetry. Records it when it is a near
    /// miss.
    fn try_candidate(
        &mut self,
        state: SignedPermutation,
        action: ActionTable,
    ) -> Result<Option<Symmetry>, DiscoverError<D::Error>> {
        let key = candidate_key(&state, &action);
        if let Some(known) = self.tested.get(&key) {
            return Ok(known.clone());
        }
        self.confirmed += 1;
        let (tolerance, near) = (self.settings.tolerance, self.settings.near);
        let verdict = confirm::confirm(
            &mut self.driver,
            self.probes,
            &state,
            &action,
            tolerance,
            near,
        )?;
        let Some(observation) = verdict.observation else {
            self.tested.insert(key, None);
            return Ok(None);
        };
        let tables = Tables {
            state,
            observation,
            action,
        };
        if verdict.error <= tolerance && verdict.flag_mismatches == 0 {
            let symmetry = Symmetry {
                tables,
                max_error: verdict.error,
            };
            self.tested.insert(key, Some(symmetry.clone()));
            return Ok(Some(symmetry));
        }
        self.tested.insert(key, None);
        if verdict.error < near && verdict.change_error < near {
            self.near.push(NearMiss {
                tables,
                max_error: verdict.error,
                change_error: verdict.change_error,
                worst: verdict.worst,
                flag_mismatches: verdict.flag_mismatches,
                first_flag_mismatch: verdict.first_flag_mismatch,
            });
        }
        Ok(None)
    }
}

impl<D: Dynamics> LeafTest for Tester<'_, '_, D> {
    type Found = Symmetry;
    type Error = DiscoverError<D::Error>;

    fn test(&mut self, map: &[usize], identity: bool) -> Result<Vec<Symmetry>, Self::Error> {
        let responses = self.responses.as_ref().expect("set before each search");
        let (n, discrete) = (responses.state_len(), responses.discrete);
        let (state_map, action_map) = map.split_at(n);
        let action_map: Vec<usize> = action_map.iter().map(|v| v - n).collect();
        let Some(solution) =
            signs::solve(responses, state_map, &action_map, self.state, self.reward)
        else {
            return Ok(Vec::new());
        };
        let free = solution.free() as u32;
        if free > self.settings.max_free_signs {
            self.cut = true;
        }
        let choices = 1u64 << free.min(self.settings.max_free_signs);
        let mut found = Vec::new();
        // At the identity, the sign flips that commute form a vector space over GF(2):
        // keep a basis of the flips found, skip the choices it spans.
        let mut span = Span::default();
        let first = u64::from(identity);
        for choice in first..choices {
            if self.exhausted() {
                break;
            }
            if identity && span.contains(choice) {
                continue;
            }
            let (state_signs, action_signs) = solution.signs(choice);
            let state = signed(state_map, &state_signs);
            let action = if discrete {
                ActionTable::Discrete(
                    Permutation::from_images(action_map.clone()).expect("a vertex bijection"),
                )
            } else {
                ActionTable::Continuous(signed(&action_map, &action_signs))
            };
            if let Some(symmetry) = self.try_candidate(state, action)? {
                found.push(symmetry);
                if !identity {
                    break;
                }
                span.insert(choice);
            }
        }
        Ok(found)
    }

    fn exhausted(&self) -> bool {
        self.confirmed >= self.settings.max_confirmations
            || self.deadline.is_some_and(|d| Instant::now() >= d)
    }
}

/// The signed permutation sending entry `i` to `map[i]` with sign `signs[i]`.
fn signed(map: &[usize], signs: &[f64]) -> SignedPermutation {
    let perm = Permutation::from_images(map.to_vec()).expect("a vertex bijection");
    SignedPermutation::new(perm, signs.iter().map(|&s| s as f32).collect())
}

/// A candidate as a hashable key: the state's images and negations, the action's.
type CandidateKey = (Vec<usize>, Vec<bool>, Vec<usize>, Vec<bool>);

/// The key of a candidate.
fn candidate_key(state: &SignedPermutation, action: &ActionTable) -> CandidateKey {
    let parts = |p: &SignedPermutation| {
        (
            p.perm().images().to_vec(),
            p.signs().iter().map(|&s| s < 0.0).collect(),
        )
    };
    let (s, ss) = parts(state);
    let (a, sa) = match action {
        ActionTable::Discrete(p) => (p.images().to_vec(), Vec::new()),
        ActionTable::Continuous(p) => parts(p),
    };
    (s, ss, a, sa)
}

/// The span of bit vectors over GF(2), by a basis in echelon form.
#[derive(Default)]
struct Span {
    basis: Vec<u64>,
}

impl Span {
    fn reduce(&self, mut v: u64) -> u64 {
        for &b in &self.basis {
            v = v.min(v ^ b);
        }
        v
    }

    fn contains(&self, v: u64) -> bool {
        self.reduce(v) == 0
    }

    fn insert(&mut self, v: u64) {
        let r = self.reduce(v);
        if r != 0 {
            self.basis.push(r);
            self.basis.sort_unstable_by(|a, b| b.cmp(a));
        }
    }
}
