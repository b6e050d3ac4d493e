"""check_symmetry on Gymnasium's own environments: classic control and MuJoCo."""

import gymnasium as gym
import pytest

import symrl

from conftest import PENDULUM_SIGNS


def test_cartpole_commutes_with_its_mirror_exactly(cartpole_mirror):
    report = symrl.check_symmetry(gym.make("CartPole-v1"), cartpole_mirror, tolerance=0.0)
    # 4 seeds x 6 states x 2 elements x 2 actions.
    assert report == {"checks": 96, "max_error": 0.0}


def test_cartpole_with_the_pushes_not_swapped_fails():
    wrong = symrl.Symmetry("Mirror", observation=([0, 1, 2, 3], [-1, -1, -1, -1]), action=[0, 1])
    with pytest.raises(symrl.SymmetryViolation, match="under Reflect.*action 0 .*next state"):
        symrl.check_symmetry(gym.make("CartPole-v1"), wrong)


def double_pendulum_state_mirror(sym):
    # qpos = (slider, hinge, hinge), qvel alike: the mirror negates all six.
    return sym.with_observation((list(range(6)), [-1] * 6))


def test_the_double_pendulum_commutes_with_its_mirror_up_to_rounding(double_pendulum_mirror):
    env = gym.make("InvertedDoublePendulum-v5")
    state = double_pendulum_state_mirror(double_pendulum_mirror)
    report = symrl.check_symmetry(env, double_pendulum_mirror, state_symmetry=state, tolerance=1e-5)
    # 4 seeds x 6 states x 2 elements x 6 probe actions.
    assert report["checks"] == 288
    assert 0.0 < report["max_error"] < 1e-4


@pytest.mark.parametrize("entry", [0, 4, 6])
def test_the_double_pendulum_mirror_with_one_sign_wrong_fails(entry):
    signs = list(PENDULUM_SIGNS)
    signs[entry] = -signs[entry]
    wrong = symrl.Symmetry("Mirror", observation=(list(range(9)), signs), action=([0], [-1]))
    env = gym.make("InvertedDoublePendulum-v5")
    with pytest.raises(symrl.SymmetryViolation, match=f"entry {entry} "):
        symrl.check_symmetry(env, wrong, state_symmetry=double_pendulum_state_mirror(wrong), tolerance=1e-5)


def test_an_unflipped_torque_fails(double_pendulum_mirror):
    wrong = symrl.Symmetry("Mirror", observation=(list(range(9)), PENDULUM_SIGNS), action=([0], [1]))
    env = gym.make("InvertedDoublePendulum-v5")
    with pytest.raises(symrl.SymmetryViolation, match="next state"):
        symrl.check_symmetry(env, wrong, state_symmetry=double_pendulum_state_mirror(wrong), tolerance=1e-5)


def test_an_environment_without_state_access_is_refused(cartpole_mirror):
    class Opaque(gym.Env):
        observation_space = gym.spaces.Box(-1, 1, (4,))
        action_space = gym.spaces.Discrete(2)

    with pytest.raises(TypeError, match="neither set_state"):
        symrl.check_symmetry(Opaque(), cartpole_mirror)
