"""symrl's environments as Gymnasium environments.

``import symrl`` registers ``symrl/CartPole-v1``, ``symrl/Pendulum-v1`` (both exact to
Gymnasium's) and ``symrl/UavCpp-v0`` (UAV coverage path planning: a ``Dict`` observation of
``map`` and ``features``, the action mask through ``action_masks()`` as SB3-contrib's
``MaskablePPO`` reads it, and in ``info["action_mask"]``). Each steps one environment of
the Rust batch classes (:class:`symrl.CartPoleVec`, ...), which step many per call; each
exposes its symmetry: ``elements``, ``transform_observation(obs, g)``,
``transform_action(a, g)``.
"""

from __future__ import annotations

from typing import Any, Optional

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from symrl._symrl import CartPoleVec, PendulumVec, UavCppVec

_FLOAT_MAX = np.finfo(np.float32).max


class _SymrlEnv(gym.Env):
    """One environment of a Rust batch, as a Gymnasium environment."""

    metadata: dict = {"render_modes": []}

    def __init__(self, batch: Any) -> None:
        self._batch = batch

    @property
    def elements(self) -> list:
        """The names of the symmetry group's elements, identity first."""
        return self._batch.elements

    def transform_observation(self, obs: Any, g: int) -> Any:
        """``L_g obs``: the observation moved by element ``g`` (an index into ``elements``)."""
        return self._batch.transform_observation(obs, g)

    def transform_action(self, action: Any, g: int) -> Any:
        """``K_g a``: the action moved by element ``g``."""
        moved = self._batch.transform_action(float(np.asarray(action).reshape(-1)[0]), g)
        return self._action_of(moved)

    def _action_of(self, value: float) -> Any:
        return int(value)

    def _first(self, obs: Any) -> Any:
        if isinstance(obs, dict):
            return {k: v[0] for k, v in obs.items()}
        return obs[0]

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        # The Rust environment draws its episode from a seed of this environment's generator.
        obs = self._batch.reset(int(self.np_random.integers(0, 2**63)))
        return self._first(obs), self._info()

    def step(self, action: Any):
        value = np.asarray(action, dtype=np.float32).reshape(1)
        obs, rewards, terminated, truncated = self._batch.step(value)
        return self._first(obs), float(rewards[0]), bool(terminated[0]), bool(truncated[0]), self._info()

    def _info(self) -> dict:
        return {}


class CartPoleEnv(_SymrlEnv):
    """symrl's CartPole-v1: Gymnasium's dynamics, step for step; mirror-symmetric."""

    def __init__(self) -> None:
        super().__init__(CartPoleVec(1, autoreset=False))
        high = np.array([4.8, _FLOAT_MAX, 12 * 2 * np.pi / 360 * 2, _FLOAT_MAX], dtype=np.float32)
        self.observation_space = spaces.Box(-high, high, dtype=np.float32)
        self.action_space = spaces.Discrete(2)


class PendulumEnv(_SymrlEnv):
    """symrl's Pendulum-v1: Gymnasium's dynamics, step for step; mirror-symmetric."""

    def __init__(self) -> None:
        super().__init__(PendulumVec(1, autoreset=False))
        high = np.array([1.0, 1.0, 8.0], dtype=np.float32)
        self.observation_space = spaces.Box(-high, high, dtype=np.float32)
        self.action_space = spaces.Box(-2.0, 2.0, (1,), dtype=np.float32)

    def _action_of(self, value: float) -> Any:
        return np.array([value], dtype=np.float32)


class UavCppEnv(_SymrlEnv):
    """symrl's UAV coverage path planning environment (uavSim's rules); ``D4``-symmetric.

    ``side``, ``maps`` and ``map_seed`` draw random maps; ``map_files`` loads PNG or text
    maps instead.
    """

    def __init__(self, side: int = 16, maps: int = 4, map_seed: int = 0, map_files: Optional[list] = None) -> None:
        super().__init__(UavCppVec(1, autoreset=False, side=side, maps=maps, map_seed=map_seed, map_files=map_files))
        side = self._batch.side
        self.observation_space = spaces.Dict(
            {
                "map": spaces.Box(0.0, 1.0, (side, side, 6), dtype=np.float32),
                "features": spaces.Box(0.0, np.inf, (2,), dtype=np.float32),
            }
        )
        self.action_space = spaces.Discrete(7)

    def action_masks(self) -> np.ndarray:
        """The allowed actions now (7 booleans), as ``MaskablePPO`` reads them."""
        return self._batch.action_masks()[0]

    def _info(self) -> dict:
        return {"action_mask": self.action_masks()}


def register() -> None:
    """Registers the environments with Gymnasium (idempotent)."""
    for env_id, entry in (
        ("symrl/CartPole-v1", "CartPoleEnv"),
        ("symrl/Pendulum-v1", "PendulumEnv"),
        ("symrl/UavCpp-v0", "UavCppEnv"),
    ):
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=f"symrl.envs:{entry}")
