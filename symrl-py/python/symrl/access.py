"""Reading and setting a Gymnasium environment's state as one flat vector: what
:func:`symrl.check_symmetry` and :func:`symrl.discover_symmetries` share."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, List, Optional, Sequence, Tuple

import numpy as np


@dataclass(frozen=True)
class StateAccess:
    """How to read and set an environment's state as one flat ``float64`` vector.

    ``get(unwrapped)`` reads the state, ``set(unwrapped, state)`` sets it (so that the next
    ``step`` continues from it, whatever was stepped before), ``observe(unwrapped)`` gives
    the observation of the current state. For :func:`symrl.discover_symmetries`:
    ``anchors(unwrapped)`` lists states that the symmetries to look for map to themselves
    (by default the zero state), ``names`` names the state entries and ``parts`` groups them
    as ``(title, start, stop)`` for the report.
    """

    get: Callable[[Any], np.ndarray]
    set: Callable[[Any, np.ndarray], None]
    observe: Callable[[Any], np.ndarray]
    anchors: Optional[Callable[[Any], List[np.ndarray]]] = None
    names: Optional[Sequence[str]] = None
    parts: Optional[Sequence[Tuple[str, int, int]]] = None


# MuJoCo's joint types (mjtJoint) that are not one entry of qpos: free and ball.
_FREE, _BALL = 0, 1


def _mujoco_anchors(unwrapped: Any) -> List[np.ndarray]:
    """The default pose ``qpos0`` at rest and, where it differs, the same pose with every
    hinge and slide joint at zero (a pose such as Reacher's, whose target sits off the
    mirror's axis in ``qpos0``, is not fixed by the mirror)."""
    model = unwrapped.model
    pose = np.array(model.qpos0, dtype=np.float64)
    zeroed = pose.copy()
    for j in range(model.njnt):
        if int(model.jnt_type[j]) not in (_FREE, _BALL):
            zeroed[int(model.jnt_qposadr[j])] = 0.0
    rest = np.zeros(model.nv)
    anchors = [np.concatenate([pose, rest])]
    if not np.array_equal(zeroed, pose):
        anchors.append(np.concatenate([zeroed, rest]))
    return anchors


def _mujoco_access(unwrapped: Any) -> StateAccess:
    import mujoco

    from symrl import mujoco as names

    model = unwrapped.model
    nq = model.nq

    def get(env: Any) -> np.ndarray:
        return np.concatenate([env.data.qpos, env.data.qvel]).astype(np.float64)

    def set_(env: Any, state: np.ndarray) -> None:
        # The controls and the solver's warm start are not part of qpos/qvel, but the
        # observation after set_state (a constraint force, say) and the next step depend on
        # them: zero them (what every symmetry keeps), so that a state set means the same
        # whatever ran before.
        env.data.ctrl[:] = 0.0
        env.data.qacc_warmstart[:] = 0.0
        env.set_state(state[:nq], state[nq:])
        # set_state runs mj_forward, which leaves the previous step's body forces
        # (cfrc_ext, cfrc_int, cacc); Gymnasium's step computes them for its observation
        # (Ant's and Humanoid's contact forces), so do the same for the state set here.
        mujoco.mj_rnePostConstraint(env.model, env.data)

    qpos, qvel = names.qpos_names(unwrapped), names.dof_names(unwrapped)
    return StateAccess(
        get,
        set_,
        lambda env: np.asarray(env._get_obs(), dtype=np.float64).ravel(),
        anchors=_mujoco_anchors,
        names=qpos + qvel,
        parts=[("qpos", 0, nq), ("qvel", nq, nq + model.nv)],
    )


# The state entries of Gymnasium's classic-control environments, by class name.
_CLASSIC_NAMES = {
    "CartPoleEnv": ["x", "x_dot", "theta", "theta_dot"],
    "PendulumEnv": ["theta", "theta_dot"],
    "AcrobotEnv": ["theta1", "theta2", "dtheta1", "dtheta2"],
    "MountainCarEnv": ["position", "velocity"],
    "Continuous_MountainCarEnv": ["position", "velocity"],
}


def _classic_access(unwrapped: Any) -> StateAccess:
    def get(env: Any) -> np.ndarray:
        return np.array(env.state, dtype=np.float64).ravel()

    def set_(env: Any, state: np.ndarray) -> None:
        env.state = np.array(state, dtype=np.float64)
        # CartPole counts the steps after termination (and gives them no reward); a state
        # set from outside starts afresh.
        if hasattr(env, "steps_beyond_terminated"):
            env.steps_beyond_terminated = None

    def observe(env: Any) -> np.ndarray:
        # Most classic environments observe through `_get_obs`, Acrobot through `_get_ob`;
        # CartPole and MountainCar observe the state itself.
        get_obs = getattr(env, "_get_obs", None) or getattr(env, "_get_ob", None)
        return np.asarray(get_obs() if get_obs else env.state, dtype=np.float64).ravel()

    return StateAccess(
        get,
        set_,
        observe,
        anchors=lambda env: [np.zeros(np.asarray(env.state).size)],
        names=next((_CLASSIC_NAMES[c.__name__] for c in type(unwrapped).__mro__ if c.__name__ in _CLASSIC_NAMES), None),
    )


def state_access(env: Any) -> StateAccess:
    """The state of a MuJoCo environment (``qpos`` then ``qvel``, set with
    ``set_state(qpos, qvel)``, the controls and the solver's warm start zeroed before and the
    body forces computed after, as ``step`` computes them; its entries named by
    :mod:`symrl.mujoco`, without the ``qpos:``/``qvel:`` prefixes) or of a
    classic-control one (``unwrapped.state``; a fresh environment that has no state yet is
    reset once, with seed 0, to make one)."""
    unwrapped = env.unwrapped
    if hasattr(unwrapped, "set_state") and hasattr(unwrapped, "data"):
        return _mujoco_access(unwrapped)
    if getattr(unwrapped, "state", None) is None:
        env.reset(seed=0)
    if getattr(unwrapped, "state", None) is not None:
        return _classic_access(unwrapped)
    raise TypeError(
        f"{type(unwrapped).__name__} has neither set_state(qpos, qvel) (MuJoCo) nor a "
        "`state` attribute (classic control); give check_symmetry or discover_symmetries a "
        "`state` access (symrl.StateAccess)"
    )
