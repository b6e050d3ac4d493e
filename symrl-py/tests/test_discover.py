"""discover_symmetries on Gymnasium's own environments: the groups they have, the broken
mirror that is only a near miss, the report's names, and bad input."""

import importlib.util
import os
import sys
import time

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.envs.classic_control.cartpole import CartPoleEnv

import symrl

requires_mujoco = pytest.mark.skipif(
    importlib.util.find_spec("mujoco") is None,
    reason="MuJoCo is not installed (pip install 'gymnasium[mujoco]')",
)


def mirror(observation_signs, action):
    """The group {e, m} of a mirror that negates observation entries and moves the actions."""
    n = len(observation_signs)
    return symrl.Symmetry.generated(observation=[(list(range(n)), observation_signs)], action=[action])


def trivial(observation_len, action):
    return symrl.Symmetry.generated(observation=[(list(range(observation_len)), [1] * observation_len)], action=[action])


def pairs(sym):
    """The group as a set of (observation table, action table) pairs."""

    def frozen(table):
        if isinstance(table, tuple):
            return tuple(table[0]), tuple(float(s) for s in table[1])
        return tuple(table)

    return {(frozen(sym.observation_table(g)), frozen(sym.action_table(g))) for g in range(sym.order)}


# Each environment, its tolerance and the group it must have (the table).
CLASSIC = [
    ("CartPole-v1", 1e-6, lambda: mirror([-1, -1, -1, -1], [1, 0])),
    ("Pendulum-v1", 1e-6, lambda: mirror([1, -1, -1], ([0], [-1]))),
    # cos q1, sin q1, cos q2, sin q2, two velocities; torques -1, 0, +1.
    ("Acrobot-v1", 1e-6, lambda: mirror([1, -1, 1, -1, -1, -1], [2, 1, 0])),
    ("MountainCar-v0", 1e-6, lambda: trivial(2, [0, 1, 2])),
]
MUJOCO = [
    # x, sin q1, sin q2, cos q1, cos q2, three velocities, the slider's constraint force.
    ("InvertedDoublePendulum-v5", 1e-2, lambda: mirror([-1, -1, -1, 1, 1, -1, -1, -1, -1], ([0], [-1]))),
    # cos q, sin q, target x y, joint velocities, fingertip minus target (x, y).
    ("Reacher-v5", 1e-5, lambda: mirror([1, 1, -1, -1, 1, -1, -1, -1, 1, -1], ([0, 1], [-1, -1]))),
    # three angles, forward and lateral velocity, three angular velocities.
    ("Swimmer-v5", 1e-5, lambda: mirror([-1, -1, -1, 1, -1, -1, -1, -1], ([0, 1], [-1, -1]))),
    ("HalfCheetah-v5", 1e-5, lambda: trivial(17, (list(range(6)), [1] * 6))),
    ("Hopper-v5", 1e-5, lambda: trivial(11, (list(range(3)), [1] * 3))),
]


def check_group(name, tolerance, expected):
    started = time.perf_counter()
    found = symrl.discover_symmetries(gym.make(name), tolerance=tolerance)
    seconds = time.perf_counter() - started
    assert found.complete
    assert pairs(found.exact) == pairs(expected()), found.report()
    assert found.approximate == [], found.report()
    # The budget is 60 s on 2 cores; these take well under a second.
    assert seconds < 60
    return found


@pytest.mark.parametrize("name,tolerance,expected", CLASSIC, ids=[c[0] for c in CLASSIC])
def test_classic_control_has_the_groups_of_the_table(name, tolerance, expected):
    check_group(name, tolerance, expected)


@requires_mujoco
@pytest.mark.parametrize("name,tolerance,expected", MUJOCO, ids=[c[0] for c in MUJOCO])
def test_mujoco_has_the_groups_of_the_table(name, tolerance, expected):
    check_group(name, tolerance, expected)


class Lopsided(CartPoleEnv):
    """CartPole whose push to the right is 1% stronger than the push to the left."""

    def step(self, action):
        self.force_mag = 10.1 if action == 1 else 10.0
        return super().step(action)


def test_a_mirror_broken_by_one_percent_is_a_near_miss_never_exact():
    found = symrl.discover_symmetries(Lopsided())
    assert found.exact.order == 1
    (miss,) = found.approximate
    assert miss["observation"] == ([0, 1, 2, 3], [-1.0] * 4)
    assert miss["state"] == ([0, 1, 2, 3], [-1.0] * 4)
    assert miss["action"] == [1, 0]
    assert 1e-6 < miss["max_error"] < 0.05
    where = miss["where"]
    # A velocity after a push shows it: the cart's or the pole's.
    assert where["part"] in ("state", "observation") and where["entry"] in (1, 3)
    assert where["action"] in (0, 1) and len(where["state"]) == 4
    assert where["error"] == miss["max_error"]
    report = found.report()
    assert "only the identity commutes" in report and "near miss 1" in report
    assert "x <-> x" not in report and "negates x, x_dot, theta, theta_dot" in report


def test_the_exact_group_feeds_check_symmetry_and_the_agent():
    found = symrl.discover_symmetries(gym.make("CartPole-v1"))
    assert symrl.check_symmetry(gym.make("CartPole-v1"), found.exact, tolerance=0.0)["max_error"] == 0.0
    assert found.exact_state is not None and found.exact_state.order == 2
    agent = symrl.Agent("CartPole-v1", found.exact, "ensemble", total_steps=1024, seed=0)
    (report,) = agent.train()
    assert report["env_steps"] == 1024 and np.isfinite(report["actor_loss"])
    # Pendulum's state is not its observation: the state tables come with the group.
    found = symrl.discover_symmetries(gym.make("Pendulum-v1"))
    assert found.exact.state_table(1) == ([0, 1], [-1.0, -1.0])
    assert symrl.check_symmetry(gym.make("Pendulum-v1"), found.exact)["checks"] > 0


