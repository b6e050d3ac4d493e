"""Checking that a Gymnasium environment's dynamics commute with a symmetry."""

from __future__ import annotations

from typing import Any, Iterable, Optional, Sequence

import numpy as np

from symrl._symrl import Symmetry
from symrl.access import StateAccess, state_access

__all__ = ["StateAccess", "SymmetryViolation", "check_symmetry", "state_access"]


class SymmetryViolation(AssertionError):
    """The environment does not commute with the symmetry; the message says where."""


def _probe_actions(space: Any) -> list:
    name = type(space).__name__
    if name == "Discrete":
        return [int(space.start + a) for a in range(space.n)]
    if name == "Box":
        low, high = np.asarray(space.low, np.float64), np.asarray(space.high, np.float64)
        d = low.size
        off_axis = low + (high - low) * (0.2 + 0.6 * (np.arange(d) + 1) / (d + 1))
        points = [low, high, (low + high) / 2, off_axis, 1.5 * low - 0.5 * high, 1.5 * high - 0.5 * low]
        return [p.astype(space.dtype) for p in points]
    raise TypeError(f"action space {name} is not supported: check_symmetry probes Discrete or Box actions")


def _differs(a: np.ndarray, b: np.ndarray, tolerance: float) -> Optional[int]:
    """The first entry where ``a`` and ``b`` differ by more than ``tolerance`` (absolute
    and relative to their size)."""
    a, b = np.asarray(a, np.float64).ravel(), np.asarray(b, np.float64).ravel()
    if a.shape != b.shape:
        return 0
    bad = np.abs(a - b) > tolerance * (1.0 + np.maximum(np.abs(a), np.abs(b)))
    bad |= np.isnan(a) != np.isnan(b)
    return int(np.argmax(bad)) if bad.any() else None


def check_symmetry(
    env: Any,
    symmetry: Symmetry,
    *,
    state_symmetry: Optional[Symmetry] = None,
    states: Optional[Iterable[Sequence[float]]] = None,
    actions: Optional[Sequence[Any]] = None,
    seeds: Iterable[int] = range(4),
    warmup_steps: int = 5,
    tolerance: float = 1e-6,
    state: Optional[StateAccess] = None,
) -> dict:
    """Checks that ``env`` commutes with ``symmetry``: for every state, every group element
    ``g`` and every probe action ``a``, stepping from the moved state ``L_g s`` with the
    moved action ``K_g a`` gives the moved outcome of stepping from ``s`` with ``a``:

    - the next state is ``L_g s'`` (by ``state_symmetry``'s observation tables; by default
      the symmetry's own state tables when it has them), and the next observation ``L_g o'``;
    - the reward, the termination and the truncation are the same.

    States are set through the environment, as :func:`symrl.state_access` describes:
    ``set_state(qpos, qvel)`` for MuJoCo (the state is ``qpos`` then ``qvel``; the controls
    and the solver's warm start are zeroed first and the body forces ``cfrc_ext`` computed
    after, as ``step`` computes them), ``unwrapped.state`` for classic control
    (observed through ``_get_obs``, Acrobot's ``_get_ob``, or the state itself; a fresh
    environment is reset once to make a state). Without state tables of its own,
    ``symmetry`` moves the state too: right where the state is the observation (CartPole,
    MountainCar); give ``state_symmetry`` (or a symmetry with state tables) for Pendulum,
    Acrobot and MuJoCo. ``state`` gives other access. ``states`` defaults to those reached
    from ``reset(seed=s)`` for each of ``seeds`` and after ``warmup_steps`` further random
    steps. Probe actions default to every
    discrete action, or a box's corners, centre, a point off every axis and points beyond
    the bounds. Values agree when they differ by at most ``tolerance * (1 + |value|)``
    (simulators commute only up to rounding).

    Returns ``{"checks": n, "max_error": e}`` (the number of comparisons and the largest
    difference seen); raises :class:`SymmetryViolation` at the first disagreement, naming
    the element, the action, the state and the entry.
    """
    access = state or state_access(env)
    state_symmetry = state_symmetry or symmetry.state_symmetry or symmetry
    unwrapped = env.unwrapped
    probes = list(actions) if actions is not None else _probe_actions(env.action_space)
    if states is None:
        states = []
        for seed in seeds:
            env.reset(seed=int(seed))
            env.action_space.seed(int(seed))
            states.append(access.get(unwrapped))
            for _ in range(warmup_steps):
                unwrapped.step(env.action_space.sample())
                states.append(access.get(unwrapped))
    else:
        env.reset(seed=0)
    states = [np.asarray(s, dtype=np.float64) for s in states]

    def step_from(s: np.ndarray, a: Any) -> tuple:
        access.set(unwrapped, s)
        obs, reward, terminated, truncated, _ = unwrapped.step(a)
        return access.get(unwrapped), np.asarray(obs, np.float64), float(reward), bool(terminated), bool(truncated)

    checks, max_error = 0, 0.0
    for k, s in enumerate(states):
        access.set(unwrapped, s)
        obs = access.observe(unwrapped)
        for g in range(symmetry.order):
            element = symmetry.elements[g]
            moved = np.asarray(state_symmetry.transform_observation(s, g), np.float64)
            access.set(unwrapped, moved)
            moved_obs = access.observe(unwrapped)
            expected = symmetry.transform_observation(obs, g)
            where = f"under {element}, from state {k} ({np.array2string(s, precision=4)})"
            i = _differs(moved_obs, expected, tolerance)
            if i is not None:
                raise SymmetryViolation(
                    f"{where}: the observation of L_g s has entry {i} = {moved_obs[i]:.6g}, "
                    f"L_g of the observation of s has {expected[i]:.6g}"
                )
            for a in probes:
                next_s, next_obs, reward, terminated, truncated = step_from(s, a)
                moved_a = symmetry.transform_action(a, g)
                m_s, m_obs, m_reward, m_terminated, m_truncated = step_from(moved, moved_a)
                what = f"{where}, action {a!r} (moved: {moved_a!r})"
                for name, got, want in (
                    ("state", m_s, state_symmetry.transform_observation(next_s, g)),
                    ("observation", m_obs, symmetry.transform_observation(next_obs, g)),
                ):
                    i = _differs(got, want, tolerance)
                    if i is not None:
                        raise SymmetryViolation(
                            f"{what}: the next {name} from (L_g s, K_g a) has entry {i} = {got.ravel()[i]:.6g}, "
                            f"L_g of the next {name} from (s, a) has {np.ravel(want)[i]:.6g}"
                        )
                    max_error = max(max_error, float(np.max(np.abs(got - np.asarray(want, np.float64)), initial=0.0)))
                if _differs(np.array([m_reward]), np.array([reward]), tolerance) is not None:
                    raise SymmetryViolation(f"{what}: reward {m_reward!r} from (L_g s, K_g a), {reward!r} from (s, a)")
                if (m_terminated, m_truncated) != (terminated, truncated):
                    raise SymmetryViolation(
                        f"{what}: terminated/truncated {(m_terminated, m_truncated)} from (L_g s, K_g a), "
                        f"{(terminated, truncated)} from (s, a)"
                    )
                checks += 1
    return {"checks": checks, "max_error": max_error}
