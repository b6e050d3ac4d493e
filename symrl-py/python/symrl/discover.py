"""Finding a Gymnasium environment's symmetries in its dynamics: :func:`discover_symmetries`."""

from __future__ import annotations

from typing import Any, Callable, List, Optional, Sequence, Tuple, Union

import numpy as np

from symrl._symrl import _Discovery, discover_raw
from symrl.access import StateAccess, state_access

__all__ = ["Discovery", "discover_symmetries"]


def _actions(space: Any) -> Tuple[Union[int, Tuple[List[float], List[float]]], Callable[[Any], Any]]:
    """The actions as the search sees them (a count, or a box's flat bounds) and the map
    from the search's action to the environment's."""
    name = type(space).__name__
    if name == "Discrete":
        start = int(space.start)
        return int(space.n), lambda a: start + int(a)
    if name == "Box":
        low = np.asarray(space.low, np.float64).ravel()
        high = np.asarray(space.high, np.float64).ravel()
        shape, dtype = space.shape, space.dtype
        return (low.tolist(), high.tolist()), lambda a: np.asarray(a, dtype=dtype).reshape(shape)
    raise TypeError(
        f"action space {space!r} is not supported: discover_symmetries needs Discrete or Box actions"
    )


def _check_observations(space: Any) -> None:
    if space is not None and type(space).__name__ != "Box":
        raise TypeError(
            f"observation space {space!r} is not supported: discover_symmetries needs a Box "
            "(its entries are permuted)"
        )


class _Probe:
    """The callbacks the search in Rust steps the environment through."""

    def __init__(self, env: Any, access: StateAccess, to_env: Callable[[Any], Any]):
        self.env, self.unwrapped, self.access, self.to_env = env, env.unwrapped, access, to_env

    def set_state(self, state: Sequence[float]) -> None:
        self.access.set(self.unwrapped, np.asarray(state, dtype=np.float64))

    def observe(self) -> np.ndarray:
        return self.access.observe(self.unwrapped)

    def step(self, action: Any) -> tuple:
        obs, reward, terminated, truncated, _ = self.unwrapped.step(self.to_env(action))
        next_state = self.access.get(self.unwrapped)
        return next_state, np.asarray(obs, np.float64).ravel(), float(reward), bool(terminated), bool(truncated)

    def reset(self, seed: int) -> np.ndarray:
        self.env.reset(seed=int(seed))
        return self.access.get(self.unwrapped)


class Discovery:
    """What :func:`discover_symmetries` found.

    - ``generators``: the symmetries found, each a dict of ``state`` and ``observation``
      tables (``(indices, signs)``, gather form), ``action`` (a permutation of discrete
      actions, or ``(indices, signs)``) and ``max_error``; together they generate the
      group found (none: only the identity commutes);
    - ``approximate``: the near misses, never part of the group: dicts with the same tables,
      ``max_error`` and ``where`` (``part``: ``"state"``, ``"observation"``, ``"reward"``;
      ``entry`` and its ``name``; the probe ``state`` and ``action``; the ``moved`` value
      from the moved state and action and the ``expected`` one), and ``flag_mismatches``
      (steps that terminated or truncated on one side only, the first in
      ``first_flag_mismatch``);
    - ``complete``: whether the search finished (``False`` after ``time_limit_s``);
    - ``summary``: probe states and actions, candidates confirmed, steps, seconds, and the
      observation entries that were the same in every probe.
    """

    def __init__(self, raw: _Discovery, access: StateAccess, env: Any):
        self._raw = raw
        self._state_names = list(access.names) if access.names else []
        self._state_parts = [tuple(p) for p in access.parts] if access.parts else []
        unwrapped = env.unwrapped
        model = getattr(unwrapped, "model", None)
        self._action_names: List[str] = []
        if model is not None and hasattr(model, "nu") and type(env.action_space).__name__ == "Box":
            self._action_names = [model.actuator(i).name or f"actuator {i}" for i in range(model.nu)]
        self.generators: List[dict] = raw.generators()
        self.approximate: List[dict] = [self._named(m) for m in raw.near_misses()]
        self.summary: dict = raw.summary()
        self.complete: bool = self.summary["complete"]

    def _name(self, part: str, entry: int) -> str:
        if part == "state" and entry < len(self._state_names):
            return self._state_names[entry]
        return f"{part} {entry}" if part in ("state", "observation") else part

    def _named(self, miss: dict) -> dict:
        for key in ("where", "first_flag_mismatch"):
            if miss.get(key) is not None:
                miss[key]["name"] = self._name(miss[key]["part"], miss[key]["entry"])
        return miss

    def report(self) -> str:
        """A readable account: the probes, each generator and near miss described by what
        it does to the named entries (MuJoCo joints for ``qpos``/``qvel``), and what the
        result does not prove."""
        return self._raw.report(
            state_names=self._state_names,
            state_parts=self._state_parts,
            observation_names=[],
            action_names=self._action_names,
            order=None,
        )

    def __repr__(self) -> str:
        return (
            f"Discovery({len(self.generators)} generator(s), {len(self.approximate)} near miss(es), "
            f"complete={self.complete})"
        )


def discover_symmetries(
    env: Any,
    *,
    state: Optional[StateAccess] = None,
    tolerance: float = 1e-6,
    near: float = 0.05,
    seed: int = 0,
    time_limit_s: Optional[float] = None,
    anchors: Optional[Sequence[Sequence[float]]] = None,
) -> Discovery:
    """Finds the signed-permutation symmetries of ``env`` in its dynamics.

    ``env`` is a Gymnasium environment, fresh or not (it is reset with seeds of its own).
    Its state is read and set as :func:`symrl.state_access` describes (``state`` gives
    other access). The search looks for signed permutations ``P`` of the state and ``Q``
    of the actions (a permutation of discrete actions, a signed permutation of a box's
    entries) with which every step commutes: from ``(P s, Q a)`` the next state is ``P s'``,
    with the same reward, termination and truncation, and the observations move by a signed
    permutation of their own. Values agree when they differ by at most
    ``tolerance * (1 + |value|)``; candidates whose largest difference lies above
    ``tolerance`` and below ``near`` are near misses (``approximate``).

    It looks for symmetries that fix an anchor state: by default the zero state (classic
    control) or the model's default pose at rest (MuJoCo, and the same pose with the hinge
    and slide joints at zero); ``anchors`` gives others. The result is evidence on the
    probed states, not a proof (see the README).

    Raises ``TypeError`` for an environment whose state cannot be set or whose spaces are
    not supported, ``ValueError`` for a value that is not finite (naming the state, the
    action and the entry), and the environment's own exceptions unchanged.
    """
    access = state or state_access(env)
    actions, to_env = _actions(env.action_space)
    _check_observations(getattr(env, "observation_space", None))
    unwrapped = env.unwrapped
    n = int(np.asarray(access.get(unwrapped)).size)
    if anchors is None:
        anchors = access.anchors(unwrapped) if access.anchors else [np.zeros(n)]
    anchor_list = [np.asarray(a, dtype=np.float64).ravel().tolist() for a in anchors]
    raw = discover_raw(
        _Probe(env, access, to_env),
        n,
        actions,
        anchors=anchor_list,
        tolerance=float(tolerance),
        near=float(near),
        seed=int(seed),
        time_limit_s=None if time_limit_s is None else float(time_limit_s),
    )
    return Discovery(raw, access, env)
