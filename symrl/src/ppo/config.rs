//! Every hyperparameter of PPO in one place, with the reference's values.

use super::schedule::{DiscountSchedule, LrSchedule};
use crate::regularize::Divergence;
use serde::{Deserialize, Serialize};
use std::fmt;

/// The loss of the critic against its return targets.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub enum CriticLoss {
    /// Huber loss with threshold `delta` (the reference: Keras `Huber()`, delta 1).
    Huber {
        /// Where the loss turns from quadratic to linear.
        delta: f32,
    },
    /// Mean squared error.
    Mse,
}

/// Hyperparameters of PPO and of the equivariance regularizers.
///
/// The defaults are a laptop-scale version of the reference (uavSim `config/baseline.json`,
/// whose values are given next to each field); [`PpoConfig::paper`] returns the
/// reference's values exactly.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PpoConfig {
    /// Environment steps to train for (reference: 100M).
    pub total_steps: u64,
    /// Environments stepped in lockstep (reference: 20).
    pub num_envs: usize,
    /// Environment steps per rollout, over all environments (reference: 40 000).
    pub rollout_steps: usize,
    /// Passes over each rollout (reference: 4).
    pub epochs: usize,
    /// Samples per optimiser step (reference: 128).
    pub batch_size: usize,
    /// GAE lambda (reference: 0.8).
    pub gae_lambda: f32,
    /// PPO clip range epsilon (reference: 0.2).
    pub clip_epsilon: f32,
    /// Entropy bonus weight beta (reference: 0.01).
    pub entropy_coef: f32,
    /// Normalise advantages over the rollout (reference: true).
    pub normalize_advantages: bool,
    /// Divide rewards by the running standard deviation of the discounted return
    /// (Gymnasium's `NormalizeReward`, as CleanRL's `ppo_continuous_action`; discounted
    /// with `discount.base`; reference: false). Its statistics are part of the trainer's
    /// state and checkpoints.
    pub normalize_rewards: bool,
    /// Centre and scale the observations' `#[input(normalize)]` values by their running
    /// mean and standard deviation, clipped to `[-10, 10]` (Gymnasium's
    /// `NormalizeObservation` and CleanRL's clip), with statistics symmetrised over the group
    /// ([`ObservationNormalizer`](super::ObservationNormalizer)); reference: false. Part of
    /// the trainer's state and checkpoints; evaluate through
    /// [`NormalizedEnv`](super::NormalizedEnv).
    pub normalize_observations: bool,
    /// Actor learning rate (reference: 3e-5, decayed by 0.1 every 50M steps).
    pub actor_lr: LrSchedule,
    /// Critic learning rate (reference: 1e-4, decayed by 0.1 every 50M steps).
    pub critic_lr: LrSchedule,
    /// The discount schedule driven by solved episodes (reference: base 0.95, rate 0.1,
    /// 5000 solved episodes).
    pub discount: DiscountSchedule,
    /// Critic loss (reference: Huber, delta 1).
    pub critic_loss: CriticLoss,
    /// Every gradient element is clipped to `[-clip, clip]` (reference: 1).
    pub grad_clip: f32,
    /// Weight of the actor regularizer (reference: 1).
    pub actor_reg_weight: f32,
    /// Weight of the critic regularizer (reference: 1).
    pub critic_reg_weight: f32,
    /// Divergence of the actor regularizer (reference: symmetric KL).
    pub divergence: Divergence,
    /// Average the ensemble over this many random group elements per batch instead of all
    /// of them (`None`: the full group, as the paper). Equivariant in expectation.
    pub ensemble_subset: Option<usize>,
}

impl Default for PpoConfig {
    fn default() -> Self {
        let lr = |base| LrSchedule::tenfold_decay(base, 5e6);
        PpoConfig {
            total_steps: 1_000_000,
            num_envs: 16,
            rollout_steps: 4096,
            epochs: 4,
            batch_size: 128,
            gae_lambda: 0.8,
            clip_epsilon: 0.2,
            entropy_coef: 0.01,
            normalize_advantages: true,
            normalize_rewards: false,
            normalize_observations: false,
            actor_lr: lr(3e-4),
            critic_lr: lr(1e-3),
            discount: DiscountSchedule::default(),
            critic_loss: CriticLoss::Huber { delta: 1.0 },
            grad_clip: 1.0,
            actor_reg_weight: 1.0,
            critic_reg_weight: 1.0,
            divergence: Divergence::SymmetricKl,
            ensemble_subset: None,
        }
    }
}

impl PpoConfig {
    /// The reference's hyperparameters (uavSim `config/baseline.json`).
    pub fn paper() -> Self {
        let lr = |base| LrSchedule::tenfold_decay(base, 5e7);
        PpoConfig {
            total_steps: 100_000_000,
            num_envs: 20,
            rollout_steps: 40_000,
            epochs: 4,
            batch_size: 128,
            actor_lr: lr(3e-5),
            critic_lr: lr(1e-4),
            ..PpoConfig::default()
        }
    }

