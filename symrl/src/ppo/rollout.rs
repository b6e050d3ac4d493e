//! Storage of one rollout and generalized advantage estimation.

use crate::space::ActionSpace;

/// How the episode of an environment stands after a step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum StepEnd {
    /// The episode goes on; bootstrap from the next step's value.
    Continues,
    /// The episode reached a terminal state; its value is zero.
    Terminated,
    /// The episode was cut off; bootstrap from the given value of its last state.
    Truncated {
        /// The critic's value of the state the episode was cut off in.
        bootstrap: f32,
    },
}

/// Generalized advantage estimates and returns for one environment's steps in order.
///
/// `values[t]` is the critic's value of the state of step `t`, `ends[t]` how the episode
/// stands after it, and `last_value` the value of the state after the last step (used
/// when the last step continues). Returns `(advantages, returns)` with
/// `returns = advantages + values`.
pub fn gae(
    rewards: &[f32],
    values: &[f32],
    ends: &[StepEnd],
    last_value: f32,
    gamma: f32,
    lambda: f32,
) -> (Vec<f32>, Vec<f32>) {
    let n = rewards.len();
    assert!(
        values.len() == n && ends.len() == n,
        "rollout series of different lengths"
    );
    let mut advantages = vec![0.0; n];
    let mut next_advantage = 0.0;
    for t in (0..n).rev() {
        let next_value = match ends[t] {
            StepEnd::Continues => values.get(t + 1).copied().unwrap_or(last_value),
            StepEnd::Terminated => 0.0,
            StepEnd::Truncated { bootstrap } => bootstrap,
        };
        if !matches!(ends[t], StepEnd::Continues) {
            next_advantage = 0.0;
        }
        let delta = rewards[t] + gamma * next_value - values[t];
        next_advantage = delta + gamma * lambda * next_advantage;
        advantages[t] = next_advantage;
    }
    let returns = advantages.iter().zip(values).map(|(a, v)| a + v).collect();
    (advantages, returns)
}

/// One rollout of `steps x envs` transitions, stored step-major (sample `t * envs + e`),
/// of an environment with actions `A` (discrete or continuous).
#[derive(Clone, Debug)]
pub struct Rollout<O, A: ActionSpace> {
    envs: usize,
    /// Observations before each step.
    pub observations: Vec<O>,
    /// Action masks before each step.
    pub masks: Vec<A::Mask>,
    /// The actions drawn (continuous ones before the environment clipped them).
    pub actions: Vec<A>,
    /// Log-probability (log-density) of the action under the behaviour policy.
    pub log_probs: Vec<f32>,
    /// The critic's value of the state before each step.
    pub values: Vec<f32>,
    /// The rewards (as the critic learns them: normalised when the trainer normalises).
    pub rewards: Vec<f32>,
    /// How each step left its episode.
    pub ends: Vec<StepEnd>,
}

impl<O, A: ActionSpace> Rollout<O, A> {
    /// An empty rollout over `envs` environments.
    pub fn new(envs: usize) -> Self {
        Rollout {
            envs,
            observations: Vec::new(),
            masks: Vec::new(),
            actions: Vec::new(),
            log_probs: Vec::new(),
            values: Vec::new(),
            rewards: Vec::new(),
            ends: Vec::new(),
        }
    }

    /// Number of environments.
    pub fn envs(&self) -> usize {
        self.envs
    }

    /// Number of stored samples.
    pub fn len(&self) -> usize {
        self.actions.len()
    }

    /// Whether nothing is stored.
    pub fn is_empty(&self) -> bool {
        self.actions.is_empty()
    }

    /// Forgets every sample, keeping the allocations.
    pub fn clear(&mut self) {
        self.observations.clear();
        self.masks.clear();
        self.actions.clear();
        self.log_probs.clear();
        self.values.clear();
        self.rewards.clear();
        self.ends.clear();
    }

    /// The mask of sample `i`.
    pub fn mask(&self, i: usize) -> &A::Mask {
        &self.masks[i]
    }

    /// Appends the sample of one environment's step (environments in order within a step).
    #[allow(clippy::too_many_arguments)]
    pub fn push(
        &mut self,
        observation: O,
        mask: A::Mask,
        action: A,
        log_prob: f32,
        value: f32,
        reward: f32,
        end: StepEnd,
    ) {
        self.observations.push(observation);
        self.masks.push(mask);
        self.actions.push(action);
        self.log_probs.push(log_prob);
        self.values.push(value);
        self.rewards.push(reward);
        self.ends.push(end);
    }

