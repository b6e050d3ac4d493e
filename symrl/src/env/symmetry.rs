//! Checking that an environment's dynamics commute with its group.

use super::{StatefulEnv, Transition};
use crate::action::{ActionSpace, GroupAction};
use crate::group::Group;
use crate::laws::LawViolation;
use std::fmt::Debug;

/// Checks that the dynamics of `env` commute with `G` in `state`, exactly: for every group
/// element `g` and every action `a` (of a continuous action: the probes of
/// [`ActionSpace::probes`], the bounds, the centre, points beyond the bounds),
///
/// - the mask moves with the actions, `mask(g·s) = K_g mask(s)`;
/// - the observation moves with the state, `obs(g·s) = L_g obs(s)`;
/// - stepping commutes: from `g·s`, the action `K_g a` leads to `g·s'` with the reward,
///   termination and truncation of `a` from `s`.
///
/// One line in a property test of a user's environment:
///
/// ```
/// use symrl::env::check_symmetry;
/// use symrl::envs::cartpole::{CartPole, CartPoleState};
/// use symrl::group::Mirror;
///
/// let state = CartPoleState::new([0.1, -0.3, 0.05, 0.2]);
/// check_symmetry::<Mirror, _>(&mut CartPole::new(), &state).unwrap();
/// ```
///
/// Use [`check_symmetry_by`] where rounding makes the images agree only approximately.
///
/// # Errors
/// The first disagreement, naming the element, the action and the values.
pub fn check_symmetry<G, E>(env: &mut E, state: &E::State) -> Result<(), LawViolation>
where
    G: Group,
    E: StatefulEnv,
    E::State: GroupAction<G> + PartialEq + Debug,
    E::Obs: GroupAction<G> + PartialEq + Debug,
    E::Action: GroupAction<G>,
    <E::Action as ActionSpace>::Mask: GroupAction<G>,
{
    check_symmetry_by::<G, E>(env, state, |a, b| a == b, |a, b| a == b, 0.0)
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
    E: StatefulEnv,
    E::State: GroupAction<G> + Debug,
    E::Obs: GroupAction<G> + Debug,
    E::Action: GroupAction<G>,
    <E::Action as ActionSpace>::Mask: GroupAction<G>,
{
    let fail = |law: &'static str, detail: String| Err(LawViolation { law, detail });
    env.set_state(state);
    let (obs, mask) = (env.observe(), env.action_mask());
    for &g in G::ELEMENTS {
        let moved = state.act(g);
        env.set_state(&moved);
        if env.action_mask() != mask.act(g) {
            return fail(
                "mask equivariance",
                format!("under {g:?} the mask of {state:?} is not the image of its mask"),
            );
        }
        let moved_obs = env.observe();
        if !same_obs(&moved_obs, &obs.act(g)) {
            return fail(
                "observation equivariance",
                format!(
                    "under {g:?}: obs(g·s) = {moved_obs:?}, L_g obs(s) = {:?}",
                    obs.act(g)
                ),
            );
        }
        for a in E::Action::probes() {
            let (next, t) = step_from(env, state, a.clone());
            let (moved_next, moved_t) = step_from(env, &moved, a.act(g));
            if !same_state(&moved_next, &next.act(g)) {
                return fail(
                    "step equivariance",
                    format!(
                        "under {g:?}, {a:?}: from g·s the step leads to {moved_next:?}, g·s' is {:?}",
                        next.act(g)
                    ),
                );
            }
            if (t.reward - moved_t.reward).abs() > reward_tolerance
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
