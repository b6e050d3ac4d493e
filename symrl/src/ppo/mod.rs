//! Proximal policy optimisation with equivariant ensembles and regularizers, for discrete
//! and continuous actions.
//!
//! [`AgentKind`] selects one of the paper's five configurations; [`PpoConfig`] holds every
//! hyperparameter with the reference's values documented next to the defaults;
//! [`Trainer`] runs the loop: vectorised rollouts with the behaviour policy (the ensemble
//! when on), GAE, clipped objective with entropy bonus, critic loss, regularizers, Adam
//! with decaying learning rates and element-wise gradient clipping, and the discount
//! schedule driven by solved episodes. What depends on the action space (a masked
//! categorical policy or a diagonal Gaussian, their ensembles and regularizers) is behind
//! [`PolicyFamily`] (see [`family`] and `docs/continuous.md`).

mod agent;
pub mod checkpoint;
mod config;
pub mod divergence;
mod evaluate;
mod exchange;
pub mod family;
mod loss;
mod normalize;
mod policy;
pub mod records;
mod report;
mod rollout;
mod schedule;
mod symmetric_env;
mod task;
mod trainer;

pub use agent::{AgentKind, UnknownAgent};
pub use config::{ConfigError, CriticLoss, PpoConfig, Range};
pub use evaluate::{evaluate, evaluate_policy, ActionChoice};
pub use family::{greedy_action, sample_action, PolicyFamily};
pub use loss::{actor_loss, clipped_objective, critic_loss, ActorStats, Targets};
pub use normalize::{
    NormalizeError, NormalizedEnv, ObservationNormalizer, RewardNormalizer, RunningMeanStd,
};
pub use policy::{ActorCritic, Inference, Policy};
pub use report::{IterationReport, Progress, UpdateStats};
pub use rollout::{gae, Rollout, StepEnd};
pub use schedule::{DiscountSchedule, LrSchedule};
pub use symmetric_env::SymmetricEnv;
pub use task::{NetsOf, Task, TrainerOf};
pub use trainer::{EpisodeRecord, TrainError, Trainer, TrainerState};
