"""symrl.mujoco: the names of a MuJoCo environment's entries."""

import types

import pytest

pytest.importorskip("mujoco", reason="mujoco is not installed: symrl.mujoco is not tested")

import gymnasium as gym  # noqa: E402

import symrl  # noqa: E402
import symrl.mujoco as names_of  # noqa: E402


def test_the_ants_state_observation_and_action_are_named_entry_by_entry():
    env = gym.make("Ant-v5")
    model = env.unwrapped.model
    state = names_of.state_names(env)
    assert len(state) == model.nq + model.nv
    assert state[:8] == ["qpos:root:x", "qpos:root:y", "qpos:root:z"] + [f"qpos:root:q{c}" for c in "wxyz"] + ["qpos:hip_1"]
    assert state[model.nq : model.nq + 7] == [f"qvel:root:{c}" for c in ("vx", "vy", "vz", "wx", "wy", "wz")] + ["qvel:hip_1"]
    # The leg ends are unnamed bodies: they take their joint's name.
    assert names_of.body_names(env)[:5] == ["world", "torso", "front_left_leg", "aux_1", "ankle_1"]
    observation = names_of.observation_names(env)
    assert len(observation) == env.observation_space.shape[0] == 105
    # x and y are left out, the world's contact forces too.
    assert observation[0] == "qpos:root:z" and observation[27:30] == [f"cfrc_ext:torso:t{c}" for c in "xyz"]
    # Ant's actuators are unnamed: they take the joint they drive.
    assert names_of.action_names(env) == ["hip_4", "ankle_4", "hip_1", "ankle_1", "hip_2", "ankle_2", "hip_3", "ankle_3"]


def test_the_humanoids_observation_names_follow_its_structure():
    env = gym.make("Humanoid-v5", include_cvel_in_observation=False)
    observation = names_of.observation_names(env)
    assert len(observation) == env.observation_space.shape[0]
    assert "cinert:left_thigh:ixy" in observation and not any(n.startswith("cvel:") for n in observation)
    # The free joint's actuator forces are left out, as Gymnasium does.
    forces = [n for n in observation if n.startswith("qfrc_actuator:")]
    assert forces[0] == "qfrc_actuator:abdomen_z" and len(forces) == env.unwrapped.model.nv - 6


def test_a_reflections_negations_are_the_vectors_axis_and_the_pseudovectors_others():
    names = names_of.state_names(gym.make("Ant-v5")) + names_of.part_names(gym.make("Ant-v5"), "cinert")
    assert names_of.reflection_negations(names, "y") == ["*:y", "*:vy", "*:my", "*:qx", "*:qz", "*:wx", "*:wz", "*:ixy", "*:iyz"]
    # Only the patterns that match: the observation has no x or y.
    observation = names_of.observation_names(gym.make("Ant-v5"))
    assert "*:x" not in names_of.reflection_negations(observation, "x")
    table = symrl.table_from_names(names, negate=names_of.reflection_negations(names, "z"))
    assert table[1][names.index("qpos:root:z")] == -1.0 and table[1][names.index("qpos:root:qx")] == -1.0


def test_bad_arguments_are_refused_by_name():
    with pytest.raises(ValueError, match="axis must be 'x', 'y' or 'z', not 'w'"):
        names_of.reflection_negations([], "w")
    with pytest.raises(ValueError, match="no names for the MuJoCo field 'xpos'"):
        names_of.part_names(gym.make("Ant-v5"), "xpos")
    # An environment of the model without Gymnasium's observation_structure.
    bare = types.SimpleNamespace(model=gym.make("Ant-v5").unwrapped.model)
    with pytest.raises(TypeError, match="SimpleNamespace has no observation_structure"):
        names_of.observation_names(bare)
    with pytest.raises(TypeError, match="neither a MuJoCo environment nor a mujoco.MjModel"):
        names_of.state_names(gym.make("CartPole-v1"))
