//! Running a trained agent on fixed scenarios.

use super::family::PolicyFamily;
use super::policy::ActorCritic;
use super::symmetric_env::SymmetricEnv;
use crate::env::{Env, EpisodeStats};
use crate::group::Group;
use crate::model::{InputError, Network};
use crate::space::ActionSpace;
use dfdx::prelude::Cpu;
use rand::rngs::StdRng;
use rand::SeedableRng;

/// The policy family of an environment's actions.
type Family<E> = <<E as Env>::Action as ActionSpace>::Kind;

/// How an agent picks its actions.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ActionChoice {
    /// The most probable action (the reference's evaluation, `stochastic: false`); for
    /// continuous actions the policy's mean.
    Greedy,
    /// A draw from the policy.
    Sample,
}

/// Runs one episode in each environment, after `reset(i, env)` set up its scenario, in
/// lockstep with batched inference; returns each episode's statistics. `on_step(i, env,
/// action)` sees every environment after each of its steps (for recording trajectories).
/// Continuous actions are clipped to their bounds before they are applied.
///
/// [`evaluate_policy`] runs the same episodes with any policy (a heuristic, a random
/// policy, the agent read through [`ActorCritic::policy`]).
///
/// # Errors
/// When the observations do not make an input of the networks.
pub fn evaluate<E, G, N>(
    nets: &ActorCritic<N, impl Network<Input = N::Input>>,
    envs: &mut [E],
    reset: impl FnMut(usize, &mut E),
    choice: ActionChoice,
    sampling_seed: u64,
    on_step: impl FnMut(usize, &E, E::Action),
) -> Result<Vec<EpisodeStats>, InputError>
where
    E: SymmetricEnv<G, N>,
    G: Group,
    N: Network,
{
    let dev = Cpu::default();
    let mut rng = StdRng::seed_from_u64(sampling_seed);
    let acting = nets.acting_ensemble::<G>();
    let decide = |obs: &[E::Obs], masks: &[Mask<E>]| {
        let (policies, _) = nets.behaviour::<G, E::Obs, Family<E>>(&dev, &acting, obs, masks)?;
        Ok(policies
            .iter()
            .map(|policy| {
                let action = match choice {
                    ActionChoice::Greedy => Family::<E>::greedy(policy),
                    ActionChoice::Sample => Family::<E>::sample(policy, &mut rng).0,
                };
                Family::<E>::applied(&action)
            })
            .collect())
    };
    run_episodes(envs, reset, decide, on_step)
}

/// [`evaluate`] with any policy: `policy(obs, mask)` is the action each environment takes
/// (applied as returned), so a hand-written heuristic, a random policy and a trained agent
/// are evaluated by the same code.
///
/// ```
/// use rand::rngs::StdRng;
/// use rand::SeedableRng;
/// use symrl::env::Env;
/// use symrl_envs::cartpole::{CartPole, CartPoleObs, Push};
/// use symrl::ppo::evaluate_policy;
///
/// // Push towards the side the pole leans to.
/// let lean = |obs: &CartPoleObs, _mask: &_| if obs.values[2] > 0.0 { Push::Right } else { Push::Left };
/// let reset = |i: usize, env: &mut CartPole| env.reset(&mut StdRng::seed_from_u64(i as u64));
/// let stats = evaluate_policy(&mut vec![CartPole::new(); 3], reset, lean, |_, _, _| {});
/// assert!(stats.iter().all(|s| s.steps > 9));
/// ```
pub fn evaluate_policy<E: Env>(
    envs: &mut [E],
    reset: impl FnMut(usize, &mut E),
    mut policy: impl FnMut(&E::Obs, &Mask<E>) -> E::Action,
    on_step: impl FnMut(usize, &E, E::Action),
) -> Vec<EpisodeStats> {
    let decide = |obs: &[E::Obs], masks: &[Mask<E>]| -> Result<_, std::convert::Infallible> {
        Ok(obs.iter().zip(masks).map(|(o, m)| policy(o, m)).collect())
    };
    match run_episodes(envs, reset, decide, on_step) {
        Ok(stats) => stats,
        Err(never) => match never {},
    }
}

/// The mask type of an environment's actions.
type Mask<E> = <<E as Env>::Action as ActionSpace>::Mask;

/// One episode in each environment, the actions of the running ones decided together by
/// `decide(observations, masks)`.
fn run_episodes<E: Env, Err>(
    envs: &mut [E],
    mut reset: impl FnMut(usize, &mut E),
    mut decide: impl FnMut(&[E::Obs], &[Mask<E>]) -> Result<Vec<E::Action>, Err>,
    mut on_step: impl FnMut(usize, &E, E::Action),
) -> Result<Vec<EpisodeStats>, Err> {
    for (i, env) in envs.iter_mut().enumerate() {
        reset(i, env);
    }
    let mut results: Vec<Option<EpisodeStats>> = vec![None; envs.len()];
    loop {
        let running: Vec<usize> = (0..envs.len()).filter(|&i| results[i].is_none()).collect();
        if running.is_empty() {
            break;
        }
        let obs: Vec<E::Obs> = running.iter().map(|&i| envs[i].observe()).collect();
        let masks: Vec<_> = running.iter().map(|&i| envs[i].action_mask()).collect();
        let actions = decide(&obs, &masks)?;
        for (&i, action) in running.iter().zip(actions) {
            let t = envs[i].step(action.clone());
            on_step(i, &envs[i], action);
            if t.done() {
                results[i] = Some(envs[i].stats());
            }
        }
    }
    Ok(results
        .into_iter()
        .map(|r| r.expect("every episode finished"))
        .collect())
}
