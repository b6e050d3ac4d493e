//! Running a trained agent on fixed scenarios.

use super::family::PolicyFamily;
use super::policy::ActorCritic;
use crate::action::{ActionSpace, GroupAction};
use crate::env::{Env, EpisodeStats};
use crate::group::Group;
use crate::model::{InputError, Network, Observation};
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
/// # Errors
/// When the observations do not make an input of the networks.
pub fn evaluate<E, G, N>(
    nets: &ActorCritic<N, impl Network<Input = N::Input>>,
    envs: &mut [E],
    mut reset: impl FnMut(usize, &mut E),
    choice: ActionChoice,
    sampling_seed: u64,
    mut on_step: impl FnMut(usize, &E, E::Action),
) -> Result<Vec<EpisodeStats>, InputError>
where
    E: Env,
    G: Group,
    E::Obs: GroupAction<G> + Observation<Input = N::Input>,
    E::Action: GroupAction<G>,
    <E::Action as ActionSpace>::Kind: PolicyFamily<G, Action = E::Action>,
    N: Network,
{
    let dev = Cpu::default();
    let mut rng = StdRng::seed_from_u64(sampling_seed);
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
        let (policies, _) = nets.behaviour::<G, E::Obs, Family<E>>(&dev, &obs, &masks)?;
        for (k, &i) in running.iter().enumerate() {
            let action = match choice {
                ActionChoice::Greedy => Family::<E>::greedy(&policies[k]),
                ActionChoice::Sample => Family::<E>::sample(&policies[k], &mut rng).0,
            };
            let action = Family::<E>::applied(&action);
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
