"""Gymnasium's Humanoid-v5 and its left-right mirror, built from the MuJoCo model's joint
and body names, checked against the simulator; why the stock model does not commute with
it, a model that does, and the 17-dimensional Gaussian ensemble trained under the mirror.

    python symrl-py/examples/humanoid_mirror.py

The mirror is the reflection y -> -y (forward is +x): ``left_*`` and ``right_*`` trade
places in every part of the 348-entry observation (``qpos`` without x and y, ``qvel``, the
bodies' ``cinert``, ``cvel``, the actuator forces ``qfrc_actuator`` and the contact forces
``cfrc_ext``), in the state (``qpos`` then ``qvel``) and in the 17 actions. The vector
entries' signs follow from the reflection (``symrl.mujoco.reflection_negations``); a hinge
negates when its partner turns about the reflected axis (the abdomen's z and x joints,
partners of themselves, and the shoulders: ``right_shoulder1``'s axis (2, 1, 1) reflects to
``left_shoulder1``'s (2, -1, 1)) and keeps its sign when the partner turns about the
reflected axis negated (the hips, whose left axes are the right ones' negated, the
knees, the elbows, ``abdomen_y``).

The stock model does not commute with the mirror; ``check_symmetry`` finds, in this order:

1. ``right_hip_y`` has armature 0.008, ``left_hip_y`` 0.01;
2. ``left_knee`` has stiffness 1, ``right_knee`` none;
3. the solver is PGS (projected Gauss-Seidel, 50 iterations), which sweeps the active
   constraints (joint limits, contacts) in the model's order: with the limits of
   ``right_hip_y``, ``right_knee`` and ``left_hip_y`` active, the mirrored state's limits
   (``left_hip_y``, ``left_knee``, ``right_hip_y``) are swept in another order than their
   partners, to another, unconverged, answer.

``symmetric_xml()`` writes the model with the three fixed (the right hip's armature is the
left's, both knees have stiffness 1, the solver is MuJoCo's default Newton) for
``gym.make("Humanoid-v5", xml_file=...)``; it commutes with the mirror up to rounding.
"""

from __future__ import annotations

import os
import re
import tempfile
from typing import Dict, List, Optional, Tuple

import gymnasium as gym
import numpy as np

import symrl
import symrl.mujoco as names_of

SWAP = [("left", "right")]
# The hinges whose partner turns about the reflected axis (see the module's docstring).
NEGATED_JOINTS = ["abdomen_z", "abdomen_x", "*_shoulder1", "*_shoulder2"]

# The stock model's asymmetries: (what, the stock XML's text, the symmetric text).
FIXES: List[Tuple[str, str, str]] = [
    (
        "right_hip_y's armature (0.008) is left_hip_y's (0.01)",
        'armature="0.0080" axis="0 1 0" damping="5" name="right_hip_y"',
        'armature="0.01" axis="0 1 0" damping="5" name="right_hip_y"',
    ),
    (
        "right_knee gets left_knee's stiffness (1)",
        'name="right_knee" pos="0 0 .02" range="-160 -2" type="hinge"',
        'name="right_knee" pos="0 0 .02" range="-160 -2" stiffness="1" type="hinge"',
    ),
    ("the solver is Newton, not PGS", 'solver="PGS"', 'solver="Newton"'),
]


def stock_xml() -> str:
    """The text of Gymnasium's humanoid.xml."""
    path = os.path.join(os.path.dirname(gym.__file__), "envs", "mujoco", "assets", "humanoid.xml")
    with open(path) as f:
        return f.read()


def symmetric_xml(path: Optional[str] = None, fixes: Optional[List[int]] = None) -> str:
    """Writes humanoid.xml with ``fixes`` (indices into :data:`FIXES`; all by default)
    applied to ``path`` (a new temporary file by default) and returns the path."""
    text = stock_xml()
    for k in range(len(FIXES)) if fixes is None else fixes:
        what, old, new = FIXES[k]
        if text.count(old) != 1:
            raise ValueError(f"humanoid.xml has changed: the fix {what!r} finds {old!r} {text.count(old)} times")
        text = text.replace(old, new)
    if path is None:
        fd, path = tempfile.mkstemp(prefix="humanoid-symmetric-", suffix=".xml")
        os.close(fd)
    with open(path, "w") as f:
        f.write(text)
    return path