    /// CleanRL's PPO for classic control (CartPole, Pendulum) scaled to `total_steps`:
    /// 8 environments, rollouts of 1024 steps, 4 epochs of minibatches of 256, GAE with
    /// lambda 0.95, a constant discount of 0.99, the squared-error critic loss, and
    /// learning rates of 1e-3 that decay tenfold over the run.
    pub fn classic_control(total_steps: u64) -> Self {
        let lr = |base| LrSchedule::tenfold_decay(base, total_steps.max(1) as f64);
        PpoConfig {
            total_steps,
            num_envs: 8,
            rollout_steps: 1024,
            epochs: 4,
            batch_size: 256,
            gae_lambda: 0.95,
            actor_lr: lr(1e-3),
            critic_lr: lr(1e-3),
            discount: DiscountSchedule {
                base: 0.99,
                decay_rate: 1.0,
                decay_solved: 1.0,
            },
            critic_loss: CriticLoss::Mse,
            ..PpoConfig::default()
        }
    }

    /// CleanRL's `ppo_continuous_action` for Gaussian policies on classic control
    /// (Pendulum): [`PpoConfig::classic_control`] with 2048-step rollouts, 10 epochs, no
    /// entropy bonus, normalised rewards and a shorter horizon (discount 0.95).
    pub fn classic_control_gaussian(total_steps: u64) -> Self {
        PpoConfig {
            rollout_steps: 2048,
            epochs: 10,
            entropy_coef: 0.0,
            normalize_rewards: true,
            discount: DiscountSchedule {
                base: 0.95,
                decay_rate: 1.0,
                decay_solved: 1.0,
            },
            ..PpoConfig::classic_control(total_steps)
        }
    }

    /// Checks that the values fit together, naming the offending field.
    ///
    /// # Errors
    /// The first field out of its range, with its value and the range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let positive = [
            ("num_envs", self.num_envs),
            ("rollout_steps", self.rollout_steps),
            ("epochs", self.epochs),
            ("batch_size", self.batch_size),
        ];
        if let Some(&(field, _)) = positive.iter().find(|(_, v)| *v == 0) {
            return Err(ConfigError::Zero { field });
        }
        if !self.rollout_steps.is_multiple_of(self.num_envs) {
            return Err(ConfigError::RolloutNotMultiple {
                rollout_steps: self.rollout_steps,
                num_envs: self.num_envs,
            });
        }
        if self.batch_size > self.rollout_steps {
            return Err(ConfigError::BatchTooLarge {
                batch_size: self.batch_size,
                rollout_steps: self.rollout_steps,
            });
        }
        let unit = [("gae_lambda", self.gae_lambda)];
        let positive = [
            ("clip_epsilon", self.clip_epsilon),
            ("grad_clip", self.grad_clip),
        ];
        let non_negative = [
            ("entropy_coef", self.entropy_coef),
            ("actor_reg_weight", self.actor_reg_weight),
            ("critic_reg_weight", self.critic_reg_weight),
        ];
        let huber = match self.critic_loss {
            CriticLoss::Huber { delta } => Some(("critic_loss.huber.delta", delta)),
            CriticLoss::Mse => None,
        };
        let floats = (unit.iter().map(|&(f, v)| (f, v, Range::Unit)))
            .chain(positive.iter().map(|&(f, v)| (f, v, Range::Positive)))
            .chain(huber.map(|(f, v)| (f, v, Range::Positive)))
            .chain(
                non_negative
                    .iter()
                    .map(|&(f, v)| (f, v, Range::NonNegative)),
            )
            .map(|(field, value, range)| (field, widen(value), range));
        // A rate above 1 grows what it should shrink: the learning rate explodes, the
        // discount leaves [0, 1).
        let (a, c, d) = (&self.actor_lr, &self.critic_lr, &self.discount);
        let schedules = [
            ("actor_lr.base", a.base, Range::Positive),
            ("actor_lr.decay_rate", a.decay_rate, Range::Rate),
            ("actor_lr.decay_steps", a.decay_steps, Range::Positive),
            ("critic_lr.base", c.base, Range::Positive),
            ("critic_lr.decay_rate", c.decay_rate, Range::Rate),
            ("critic_lr.decay_steps", c.decay_steps, Range::Positive),
            ("discount.base", d.base, Range::OpenUnit),
            ("discount.decay_rate", d.decay_rate, Range::Rate),
            ("discount.decay_solved", d.decay_solved, Range::Positive),
        ];
        if let Some((field, value, range)) = floats
            .chain(schedules)
            .find(|&(_, value, range)| !range.contains(value))
        {
            return Err(ConfigError::OutOfRange {
                field,
                value,
                range,
            });
        }
        if self.ensemble_subset == Some(0) {
            return Err(ConfigError::Zero {
                field: "ensemble_subset",
            });
        }
        Ok(())
    }

    /// Checks the fields that depend on the group of the ensemble: `ensemble_subset` draws
    /// at most the group's `order` members.
    ///
    /// # Errors
    /// [`ConfigError::SubsetTooLarge`], naming the value and the allowed range.
    pub fn validate_for_group(&self, order: usize) -> Result<(), ConfigError> {
        match self.ensemble_subset {
            Some(subset) if subset > order => Err(ConfigError::SubsetTooLarge { subset, order }),
            _ => Ok(()),
        }
    }

    /// The environment steps a run of this configuration trains: `total_steps` rounded up
    /// to whole rollouts of `rollout_steps` (the trainer stops after the first rollout that
    /// reaches `total_steps`). `None` when `rollout_steps` is 0 or the rounded number does
    /// not fit in a `u64`.
    pub fn trained_steps(&self) -> Option<u64> {
        let rollout = u64::try_from(self.rollout_steps).ok()?;
        self.total_steps.checked_next_multiple_of(rollout)
    }
}

