"""Names for the entries of a MuJoCo environment's state, observation and action, so that
a mirror's tables can be built from names (:func:`symrl.table_from_names`) instead of
hand-numbered indices.

Names are ``part:entity`` or ``part:entity:component``:

- the state (what :func:`symrl.check_symmetry` sets: ``qpos`` then ``qvel``):
  ``qpos:<joint>`` and ``qvel:<joint>`` for hinge and slide joints; a free joint's
  ``qpos:<joint>:x``, ``:y``, ``:z``, ``:qw``, ``:qx``, ``:qy``, ``:qz`` (position, then
  orientation quaternion) and ``qvel:<joint>:vx``, ``:vy``, ``:vz`` (linear velocity, world
  frame), ``:wx``, ``:wy``, ``:wz`` (angular velocity, body frame); a ball joint's
  quaternion and angular velocity alike;
- body quantities: ``cinert:<body>:ixx``, ``:iyy``, ``:izz``, ``:ixy``, ``:ixz``, ``:iyz``
  (inertia), ``:mx``, ``:my``, ``:mz`` (mass times the centre-of-mass offset), ``:m``;
  ``cvel:<body>:wx ... :vz`` (angular, then linear velocity); ``cfrc_ext:<body>:tx ... :fz``
  (torque, then force);
- dof quantities: ``qfrc_actuator:<dof>``, named as ``qvel``;
- actions: the actuator's name, or the name of the joint (tendon, site) it drives.

Unnamed joints are ``joint<i>``; an unnamed body takes the name of its first joint (or
``body<i>`` when it has none or that name is a body's). :func:`reflection_negations` gives
the :func:`symrl.table_from_names` patterns that a reflection of the world implies for the
free joints' and bodies' vector entries; the hinge joints' signs depend on their axes and
are the user's to give.

Works with a Gymnasium MuJoCo environment (or its ``unwrapped``), or a ``mujoco.MjModel``.
"""

from __future__ import annotations

import fnmatch
from typing import Any, List, Sequence

# mjtJoint: free, ball, slide, hinge.
_FREE, _BALL = 0, 1
_FREE_QPOS = ("x", "y", "z", "qw", "qx", "qy", "qz")
_FREE_QVEL = ("vx", "vy", "vz", "wx", "wy", "wz")
_BALL_QPOS = ("qw", "qx", "qy", "qz")
_BALL_QVEL = ("wx", "wy", "wz")
# MuJoCo's com-based body quantities, per body.
BODY_COMPONENTS = {
    "cinert": ("ixx", "iyy", "izz", "ixy", "ixz", "iyz", "mx", "my", "mz", "m"),
    "cvel": ("wx", "wy", "wz", "vx", "vy", "vz"),
    "cfrc_ext": ("tx", "ty", "tz", "fx", "fy", "fz"),
    "cfrc_int": ("tx", "ty", "tz", "fx", "fy", "fz"),
    "cacc": ("wx", "wy", "wz", "vx", "vy", "vz"),
}
_DOF_PARTS = ("qvel", "qfrc_actuator", "qacc", "qfrc_applied", "qfrc_constraint")
_AXES = "xyz"


def _model(env: Any) -> Any:
    """The ``MjModel`` of an environment, its ``unwrapped``, or the model itself."""
    unwrapped = getattr(env, "unwrapped", env)
    model = getattr(unwrapped, "model", unwrapped)
    if not hasattr(model, "njnt") or not hasattr(model, "nbody"):
        raise TypeError(f"{type(env).__name__} is neither a MuJoCo environment nor a mujoco.MjModel")
    return model


def _name(model: Any, kind: str, i: int) -> str:
    import mujoco

    return mujoco.mj_id2name(model, getattr(mujoco.mjtObj, kind), i) or ""


def joint_names(env: Any) -> List[str]:
    """The joints' names, in the model's order (``joint<i>`` for an unnamed one)."""
    model = _model(env)
    return [_name(model, "mjOBJ_JOINT", j) or f"joint{j}" for j in range(model.njnt)]


def body_names(env: Any) -> List[str]:
    """The bodies' names, the world (body 0) included; an unnamed body takes its first
    joint's name, or ``body<i>``."""
    model = _model(env)
    joints = joint_names(model)
    given = [_name(model, "mjOBJ_BODY", b) for b in range(model.nbody)]
    names = []
    for b, name in enumerate(given):
        if not name:
            first = int(model.body_jntadr[b])
            name = joints[first] if first >= 0 and joints[first] not in given else f"body{b}"
        names.append(name)
    return names


def _joint_entries(model: Any, position: bool) -> List[str]:
    joints = joint_names(model)
    names = []
    for j, joint in enumerate(joints):
        kind = int(model.jnt_type[j])
        if kind == _FREE:
            names += [f"{joint}:{c}" for c in (_FREE_QPOS if position else _FREE_QVEL)]
        elif kind == _BALL:
            names += [f"{joint}:{c}" for c in (_BALL_QPOS if position else _BALL_QVEL)]
        else:
            names.append(joint)
    return names


def qpos_names(env: Any) -> List[str]:
    """One name per entry of ``qpos`` (without the ``qpos:`` prefix)."""
    return _joint_entries(_model(env), position=True)


def dof_names(env: Any) -> List[str]:
    """One name per degree of freedom, the entries of ``qvel`` (without a prefix)."""
    return _joint_entries(_model(env), position=False)