@requires_mujoco
def test_the_report_names_mujoco_joints_and_describes_each_generator():
    found = symrl.discover_symmetries(gym.make("Walker2d-v5"), tolerance=1e-5)
    assert found.exact.order == 2
    report = found.report()
    # The legs swap: qpos and qvel alike, by joint name; the actuators with them.
    assert "qpos and qvel: thigh_joint <-> thigh_left_joint" in report, report
    assert "action: thigh_joint <-> thigh_left_joint" in report, report
    assert "not a proof" in report
    swimmer = symrl.discover_symmetries(gym.make("Swimmer-v5"), tolerance=1e-5).report()
    assert "qpos and qvel: negates slider2, free_body_rot, motor1_rot, motor2_rot" in swimmer, swimmer
    assert symrl.check_symmetry(gym.make("Swimmer-v5"), symrl.discover_symmetries(gym.make("Swimmer-v5"), tolerance=1e-5).exact, tolerance=1e-5)


def equal_where_excited(found, named):
    """Whether the found and the named tables agree, on the actions and on every observation
    entry the probes saw change (an entry constant in every probe is mapped to itself)."""
    a, b = found.exact.observation_table(1), named.observation_table(1)
    unexcited = set(found.summary["unexcited"])
    same = all((a[0][i], a[1][i]) == (b[0][i], b[1][i]) for i in range(len(a[0])) if i not in unexcited)
    return same and found.exact.action_table(1) == named.action_table(1)


@requires_mujoco
def test_the_robots_mirrors_are_found_as_their_names_give_them():
    sys.path.insert(0, os.path.join(os.path.dirname(__file__), os.pardir, "examples"))
    import ant_mirrors
    import humanoid_mirror

    ant = gym.make("Ant-v5")
    found = symrl.discover_symmetries(ant, tolerance=1e-5)
    # Of K4, only left_right keeps the forward reward.
    assert found.exact.order == 2
    assert equal_where_excited(found, ant_mirrors.ant_symmetry(ant, ("left_right",)))
    # The stock Humanoid does not commute with its mirror; the model with its three
    # asymmetries fixed does, and the search finds the mirror among 47 state entries.
    assert symrl.discover_symmetries(gym.make("Humanoid-v5"), tolerance=1e-5).exact.order == 1
    humanoid = gym.make("Humanoid-v5", xml_file=humanoid_mirror.symmetric_xml())
    found = symrl.discover_symmetries(humanoid, tolerance=1e-5)
    assert found.exact.order == 2
    assert equal_where_excited(found, humanoid_mirror.humanoid_mirror(humanoid))
    # The bodies' masses are the same in every state: mapped to themselves.
    names = symrl.mujoco.observation_names(humanoid)
    assert {names[i] for i in found.summary["unexcited"]} == {n for n in names if n.endswith(":m")}


class Opaque(gym.Env):
    observation_space = gym.spaces.Box(-1, 1, (4,))
    action_space = gym.spaces.Discrete(2)


class Spaces(CartPoleEnv):
    """CartPole with other spaces declared."""

    def __init__(self, action_space=None, observation_space=None):
        super().__init__()
        if action_space is not None:
            self.action_space = action_space
        if observation_space is not None:
            self.observation_space = observation_space


class NanCartPole(CartPoleEnv):
    """CartPole whose observation is NaN right of x = 0.5."""

    def step(self, action):
        obs, reward, terminated, truncated, info = super().step(action)
        if obs[0] > 0.5:
            obs[2] = np.nan
        return obs, reward, terminated, truncated, info


def test_bad_input_raises_a_python_exception_that_names_the_value():
    with pytest.raises(TypeError, match="neither set_state"):
        symrl.discover_symmetries(Opaque())
    with pytest.raises(TypeError, match="action space MultiDiscrete"):
        symrl.discover_symmetries(Spaces(action_space=gym.spaces.MultiDiscrete([2, 2])))
    with pytest.raises(TypeError, match="observation space Dict"):
        symrl.discover_symmetries(Spaces(observation_space=gym.spaces.Dict({"a": gym.spaces.Discrete(2)})))
    with pytest.raises(ValueError, match="observation .* has NaN in entry 2"):
        symrl.discover_symmetries(NanCartPole())
    with pytest.raises(TypeError, match="argument 'seed': expected an int from 0"):
        symrl.discover_symmetries(gym.make("CartPole-v1"), seed=-1)
    with pytest.raises(ValueError, match="near is -1"):
        symrl.discover_symmetries(gym.make("CartPole-v1"), near=-1)
    with pytest.raises(ValueError, match="the anchor has 3 entries, the state has 4"):
        symrl.discover_symmetries(gym.make("CartPole-v1"), anchors=[[0.0, 0.0, 0.0]])


def test_a_time_limit_returns_what_was_found_and_says_it_is_incomplete():
    found = symrl.discover_symmetries(gym.make("CartPole-v1"), time_limit_s=0.0)
    assert not found.complete and found.exact.order == 1
    assert "stopped early" in found.report()
