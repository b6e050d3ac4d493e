//! Running a trained agent on fixed scenarios.

use super::policy::{greedy_action, sample_action, ActorCritic};
use crate::action::{DiscreteAction, GroupAction};
use crate::env::{Env, EpisodeStats};
use crate::group::Group;
use crate::model::{InputError, Network, Observation};
use dfdx::prelude::Cpu;
use rand::rngs::StdRng;
use rand::SeedableRng;

/// How an agent picks its actions.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ActionChoice {
    /// The most probable action (the reference's evaluation, `stochastic: false`).
    Greedy,
    /// A draw from the policy.
    Sample,
}

/// Runs one episode in each environment, after `reset(i, env)` set up its scenario, in
/// lockstep with batched inference; returns each episode's statistics. `on_step(i, env,
/// action)` sees every environment after each of its steps (for recording trajectories).
///
/// # Errors
/// When the observations do not make an input of the networks.
pub fn evaluate<E, G, N>(
    nets: &ActorCritic<N>,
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
        let masks: Vec<bool> = running
            .iter()
            .flat_map(|&i| envs[i].action_mask().flags().to_vec())
            .collect();
        let inference = nets.infer::<G, E::Obs, E::Action>(&dev, &obs, &masks)?;
        for (k, &i) in running.iter().enumerate() {
            let row = inference.row(k);
            let action = match choice {
                ActionChoice::Greedy => greedy_action(row),
                ActionChoice::Sample => sample_action(row, &mut rng),
            };
            let action = E::Action::from_index(action).expect("in range");
            let t = envs[i].step(action);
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
