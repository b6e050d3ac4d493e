"""symrl: reinforcement learning that exploits symmetry, for Gymnasium environments.

- :class:`Symmetry`: a group (``Mirror``, ``C4``, ``D4``, ``Sym(n)``, ..., or any finite
  group generated from tables: ``Symmetry.generated``) with tables on an environment's
  observations, actions and state, checked when given; :func:`table_from_names` builds a
  mirror's table from the entries' names;
- :class:`Agent`: symrl's five PPO agents (``baseline``, ``augment``, ``ensemble``,
  ``regularized``, ``ens-reg``) on any Gymnasium environment with ``Box`` observations and
  ``Discrete`` or ``Box`` actions;
- :func:`check_symmetry`: whether an environment's dynamics commute with a symmetry;
- :func:`discover_symmetries`: the signed-permutation symmetries of an environment, found
  in its dynamics, and the near misses;
- :mod:`symrl.mujoco`: names for a MuJoCo environment's state, observation and action
  entries (``state_names``, ``observation_names``, ``action_names``) and the signs a
  reflection gives them, to build tables with :func:`table_from_names`;
- symrl's own environments, registered with Gymnasium as ``symrl/CartPole-v1``,
  ``symrl/Pendulum-v1`` and ``symrl/UavCpp-v0``, and stepped in batches from Rust by
  :class:`CartPoleVec`, :class:`PendulumVec`, :class:`UavCppVec`.
"""

from symrl import envs, mujoco
from symrl._symrl import Agent, CartPoleVec, PendulumVec, Symmetry, UavCppVec, table_from_names
from symrl.access import StateAccess, state_access
from symrl.check import SymmetryViolation, check_symmetry
from symrl.discover import Discovery, discover_symmetries

envs.register()

__all__ = [
    "Agent",
    "CartPoleVec",
    "Discovery",
    "PendulumVec",
    "StateAccess",
    "Symmetry",
    "SymmetryViolation",
    "UavCppVec",
    "check_symmetry",
    "discover_symmetries",
    "envs",
    "mujoco",
    "state_access",
    "table_from_names",
]
