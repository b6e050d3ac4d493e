//! [`SymmetricEnv`]: in one bound, what PPO needs of an environment, its symmetry group and
//! the networks that learn it.

use super::family::PolicyFamily;
use crate::action::GroupAction;
use crate::env::Env;
use crate::group::Group;
use crate::model::{Network, Observation};
use crate::space::ActionSpace;

/// An environment whose symmetry group `G` acts on its observations and actions, whose
/// observations make the input of the actor `N` and the critic `C` (by default the same
/// type), and whose action space has a policy family under `G`: what [`Trainer`](
/// super::Trainer) needs. Implemented for every such environment.
///
/// A generic function over environments states this one bound (and what it names:
/// `G: Group`, `N: Network`, `C: Network<Input = N::Input>`), where it would otherwise
/// restate each of these:
///
/// ```
/// use symrl::env::Env;
/// use symrl::group::Group;
/// use symrl::model::Network;
/// use symrl::ppo::{ActorCritic, PpoConfig, SymmetricEnv, TrainError, Trainer};
///
/// fn trainer<E, G, N, C>(envs: Vec<E>, nets: ActorCritic<N, C>) -> Result<Trainer<E, G, N, C>, TrainError>
/// where
///     E: SymmetricEnv<G, N, C>,
///     G: Group,
///     N: Network,
///     C: Network<Input = N::Input>,
/// {
///     let config = PpoConfig { num_envs: envs.len(), ..PpoConfig::default() };
///     Trainer::new(config, nets, envs, 0)
/// }
/// ```
///
/// When a type misses one of these, the compiler names the missing piece (an observation
/// without `#[derive(GroupAction)]` or `#[derive(Observation)]`, a network that is not a
/// [`Network`], an action type without `#[derive(DiscreteAction)]` or `BoxAction`), with a
/// note that it is required for the environment to implement `SymmetricEnv`.
#[diagnostic::on_unimplemented(
    message = "`{Self}` is not an environment that PPO can learn with the group `{G}` and the networks `{N}`, `{C}`",
    label = "needs `Env`, with the group acting on its observations and actions",
    note = "derive `GroupAction` on the observation and action types, `Observation` on the observation type (its input that of the networks), and `DiscreteAction` on discrete actions (or implement `BoxAction` for continuous ones)"
)]
pub trait SymmetricEnv<G: Group, N: Network, C: Network<Input = N::Input> = N>:
    Env<
    Obs: GroupAction<G> + Observation<Input = N::Input>,
    Action: GroupAction<G> + ActionSpace<Kind: PolicyFamily<G, Action = <Self as Env>::Action>>,
>
{
}

impl<E, G, N, C> SymmetricEnv<G, N, C> for E
where
    G: Group,
    N: Network,
    C: Network<Input = N::Input>,
    E: Env<
        Obs: GroupAction<G> + Observation<Input = N::Input>,
        Action: GroupAction<G> + ActionSpace<Kind: PolicyFamily<G, Action = E::Action>>,
    >,
{
}