/// The range a number of a [`PpoConfig`] must lie in (every range is finite: infinities
/// and NaN lie outside all of them).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Range {
    /// `[0, 1]`.
    Unit,
    /// `(0, 1)`.
    OpenUnit,
    /// `(0, 1]`: a decay rate (above 1 it would grow what it should shrink).
    Rate,
    /// `(0, inf)`.
    Positive,
    /// `[0, inf)`.
    NonNegative,
}

impl Range {
    /// Whether `x` lies in the range.
    pub fn contains(self, x: f64) -> bool {
        x.is_finite()
            && match self {
                Range::Unit => (0.0..=1.0).contains(&x),
                Range::OpenUnit => x > 0.0 && x < 1.0,
                Range::Rate => x > 0.0 && x <= 1.0,
                Range::Positive => x > 0.0,
                Range::NonNegative => x >= 0.0,
            }
    }
}

impl fmt::Display for Range {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Range::Unit => "[0, 1]",
            Range::OpenUnit => "(0, 1)",
            Range::Rate => "(0, 1]",
            Range::Positive => "(0, inf)",
            Range::NonNegative => "[0, inf)",
        })
    }
}

/// Why a [`PpoConfig`] is refused: the field, its value and what it may be.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// A count is zero.
    #[error("`{field}` must be at least 1")]
    Zero {
        /// The field.
        field: &'static str,
    },
    /// The rollout does not split evenly over the environments.
    #[error("`rollout_steps` ({rollout_steps}) must be a multiple of `num_envs` ({num_envs})")]
    RolloutNotMultiple {
        /// `rollout_steps`.
        rollout_steps: usize,
        /// `num_envs`.
        num_envs: usize,
    },
    /// A minibatch is larger than the rollout it is drawn from.
    #[error("`batch_size` ({batch_size}) exceeds `rollout_steps` ({rollout_steps})")]
    BatchTooLarge {
        /// `batch_size`.
        batch_size: usize,
        /// `rollout_steps`.
        rollout_steps: usize,
    },
    /// A number lies outside its range (NaN and the infinities lie outside every range).
    #[error("`{field}` ({value}) must lie in {range}")]
    OutOfRange {
        /// The field, such as `gae_lambda` or `actor_lr.decay_rate`.
        field: &'static str,
        /// Its value (an `f32` field's as its shortest decimal form reads in `f64`, so
        /// that it prints as written).
        value: f64,
        /// Where it must lie.
        range: Range,
    },
    /// `ensemble_subset` asks for more members than the group has elements.
    #[error("`ensemble_subset` ({subset}) must lie in 1..={order}, the group's elements")]
    SubsetTooLarge {
        /// `ensemble_subset`.
        subset: usize,
        /// The group's order.
        order: usize,
    },
}

