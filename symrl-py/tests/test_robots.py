"""The examples' robots: Ant-v5's mirrors (K4) and Humanoid-v5's left-right mirror, built
from the MuJoCo models' names, checked against MuJoCo; the Humanoid's Gaussian ensemble
trained under its mirror."""

import os
import sys

import pytest

pytest.importorskip("mujoco", reason="mujoco is not installed: the MuJoCo robots are not tested")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

import symrl  # noqa: E402

sys.path.insert(0, os.path.join(os.path.dirname(__file__), os.pardir, "examples"))
import ant_mirrors  # noqa: E402
import humanoid_mirror  # noqa: E402


@pytest.fixture(scope="module")
def ant():
    return gym.make("Ant-v5")


def test_ants_left_right_mirror_commutes_with_the_dynamics_and_the_reward(ant):
    report = symrl.check_symmetry(ant, ant_mirrors.ant_symmetry(ant, ["left_right"]), **ant_mirrors.CHECK)
    # 4 seeds x 21 states x 2 elements x 6 probe actions.
    assert report["checks"] == 1008
    assert report["max_error"] < 1e-9


def test_ants_k4_keeps_the_dynamics_and_front_back_negates_the_forward_reward(ant):
    k4 = ant_mirrors.ant_symmetry(ant)
    assert k4.order == 4 and k4.elements == ["e", "left_right", "front_back", "left_right*front_back"]
    assert k4.state_size == ant.unwrapped.model.nq + ant.unwrapped.model.nv
    with pytest.raises(symrl.SymmetryViolation, match=r"(?s)under front_back, .*: reward "):
        symrl.check_symmetry(ant, k4, **ant_mirrors.CHECK)
    dynamics = gym.make("Ant-v5", forward_reward_weight=0.0)
    report = symrl.check_symmetry(dynamics, ant_mirrors.ant_symmetry(dynamics), **ant_mirrors.CHECK)
    assert report["checks"] == 2016 and report["max_error"] < 1e-9


def test_the_mirrored_quaternion_is_the_reflected_rotation(ant):
    k4 = ant_mirrors.ant_symmetry(ant)
    rng = np.random.default_rng(3)
    for _ in range(20):
        assert ant_mirrors.quaternion_error(ant, k4, ant_mirrors.random_orientation(ant, rng)) < 1e-12


def with_signs_flipped(table, names, flipped):
    indices, signs = table
    signs = list(signs)
    for name in flipped:
        signs[names.index(name)] *= -1
    return list(indices), signs


@pytest.mark.parametrize(
    ("part", "flipped", "found"),
    [
        # The quaternion and angular velocity are observed: the moved state's observation
        # is wrong at once.
        ("state", ["qpos:root:qx"], "the observation of L_g s has entry 2 "),
        ("state", ["qvel:root:wz"], "the observation of L_g s has entry 18 "),
        # x is not observed: the next state tells.
        ("state", ["qpos:root:x"], r"the next state from \(L_g s, K_g a\) has entry 0 "),
        ("observation", ["qpos:root:qz"], "the observation of L_g s has entry 4 "),
        # A contact force: zero until a foot touches the ground.
        ("observation", ["cfrc_ext:ankle_1:fz", "cfrc_ext:ankle_4:fz"], "the next observation"),
        # Both partners, so that the tables still are a mirror.
        ("action", ["ankle_2", "ankle_3"], "the next state"),
    ],
)
def test_a_wrong_sign_in_the_ants_tables_is_caught(ant, part, flipped, found):
    observation, state, action = ant_mirrors.mirror_tables(ant, "left_right")
    observation_names, state_names, action_names = ant_mirrors.entry_names(ant)
    if part == "state":
        state = with_signs_flipped(state, state_names, flipped)
    elif part == "observation":
        observation = with_signs_flipped(observation, observation_names, flipped)
    else:
        action = with_signs_flipped(action, action_names, flipped)
    wrong = symrl.Symmetry.generated(observation=[observation], action=[action], state=[state], names=["left_right"])
    with pytest.raises(symrl.SymmetryViolation, match=found):
        symrl.check_symmetry(ant, wrong, **ant_mirrors.CHECK)


def test_a_sign_that_breaks_the_mirror_is_refused_when_given(ant):
    # One partner of a swapped pair negated: the table applied twice is not the identity.
    observation, state, action = ant_mirrors.mirror_tables(ant, "left_right")
    action = with_signs_flipped(action, ant_mirrors.entry_names(ant)[2], ["ankle_2"])
    with pytest.raises(ValueError, match="left_right\\^2 = e holds for the observation tables but not for the action"):
        symrl.Symmetry.generated(observation=[observation], action=[action], state=[state], names=["left_right"])


def test_the_humanoid_mirror_from_names_commutes_with_the_symmetric_model(tmp_path):
    env = gym.make("Humanoid-v5", xml_file=humanoid_mirror.symmetric_xml(str(tmp_path / "humanoid.xml")))
    mirror = humanoid_mirror.humanoid_mirror(env)
    assert mirror.order == 2 and mirror.observation_size == 348 and mirror.action_size == 17
    report = symrl.check_symmetry(env, mirror, **humanoid_mirror.CHECK)
    assert report["checks"] == 1008 and report["max_error"] < 1e-8


@pytest.mark.parametrize("left_out", [None, 0, 1, 2])
def test_the_stock_humanoid_breaks_the_mirror_three_ways(tmp_path, left_out):
    # The stock model, and the symmetric one without each of its three fixes.
    fixes = [] if left_out is None else [k for k in range(3) if k != left_out]
    env = gym.make("Humanoid-v5", xml_file=humanoid_mirror.symmetric_xml(str(tmp_path / "humanoid.xml"), fixes))
    found = humanoid_mirror.first_violation(env, humanoid_mirror.humanoid_mirror(env))
    expected = {None: "qpos:root:y", 0: "qpos:root:y", 1: "qpos:abdomen_z", 2: "qvel:left_knee"}[left_out]
    assert found is not None and f"({expected})" in found


def test_the_humanoid_gaussian_ensemble_trains_under_the_mirror_and_is_equivariant(tmp_path):
    path = humanoid_mirror.symmetric_xml(str(tmp_path / "humanoid.xml"))
    env = gym.make("Humanoid-v5", xml_file=path)
    mirror = humanoid_mirror.humanoid_mirror(env)
    make = lambda: gym.make("Humanoid-v5", xml_file=path)  # noqa: E731
    agent = symrl.Agent(make, mirror, "ensemble", **humanoid_mirror.TRAINING)
    reports = agent.train()
    assert len(reports) == 4 and all(np.isfinite(r["actor_loss"]) for r in reports)
    assert agent.act(env.reset(seed=0)[0]).shape == (17,)
    assert humanoid_mirror.equivariance_error(agent, mirror, env) < 1e-5
    # The baseline's policy is not equivariant: the measure can fail.
    baseline = symrl.Agent(make, mirror, "baseline", **humanoid_mirror.TRAINING)
    assert humanoid_mirror.equivariance_error(baseline, mirror, env, steps=10) > 1e-3
