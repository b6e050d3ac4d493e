"""symrl: reinforcement learning that exploits symmetry, for Gymnasium environments.

- :class:`Symmetry`: a group (``Mirror``, ``C4``, ``D4``, ``Sym(n)``, ...) with tables on an
  environment's observations and actions, checked when given;
- :class:`Agent`: symrl's five PPO agents (``baseline``, ``augment``, ``ensemble``,
  ``regularized``, ``ens-reg``) on any Gymnasium environment with ``Box`` observations and
  ``Discrete`` or ``Box`` actions;
- :func:`check_symmetry`: whether an environment's dynamics commute with a symmetry.
"""

from symrl._symrl import Agent, Symmetry
from symrl.check import SymmetryViolation, check_symmetry

__all__ = ["Agent", "Symmetry", "SymmetryViolation", "check_symmetry"]