/// `x` as the `f64` its shortest decimal form reads as (`0.1f32` is `0.1`, not
/// `0.10000000149011612`).
fn widen(x: f32) -> f64 {
    x.to_string().parse().unwrap_or(f64::from(x))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_and_paper_values_validate() {
        PpoConfig::default().validate().unwrap();
        let paper = PpoConfig::paper();
        paper.validate().unwrap();
        assert_eq!(paper.rollout_steps, 40_000);
        assert_eq!(paper.num_envs, 20);
        assert_eq!(paper.actor_lr.base, 3e-5);
        assert_eq!(paper.critic_lr.base, 1e-4);
    }

    #[test]
    fn bad_values_name_the_field() {
        let bad = PpoConfig {
            rollout_steps: 1000,
            num_envs: 3,
            ..PpoConfig::default()
        };
        assert_eq!(
            bad.validate().unwrap_err(),
            ConfigError::RolloutNotMultiple {
                rollout_steps: 1000,
                num_envs: 3
            }
        );
        let bad = PpoConfig {
            gae_lambda: 1.5,
            ..PpoConfig::default()
        };
        let err = bad.validate().unwrap_err();
        assert_eq!(err.to_string(), "`gae_lambda` (1.5) must lie in [0, 1]");
    }

    #[test]
    fn ranges_of_the_loss_regularizer_and_schedules_are_checked() {
        let mut lr = PpoConfig::default();
        lr.actor_lr.decay_rate = 10.0;
        let mut discount = PpoConfig::default();
        discount.discount.decay_rate = 10.0;
        let cases = [
            (
                PpoConfig {
                    critic_loss: CriticLoss::Huber { delta: -1.0 },
                    ..PpoConfig::default()
                },
                "critic_loss.huber.delta",
            ),
            (
                PpoConfig {
                    actor_reg_weight: -100.0,
                    ..PpoConfig::default()
                },
                "actor_reg_weight",
            ),
            (lr, "actor_lr.decay_rate` (10) must lie in (0, 1]"),
            (discount, "discount.decay_rate"),
        ];
        for (config, field) in cases {
            let err = config.validate().unwrap_err().to_string();
            assert!(err.contains(field), "{err}");
        }
        let subset = PpoConfig {
            ensemble_subset: Some(99),
            ..PpoConfig::default()
        };
        subset.validate().unwrap();
        let err = subset.validate_for_group(4).unwrap_err().to_string();
        assert!(
            err.contains("ensemble_subset") && err.contains("1..=4"),
            "{err}"
        );
        subset.validate_for_group(128).unwrap();
    }

    #[test]
    fn every_number_out_of_its_range_is_refused_naming_the_field_and_value() {
        type Edit = fn(&mut PpoConfig);
        let cases: [(Edit, &str); 9] = [
            (
                |c| c.entropy_coef = -1000.0,
                "`entropy_coef` (-1000) must lie in [0, inf)",
            ),
            (
                |c| c.entropy_coef = f32::NAN,
                "`entropy_coef` (NaN) must lie in [0, inf)",
            ),
            (
                |c| c.clip_epsilon = f32::INFINITY,
                "`clip_epsilon` (inf) must lie in (0, inf)",
            ),
            (
                |c| c.gae_lambda = 0.1 - 1.0,
                "`gae_lambda` (-0.9) must lie in [0, 1]",
            ),
            (
                |c| c.actor_lr.base = f64::INFINITY,
                "`actor_lr.base` (inf) must lie in (0, inf)",
            ),
            (
                |c| c.critic_lr.decay_steps = 0.0,
                "`critic_lr.decay_steps` (0) must lie in (0, inf)",
            ),
            (
                |c| c.discount.base = 1.0,
                "`discount.base` (1) must lie in (0, 1)",
            ),
            (
                |c| c.discount.decay_solved = f64::NAN,
                "`discount.decay_solved` (NaN) must lie in (0, inf)",
            ),
            (
                |c| c.critic_reg_weight = f32::NEG_INFINITY,
                "`critic_reg_weight` (-inf) must lie in [0, inf)",
            ),
        ];
        for (edit, message) in cases {
            let mut config = PpoConfig::default();
            edit(&mut config);
            assert_eq!(config.validate().unwrap_err().to_string(), message);
        }
        let zero_entropy = PpoConfig {
            entropy_coef: 0.0,
            ..PpoConfig::default()
        };
        zero_entropy.validate().unwrap();
    }

    #[test]
    fn unknown_fields_are_rejected_when_reading_a_config() {
        let err = serde_json::from_str::<PpoConfig>(r#"{"epochz": 3}"#).unwrap_err();
        assert!(err.to_string().contains("epochz"), "{err}");
        let partial: PpoConfig = serde_json::from_str(r#"{"epochs": 3}"#).unwrap();
        assert_eq!(partial.epochs, 3);
        assert_eq!(partial.batch_size, PpoConfig::default().batch_size);
    }

    #[test]
    fn the_trained_steps_are_the_budget_in_whole_rollouts() {
        let with = |total_steps, rollout_steps| PpoConfig {
            total_steps,
            rollout_steps,
            ..PpoConfig::default()
        };
        assert_eq!(with(128, 4096).trained_steps(), Some(4096));
        assert_eq!(with(5000, 4096).trained_steps(), Some(8192));
        assert_eq!(with(8192, 4096).trained_steps(), Some(8192));
        assert_eq!(with(1500, 1024).trained_steps(), Some(2048));
        assert_eq!(with(u64::MAX, 4096).trained_steps(), None);
        assert_eq!(with(10, 0).trained_steps(), None);
    }
}
