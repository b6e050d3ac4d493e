//! Schedules of the discount factor and the learning rates.

use serde::{Deserialize, Serialize};

/// The discount factor, driven by performance: `gamma = 1 - (1 - base) * rate^(n / steps)`
/// where `n` counts solved training episodes. The agent first learns to solve the task with
/// a short horizon, then optimises path length as `gamma -> 1`.
///
/// The reference (uavSim `DiscountSuccessSchedule`) uses base 0.95, rate 0.1, steps 5000.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DiscountSchedule {
    /// The discount before any episode is solved.
    pub base: f64,
    /// Factor by which `1 - gamma` shrinks every `solved_steps` solved episodes.
    pub decay_rate: f64,
    /// Solved episodes per factor `decay_rate`.
    pub decay_solved: f64,
}

impl Default for DiscountSchedule {
    fn default() -> Self {
        DiscountSchedule {
            base: 0.95,
            decay_rate: 0.1,
            decay_solved: 5000.0,
        }
    }
}

impl DiscountSchedule {
    /// The discount after `solved` solved episodes.
    pub fn gamma(&self, solved: u64) -> f64 {
        1.0 - (1.0 - self.base) * self.decay_rate.powf(solved as f64 / self.decay_solved)
    }
}

/// An exponentially decaying learning rate: `base * rate^(t / steps)` after `t`
/// environment steps (the reference's Keras `ExponentialDecay`, expressed in environment
/// steps instead of optimiser steps).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LrSchedule {
    /// The initial learning rate.
    pub base: f64,
    /// Factor applied every `decay_steps` environment steps.
    pub decay_rate: f64,
    /// Environment steps per factor `decay_rate`.
    pub decay_steps: f64,
}

impl LrSchedule {
    /// `base`, divided by ten every `decay_steps` environment steps (the reference's decay).
    pub fn tenfold_decay(base: f64, decay_steps: f64) -> Self {
        LrSchedule {
            base,
            decay_rate: 0.1,
            decay_steps,
        }
    }

    /// The learning rate after `env_steps` environment steps.
    pub fn at(&self, env_steps: u64) -> f64 {
        self.base * self.decay_rate.powf(env_steps as f64 / self.decay_steps)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn discount_follows_the_reference_formula() {
        let d = DiscountSchedule::default();
        assert!((d.gamma(0) - 0.95).abs() < 1e-12);
        assert!((d.gamma(5000) - 0.995).abs() < 1e-12);
        assert!((d.gamma(10_000) - 0.9995).abs() < 1e-12);
        assert!(d.gamma(2500) > d.gamma(2499));
    }

    #[test]
    fn learning_rate_decays_by_rate_every_decay_steps() {
        let lr = LrSchedule {
            base: 1e-4,
            decay_rate: 0.1,
            decay_steps: 1000.0,
        };
        assert!((lr.at(0) - 1e-4).abs() < 1e-15);
        assert!((lr.at(1000) - 1e-5).abs() < 1e-15);
        assert!((lr.at(500) - 1e-4 * 0.1f64.sqrt()).abs() < 1e-15);
    }
}