def state_names(env: Any) -> List[str]:
    """The names of the state :func:`symrl.check_symmetry` sets, ``qpos`` then ``qvel``:
    ``qpos:<entry>`` then ``qvel:<entry>``."""
    return [f"qpos:{n}" for n in qpos_names(env)] + [f"qvel:{n}" for n in dof_names(env)]


def part_names(env: Any, part: str) -> List[str]:
    """The names of every entry of the MuJoCo data field ``part`` (``qpos``, ``qvel``,
    ``qfrc_actuator`` and other dof vectors, ``cinert``, ``cvel``, ``cfrc_ext`` and other
    body quantities), flattened in C order, each prefixed with ``part:``."""
    if part == "qpos":
        entries = qpos_names(env)
    elif part in _DOF_PARTS:
        entries = dof_names(env)
    elif part in BODY_COMPONENTS:
        entries = [f"{b}:{c}" for b in body_names(env) for c in BODY_COMPONENTS[part]]
    else:
        raise ValueError(
            f"no names for the MuJoCo field {part!r}: known are qpos, {', '.join(_DOF_PARTS)}, "
            f"{', '.join(BODY_COMPONENTS)}"
        )
    return [f"{part}:{e}" for e in entries]


def observation_names(env: Any) -> List[str]:
    """One name per entry of a Gymnasium MuJoCo (v5) environment's observation, read from
    its ``observation_structure``: each part in order, as the last entries of the MuJoCo
    field of its name (the leading ``qpos`` entries in ``skipped_qpos`` are left out, as
    are the world body's and the free joint's entries Gymnasium drops).

    Raises ``TypeError`` for an environment without ``observation_structure`` and
    ``ValueError`` when the structure's sizes do not add up to the observation's."""
    unwrapped = getattr(env, "unwrapped", env)
    structure = getattr(unwrapped, "observation_structure", None)
    if structure is None:
        raise TypeError(
            f"{type(unwrapped).__name__} has no observation_structure (Gymnasium's MuJoCo v5 "
            "environments have one): name its observation entries yourself"
        )
    names: List[str] = []
    skipped = int(structure.get("skipped_qpos", 0))
    for part, size in structure.items():
        size = int(size)
        if part == "skipped_qpos" or size == 0:
            continue
        if part == "qpos":
            entries = part_names(unwrapped, "qpos")[skipped:]
        elif part in ("ten_length", "ten_velocity"):
            model = _model(unwrapped)
            entries = [f"{part}:{_name(model, 'mjOBJ_TENDON', t) or f'tendon{t}'}" for t in range(model.ntendon)]
        else:
            entries = part_names(unwrapped, part)
        if size > len(entries):
            raise ValueError(f"observation_structure[{part!r}] is {size}, but the model has {len(entries)} entries")
        names += entries[len(entries) - size :]
    shape = getattr(getattr(unwrapped, "observation_space", None), "shape", None)
    if shape is not None and len(names) != int(shape[0]):
        raise ValueError(
            f"observation_structure names {len(names)} entries, but the observation has {shape[0]}"
        )
    return names


def action_names(env: Any) -> List[str]:
    """One name per actuator: its own, or that of the joint (tendon, site) it drives."""
    model = _model(env)
    kinds = {0: "mjOBJ_JOINT", 1: "mjOBJ_JOINT", 2: "mjOBJ_TENDON", 3: "mjOBJ_SITE"}
    names = []
    for a in range(model.nu):
        name = _name(model, "mjOBJ_ACTUATOR", a)
        if not name:
            kind = kinds.get(int(model.actuator_trntype[a]))
            target = int(model.actuator_trnid[a, 0])
            name = (_name(model, kind, target) if kind else "") or f"actuator{a}"
        names.append(name)
    return names


def reflection_negations(names: Sequence[str], axis: str) -> List[str]:
    """The :func:`symrl.table_from_names` ``negate`` patterns that a reflection of the
    world across the plane normal to ``axis`` (``"x"``, ``"y"`` or ``"z"``) implies for the
    vector entries among ``names`` (those these functions make):

    - positions, linear velocities, forces (vectors) negate their ``axis`` component;
    - quaternions' vector parts, angular velocities, torques (pseudovectors) negate the
      two other components (a reflection ``R`` maps a rotation by ``t`` about ``n`` to one
      by ``-t`` about ``R n``: the quaternion ``(w, v)`` becomes ``(w, -R v)``);
    - inertia products ``i<a><b>`` negate when one of ``a``, ``b`` is ``axis``, first
      moments ``m<axis>``.

    Only patterns that match one of ``names`` are returned. This assumes that each
    body's frame is its partner's, reflected (true of symmetric models built from
    positions and axes); the hinge and slide joints' signs are not included: a hinge
    negates when its partner's axis is the reflected axis, and keeps its sign when the
    partner's axis is the reflected axis negated."""
    if axis not in _AXES:
        raise ValueError(f"axis must be 'x', 'y' or 'z', not {axis!r}")
    others = [a for a in _AXES if a != axis]
    components = [axis, f"v{axis}", f"f{axis}", f"m{axis}"]
    components += [f"{kind}{a}" for kind in ("q", "w", "t") for a in others]
    components += [f"i{a}{b}" for a, b in ("xy", "xz", "yz") if (a == axis) != (b == axis)]
    patterns = [f"*:{c}" for c in components]
    return [p for p in patterns if any(fnmatch.fnmatchcase(n, p) for n in names)]
