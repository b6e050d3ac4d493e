//! Checking that an environment's dynamics commute with its group.

use super::{StatefulEnv, Transition};
use crate::action::GroupAction;
use crate::group::Group;
use crate::laws::LawViolation;
use crate::space::ActionSpace;
use std::fmt::Debug;

/// An environment the group `G` acts on throughout: on its states, observations, actions
/// and action masks (each printable, for the messages of a failed check). What
/// [`check_symmetry`] and its variants need of an environment; implemented for every
/// [`StatefulEnv`] whose types act so, usually through the derive macro.
pub trait CheckableEnv<G: Group>:
    StatefulEnv<
    State: GroupAction<G> + Debug,
    Obs: GroupAction<G> + Debug,
    Action: GroupAction<G> + ActionSpace<Mask: GroupAction<G>>,
>
{
}

impl<G: Group, E> CheckableEnv<G> for E where
    E: StatefulEnv<
        State: GroupAction<G> + Debug,
        Obs: GroupAction<G> + Debug,
        Action: GroupAction<G> + ActionSpace<Mask: GroupAction<G>>,
    >
{
}

/// Checks that the dynamics of `env` commute with `G` in `state`, exactly: for every group
/// element `g` and every action `a` of [`ActionSpace::probes`] (every discrete action; of a
/// box: the bounds, the centre, points off every symmetry axis, with components of distinct
/// magnitudes, and points beyond the bounds),
///
/// - the mask moves with the actions, `mask(g·s) = K_g mask(s)`;
/// - the observation moves with the state, `obs(g·s) = L_g obs(s)`;
/// - stepping commutes: from `g·s`, the action `K_g a` leads to `g·s'` with the reward,
///   termination and truncation of `a` from `s`.
///
/// One line in a property test of a user's environment, here a walker on a line whose
/// reward is highest in the middle, symmetric under the mirror:
///
/// ```
/// use rand::RngCore;
/// use symrl_core::env::{check_symmetry, Env, EpisodeCounter, EpisodeStats, StatefulEnv, Transition};
/// use symrl_core::prelude::*;
///
/// #[derive(Clone, Copy, Debug, Default, PartialEq, GroupAction)]
/// struct At {
///     #[act(negate)]
///     x: i32,
/// }
///
/// #[derive(Clone, Copy, Debug, PartialEq, Eq, GroupAction, DiscreteAction)]
/// #[permute(actions)]
/// enum Step {
///     #[swap(Right)]
///     Left,
///     Right,
/// }
///
/// #[derive(Default)]
/// struct Line {
///     at: At,
///     episode: EpisodeCounter,
/// }
///
/// impl Env for Line {
///     type Obs = At;
///     type Action = Step;
///     fn reset(&mut self, _rng: &mut dyn RngCore) {
///         self.set_state(&At::default());
///     }
///     fn step(&mut self, step: Step) -> Transition {
///         self.at.x += if step == Step::Left { -1 } else { 1 };
///         let reward = -f64::from(self.at.x.abs());
///         self.episode.record(reward);
///         Transition { reward, terminated: false, truncated: false }
///     }
///     fn observe(&self) -> At {
///         self.at
///     }
///     fn action_mask(&self) -> ActionMask<Step> {
///         ActionMask::all_allowed()
///     }
///     fn stats(&self) -> EpisodeStats {
///         self.episode.stats(false, 0.0)
///     }
/// }
///
/// impl StatefulEnv for Line {
///     type State = At;
///     fn state(&self) -> At {
///         self.at
///     }
///     fn set_state(&mut self, at: &At) {
///         self.at = *at;
///         self.episode.restart();
///     }
/// }
///
/// check_symmetry::<Mirror, _>(&mut Line::default(), &At { x: 3 }).unwrap();
/// ```
///
/// Use [`check_symmetry_by`] where rounding makes the images agree only approximately, and
/// [`check_symmetry_with`] to step with actions of your own.
///
/// # Truncation
///
/// [`StatefulEnv::set_state`] starts the episode's counters over, so a time limit is
/// exercised only if the step counter is part of `State`: with the counter outside the
/// state, every step starts at step 0 and a truncation that breaks the symmetry (or a
/// time limit that is never reached) goes unnoticed. Keep the counter in the state (and
/// check from states near the limit) where truncation matters.
///
/// # Errors
/// The first disagreement, naming the element, the action and the values.
pub fn check_symmetry<G, E>(env: &mut E, state: &E::State) -> Result<(), LawViolation>
where
    G: Group,
    E: CheckableEnv<G>,
    E::State: PartialEq,
    E::Obs: PartialEq,
{
    check_symmetry_with::<G, E>(env, state, &E::Action::probes())
}

