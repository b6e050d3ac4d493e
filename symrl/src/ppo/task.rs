//! [`Task`]: the types of one training run, named once.

use super::policy::ActorCritic;
use super::symmetric_env::SymmetricEnv;
use super::trainer::Trainer;
use crate::group::Group;
use crate::model::Network;

/// The types of one training run in one bound: the environment, its symmetry group and the
/// actor and critic that learn it. Code generic over runs (an evaluation, a study, a test
/// helper) takes `T: Task` and reaches every type through it ([`TrainerOf<T>`],
/// [`NetsOf<T>`]) instead of restating the trainer's four bounds; a program implements it
/// for a type of its own, and any fitting four types are one as a tuple `(E, G, N, C)`.
///
/// ```
/// use symrl::nn::Mlp;
/// use symrl::ppo::{NetsOf, PpoConfig, Task, TrainError, TrainerOf};
///
/// fn trainer<T: Task>(envs: Vec<T::Env>, nets: NetsOf<T>) -> Result<TrainerOf<T>, TrainError> {
///     let config = PpoConfig { num_envs: envs.len(), ..PpoConfig::default() };
///     TrainerOf::<T>::new(config, nets, envs, 0)
/// }
/// # let _ = trainer::<(symrl_envs::cartpole::CartPole, symrl::group::Mirror, Mlp, Mlp)>;
/// ```
pub trait Task {
    /// The environment.
    type Env: SymmetricEnv<Self::Group, Self::Actor, Self::Critic>;
    /// Its symmetry group.
    type Group: Group;
    /// The actor.
    type Actor: Network;
    /// The critic.
    type Critic: Network<Input = <Self::Actor as Network>::Input>;
}

impl<E, G, N, C> Task for (E, G, N, C)
where
    E: SymmetricEnv<G, N, C>,
    G: Group,
    N: Network,
    C: Network<Input = N::Input>,
{
    type Env = E;
    type Group = G;
    type Actor = N;
    type Critic = C;
}

/// The trainer of a task.
pub type TrainerOf<T> =
    Trainer<<T as Task>::Env, <T as Task>::Group, <T as Task>::Actor, <T as Task>::Critic>;

/// The networks of a task.
pub type NetsOf<T> = ActorCritic<<T as Task>::Actor, <T as Task>::Critic>;