    /// Advantages and returns of every sample (indexed like the samples), bootstrapping
    /// each environment's last step from `last_values[e]`.
    ///
    /// # Panics
    /// When the rollout does not hold whole steps of every environment.
    pub fn advantages(&self, last_values: &[f32], gamma: f32, lambda: f32) -> (Vec<f32>, Vec<f32>) {
        assert_eq!(
            last_values.len(),
            self.envs,
            "one last value per environment"
        );
        assert_eq!(self.len() % self.envs, 0, "rollout holds partial steps");
        let mut advantages = vec![0.0; self.len()];
        let mut returns = vec![0.0; self.len()];
        for (e, &last_value) in last_values.iter().enumerate() {
            let idx: Vec<usize> = (e..self.len()).step_by(self.envs).collect();
            let pick = |v: &[f32]| idx.iter().map(|&i| v[i]).collect::<Vec<_>>();
            let ends: Vec<StepEnd> = idx.iter().map(|&i| self.ends[i]).collect();
            let (adv, ret) = gae(
                &pick(&self.rewards),
                &pick(&self.values),
                &ends,
                last_value,
                gamma,
                lambda,
            );
            for (k, &i) in idx.iter().enumerate() {
                advantages[i] = adv[k];
                returns[i] = ret[k];
            }
        }
        (advantages, returns)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ActionMask;

    /// Two actions, as a rollout stores them.
    #[derive(Clone, Copy, Debug, PartialEq, Eq, crate::DiscreteAction)]
    enum Push {
        Left,
        Right,
    }

    #[test]
    fn gae_with_lambda_one_is_the_discounted_return_minus_value() {
        let rewards = [1.0, 0.0, 2.0];
        let values = [0.5, 0.25, 1.0];
        let ends = [StepEnd::Continues; 3];
        let (adv, ret) = gae(&rewards, &values, &ends, 4.0, 0.5, 1.0);
        // Returns: 2 + 0.5 * 4 = 4; 0 + 0.5 * 4 = 2; 1 + 0.5 * 2 = 2.
        assert_eq!(ret, vec![2.0, 2.0, 4.0]);
        assert_eq!(adv, vec![1.5, 1.75, 3.0]);
    }

    #[test]
    fn gae_with_lambda_zero_is_the_td_error() {
        let rewards = [1.0, -1.0];
        let values = [0.5, 2.0];
        let ends = [StepEnd::Continues, StepEnd::Continues];
        let (adv, _) = gae(&rewards, &values, &ends, 3.0, 0.9, 0.0);
        assert!((adv[0] - (1.0 + 0.9 * 2.0 - 0.5)).abs() < 1e-6);
        assert!((adv[1] - (-1.0 + 0.9 * 3.0 - 2.0)).abs() < 1e-6);
    }

    #[test]
    fn episode_ends_stop_the_bootstrap() {
        let rewards = [1.0, 1.0, 1.0, 1.0];
        let values = [0.0; 4];
        let ends = [
            StepEnd::Terminated,
            StepEnd::Continues,
            StepEnd::Truncated { bootstrap: 10.0 },
            StepEnd::Continues,
        ];
        let (adv, _) = gae(&rewards, &values, &ends, 100.0, 0.5, 1.0);
        assert_eq!(
            adv,
            vec![
                1.0,
                1.0 + 0.5 * (1.0 + 0.5 * 10.0),
                1.0 + 0.5 * 10.0,
                1.0 + 0.5 * 100.0
            ]
        );
    }

    #[test]
    fn rollout_advantages_follow_each_environment() {
        let mut r = Rollout::<(), Push>::new(2);
        let mut push = |reward, end| {
            r.push(
                (),
                ActionMask::all_allowed(),
                Push::Left,
                0.0,
                0.0,
                reward,
                end,
            );
        };
        // env 0 terminates at step 0; env 1 continues.
        push(1.0, StepEnd::Terminated);
        push(2.0, StepEnd::Continues);
        push(3.0, StepEnd::Continues);
        push(4.0, StepEnd::Continues);
        let (adv, _) = r.advantages(&[10.0, 20.0], 1.0, 1.0);
        assert_eq!(adv, vec![1.0, 2.0 + 4.0 + 20.0, 3.0 + 10.0, 4.0 + 20.0]);
    }
}