/// [`check_symmetry`] with the actions given: every element of `G` and every action of
/// `probes` (say, the actions where a user suspects an asymmetry, or draws of their own
/// from a box), compared exactly.
///
/// With the walker of [`check_symmetry`]'s example, stepping right only:
///
/// ```text
/// check_symmetry_with::<Mirror, _>(&mut Line::default(), &At { x: 3 }, &[Step::Right]).unwrap();
/// ```
///
/// # Errors
/// The first disagreement, naming the element, the action and the values.
pub fn check_symmetry_with<G, E>(
    env: &mut E,
    state: &E::State,
    probes: &[E::Action],
) -> Result<(), LawViolation>
where
    G: Group,
    E: CheckableEnv<G>,
    E::State: PartialEq,
    E::Obs: PartialEq,
{
    let exact = Comparisons {
        same_state: |a: &E::State, b: &E::State| a == b,
        same_obs: |a: &E::Obs, b: &E::Obs| a == b,
        reward_tolerance: 0.0,
    };
    check::<G, E>(env, state, probes, &exact)
}

/// [`check_symmetry`] with the comparisons given: `same_state` and `same_obs` decide when
/// two states or observations agree, and rewards may differ by `reward_tolerance`.
///
/// # Errors
/// The first disagreement, naming the element, the action and the values.
pub fn check_symmetry_by<G, E>(
    env: &mut E,
    state: &E::State,
    same_state: impl Fn(&E::State, &E::State) -> bool,
    same_obs: impl Fn(&E::Obs, &E::Obs) -> bool,
    reward_tolerance: f64,
) -> Result<(), LawViolation>
where
    G: Group,
    E: CheckableEnv<G>,
{
    let comparisons = Comparisons {
        same_state,
        same_obs,
        reward_tolerance,
    };
    check::<G, E>(env, state, &E::Action::probes(), &comparisons)
}

/// When two states, observations and rewards agree.
struct Comparisons<S, O> {
    same_state: S,
    same_obs: O,
    reward_tolerance: f64,
}

/// The check behind the public functions: every element, every probe.
fn check<G, E>(
    env: &mut E,
    state: &E::State,
    probes: &[E::Action],
    cmp: &Comparisons<impl Fn(&E::State, &E::State) -> bool, impl Fn(&E::Obs, &E::Obs) -> bool>,
) -> Result<(), LawViolation>
where
    G: Group,
    E: CheckableEnv<G>,
{
    let fail = |law: &'static str, detail: String| Err(LawViolation { law, detail });
    env.set_state(state);
    let (obs, mask) = (env.observe(), env.action_mask());
    for &g in G::elements() {
        let moved = state.act(g);
        env.set_state(&moved);
        if env.action_mask() != mask.act(g) {
            return fail(
                "mask equivariance",
                format!("under {g:?} the mask of {state:?} is not the image of its mask"),
            );
        }
        let moved_obs = env.observe();
        if !(cmp.same_obs)(&moved_obs, &obs.act(g)) {
            return fail(
                "observation equivariance",
                format!(
                    "under {g:?}: obs(g·s) = {moved_obs:?}, L_g obs(s) = {:?}",
                    obs.act(g)
                ),
            );
        }
        for a in probes {
            let (next, t) = step_from(env, state, a.clone());
            let (moved_next, moved_t) = step_from(env, &moved, a.act(g));
            if !(cmp.same_state)(&moved_next, &next.act(g)) {
                return fail(
                    "step equivariance",
                    format!(
                        "under {g:?}, {a:?}: from g·s the step leads to {moved_next:?}, g·s' is {:?}",
                        next.act(g)
                    ),
                );
            }
            if (t.reward - moved_t.reward).abs() > cmp.reward_tolerance
                || (t.terminated, t.truncated) != (moved_t.terminated, moved_t.truncated)
            {
                return fail(
                    "transition invariance",
                    format!("under {g:?}, {a:?}: {t:?} from s, {moved_t:?} from g·s"),
                );
            }
        }
    }
    env.set_state(state);
    Ok(())
}

/// The state and transition after `action` from `state`.
fn step_from<E: StatefulEnv>(
    env: &mut E,
    state: &E::State,
    action: E::Action,
) -> (E::State, Transition) {
    env.set_state(state);
    let t = env.step(action);
    (env.state(), t)
}
