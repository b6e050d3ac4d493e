//! Running reward normalisation, as Gymnasium's `NormalizeReward` (CleanRL's
//! `ppo_continuous_action` uses it): each reward is divided by the running standard
//! deviation of the discounted return.

use serde::{Deserialize, Serialize};

/// A running mean and variance over batches of values (Chan et al.'s parallel update, as
/// Gymnasium's `RunningMeanStd`, starting from a count of `1e-4`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunningMeanStd {
    /// The mean.
    pub mean: f64,
    /// The variance.
    pub var: f64,
    /// The (fractional) number of values seen.
    pub count: f64,
}

impl Default for RunningMeanStd {
    fn default() -> Self {
        RunningMeanStd {
            mean: 0.0,
            var: 1.0,
            count: 1e-4,
        }
    }
}

impl RunningMeanStd {
    /// Folds one value in.
    pub fn update(&mut self, x: f64) {
        let count = self.count + 1.0;
        let delta = x - self.mean;
        let mean = self.mean + delta / count;
        let m2 = self.var * self.count + delta * delta * self.count / count;
        (self.mean, self.var, self.count) = (mean, m2 / count, count);
    }
}

/// Divides rewards by the running standard deviation of each environment's discounted
/// return. Part of the trainer's state, so that a resumed run scales as the original.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RewardNormalizer {
    /// The discount of the running returns.
    pub gamma: f64,
    /// Statistics of the discounted returns.
    pub returns_rms: RunningMeanStd,
    /// Each environment's running discounted return.
    pub returns: Vec<f64>,
}

impl RewardNormalizer {
    /// A fresh normaliser for `envs` environments.
    pub fn new(envs: usize, gamma: f64) -> Self {
        RewardNormalizer {
            gamma,
            returns_rms: RunningMeanStd::default(),
            returns: vec![0.0; envs],
        }
    }

    /// The scaled reward of environment `env`'s step; `done` ends its running return.
    pub fn scale(&mut self, env: usize, reward: f64, done: bool) -> f64 {
        let ret = self.returns[env] * self.gamma + reward;
        self.returns_rms.update(ret);
        self.returns[env] = if done { 0.0 } else { ret };
        reward / (self.returns_rms.var + 1e-8).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_running_statistics_match_a_direct_computation() {
        let xs = [1.0, -2.0, 4.5, 0.25, 3.0];
        let mut rms = RunningMeanStd {
            mean: 0.0,
            var: 0.0,
            count: 0.0,
        };
        xs.iter().for_each(|&x| rms.update(x));
        let mean = xs.iter().sum::<f64>() / 5.0;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / 5.0;
        assert!((rms.mean - mean).abs() < 1e-12 && (rms.var - var).abs() < 1e-12);
    }

    #[test]
    fn rewards_are_scaled_by_the_return_spread() {
        let mut n = RewardNormalizer::new(1, 0.9);
        let scaled: Vec<f64> = (0..200).map(|_| n.scale(0, -10.0, false)).collect();
        // The discounted return approaches -100; its spread over the run sets the scale.
        let std = n.returns_rms.var.sqrt();
        assert!((scaled[199] - (-10.0 / (std * std + 1e-8).sqrt())).abs() < 1e-12);
        assert!(scaled[199].abs() < 10.0);
        n.scale(0, 1.0, true);
        assert_eq!(n.returns[0], 0.0);
    }
}