def humanoid_mirror(env: gym.Env) -> symrl.Symmetry:
    """The left-right mirror on Humanoid-v5's observation, action and state, from names."""
    observation = names_of.observation_names(env)
    state = names_of.state_names(env)
    on_joints = [f"*:{j}" for j in NEGATED_JOINTS]  # qpos:, qvel:, qfrc_actuator:

    def table(names: List[str], joints: List[str]) -> tuple:
        return symrl.table_from_names(names, swap=SWAP, negate=names_of.reflection_negations(names, "y") + joints)

    return symrl.Symmetry.generated(
        observation=[table(observation, on_joints)],
        action=[table(names_of.action_names(env), NEGATED_JOINTS)],
        state=[table(state, on_joints)],
        names=["left_right"],
    )


CHECK = dict(seeds=range(4), warmup_steps=20, tolerance=1e-5)


def first_violation(env: gym.Env, sym: symrl.Symmetry) -> Optional[str]:
    """Where ``check_symmetry`` finds the first disagreement (the state, the part and the
    entry by name), or None when the environment commutes."""
    try:
        symrl.check_symmetry(env, sym, **CHECK)
    except symrl.SymmetryViolation as violation:
        message = str(violation)
        state = re.search(r"from state (\d+)", message).group(1)
        found = re.search(r"the (next )?(state|observation)(?: of L_g s| from \(L_g s, K_g a\)) has entry (\d+) = (\S+), .* has (\S+)$", message)
        if found is None:
            return f"state {state}: {message.rsplit('): ', 1)[-1]}"
        part, entry = found.group(2), int(found.group(3))
        names: Dict[str, List[str]] = {"state": names_of.state_names(env), "observation": names_of.observation_names(env)}
        step = "next " if found.group(1) else ""
        return f"state {state}, {step}{part} entry {entry} ({names[part][entry]}): {found.group(4)} against {found.group(5)}"
    return None


def equivariance_error(agent: symrl.Agent, sym: symrl.Symmetry, env: gym.Env, steps: int = 100) -> float:
    """The largest ``|act(L_g o) - K_g act(o)|`` over the observations of ``steps`` steps
    of the agent's own greedy policy."""
    obs, _ = env.reset(seed=12345)
    worst = 0.0
    for _ in range(steps):
        action = agent.act(obs)
        moved = agent.act(sym.transform_observation(obs, "left_right"))
        worst = max(worst, float(np.max(np.abs(moved - sym.transform_action(action, "left_right")))))
        obs, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            obs, _ = env.reset()
    return worst


# A few short iterations: enough to move the networks away from their initialisation.
TRAINING = dict(total_steps=2048, seed=0, ppo={"num_envs": 4, "rollout_steps": 512, "batch_size": 128, "normalize_observations": True})


def main() -> None:
    stock = gym.make("Humanoid-v5")
    mirror = humanoid_mirror(stock)
    table = mirror.observation_table("left_right")
    moved = sum(i != j for j, i in enumerate(table[0]))
    print(f"mirror: {moved} of {len(table[0])} observation entries move, {table[1].count(-1.0)} negate")
    print(f"stock Humanoid-v5: {first_violation(stock, mirror)}")
    for k in range(len(FIXES)):
        env = gym.make("Humanoid-v5", xml_file=symmetric_xml(fixes=list(range(k + 1))))
        found = first_violation(env, humanoid_mirror(env))
        print(f"+ {FIXES[k][0]}: {found or 'commutes'}")
    path = symmetric_xml()
    symmetric = gym.make("Humanoid-v5", xml_file=path)
    print(f"symmetric model: {symrl.check_symmetry(symmetric, mirror, **CHECK)}")

    for kind in ("ensemble", "baseline"):
        agent = symrl.Agent(lambda: gym.make("Humanoid-v5", xml_file=path), mirror, kind, **TRAINING)
        reports = agent.train()
        error = equivariance_error(agent, mirror, symmetric)
        print(f"{kind}: {len(reports)} iterations, {reports[-1]['env_steps']} steps; max |act(L_g o) - K_g act(o)| = {error:.3g}")


if __name__ == "__main__":
    main()
