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


def acrobot_mirror():
    # Acrobot-v1 observes cos q1, sin q1, cos q2, sin q2 and the two velocities; its state is
    # (q1, q2, q1', q2'). The mirror negates the angles and velocities and swaps the torques
    # -1 and +1 (actions 0 and 2).
    sym = symrl.Symmetry("Mirror", observation=(list(range(6)), [1, -1, 1, -1, -1, -1]), action=[2, 1, 0])
    return sym, sym.with_observation((list(range(4)), [-1] * 4))


def test_acrobot_observed_through_its_get_ob_commutes_with_its_mirror():
    sym, state = acrobot_mirror()
    report = symrl.check_symmetry(gym.make("Acrobot-v1"), sym, state_symmetry=state)
    # 4 seeds x 6 states x 2 elements x 3 actions.
    assert report["checks"] == 144 and report["max_error"] < 1e-12
    wrong = symrl.Symmetry("Mirror", observation=(list(range(6)), [1, -1, 1, 1, -1, -1]), action=[2, 1, 0])
    with pytest.raises(symrl.SymmetryViolation, match="entry 3 "):
        symrl.check_symmetry(gym.make("Acrobot-v1"), wrong, state_symmetry=state)


@pytest.mark.parametrize("given_states", [False, True])
def test_a_pendulum_never_reset_is_checked(given_states):
    sym = symrl.Symmetry("Mirror", observation=([0, 1, 2], [1, -1, -1]), action=([0], [-1]))
    state = sym.with_observation(([0, 1], [-1, -1]))
    env = gym.make("Pendulum-v1")
    assert getattr(env.unwrapped, "state", None) is None
    states = [[0.3, -0.5], [2.5, 1.0]] if given_states else None
    report = symrl.check_symmetry(env, sym, state_symmetry=state, states=states)
    assert report["checks"] == (2 if given_states else 24) * 2 * 6


def test_check_and_discovery_share_one_state_access():
    assert symrl.check.StateAccess is symrl.access.StateAccess is symrl.StateAccess
    access = symrl.state_access(gym.make("Pendulum-v1"))
    assert access.names == ["theta", "theta_dot"] and access.anchors is not None


def test_the_double_pendulum_breaks_its_mirror_at_the_slider_limit_by_its_sideways_gravity(double_pendulum_mirror):
    # inverted_double_pendulum.xml sets gravity="1e-5 0 -9.81": a sideways pull that the
    # mirror does not commute with. Beyond the slider's limit it shows in the observed
    # constraint force (entry 8), far above rounding.
    env = gym.make("InvertedDoublePendulum-v5")
    state = double_pendulum_state_mirror(double_pendulum_mirror)
    beyond_limit = [[-1.025, -0.2003, 0.0415, -4.2466, -3.418, 1.531]]
    with pytest.raises(symrl.SymmetryViolation, match="next observation .* entry 8 "):
        symrl.check_symmetry(env, double_pendulum_mirror, state_symmetry=state, states=beyond_limit, tolerance=1e-5)
    env.unwrapped.model.opt.gravity[0] = 0.0
    report = symrl.check_symmetry(env, double_pendulum_mirror, state_symmetry=state, states=beyond_limit, tolerance=1e-12)
    assert report["max_error"] < 1e-12
    report = symrl.check_symmetry(env, double_pendulum_mirror, state_symmetry=state, tolerance=1e-12)
    assert report["max_error"] < 1e-12
