"""symrl's environments in Gymnasium, and their vectorised stepping from Rust."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import symrl

IDS = ["symrl/CartPole-v1", "symrl/Pendulum-v1", "symrl/UavCpp-v0"]


@pytest.mark.parametrize("env_id", IDS)
def test_the_registered_environments_pass_gymnasiums_checker(env_id):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # advice on bounds, not failures
        check_env(gym.make(env_id).unwrapped, skip_render_check=True)


@pytest.mark.parametrize("env_id", IDS)
def test_the_registered_environments_pass_stable_baselines3s_checker(env_id):
    checker = pytest.importorskip(
        "stable_baselines3.common.env_checker", reason="Stable-Baselines3 is not installed"
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        checker.check_env(gym.make(env_id).unwrapped)


def test_maskable_ppo_reads_the_uav_action_mask():
    sb3_contrib = pytest.importorskip("sb3_contrib", reason="SB3-contrib is not installed")
    env = gym.make("symrl/UavCpp-v0", side=10, maps=1).unwrapped
    model = sb3_contrib.MaskablePPO("MultiInputPolicy", env, n_steps=64, batch_size=32, verbose=0)
    model.learn(64)


def test_the_uav_mask_is_in_info_and_action_masks():
    env = gym.make("symrl/UavCpp-v0").unwrapped
    _, info = env.reset(seed=3)
    mask = env.action_masks()
    assert mask.dtype == bool and mask.shape == (7,)
    np.testing.assert_array_equal(info["action_mask"], mask)
    # The drone starts landed: it can take off or charge, not land again or move.
    assert mask.tolist() == [False, False, False, False, False, True, True]


def test_the_derived_symmetries_move_observations_and_actions():
    uav = gym.make("symrl/UavCpp-v0").unwrapped
    obs, _ = uav.reset(seed=0)
    assert uav.elements[1] == "rot90"
    turned = uav.transform_observation(obs, 1)
    np.testing.assert_array_equal(turned["map"], np.rot90(obs["map"]))
    np.testing.assert_array_equal(turned["features"], obs["features"])
    east, north = 0, 3
    assert uav.transform_action(east, 1) == north
    cartpole = gym.make("symrl/CartPole-v1").unwrapped
    obs, _ = cartpole.reset(seed=0)
    np.testing.assert_array_equal(cartpole.transform_observation(obs, 1), -obs)
    assert cartpole.transform_action(0, 1) == 1
    pendulum = gym.make("symrl/Pendulum-v1").unwrapped
    obs, _ = pendulum.reset(seed=0)
    np.testing.assert_array_equal(pendulum.transform_observation(obs, 1), obs * [1, -1, -1])
    np.testing.assert_array_equal(pendulum.transform_action(np.array([0.5], np.float32), 1), [-0.5])


def test_seeded_resets_repeat():
    env = gym.make("symrl/UavCpp-v0").unwrapped
    first, _ = env.reset(seed=11)
    again, _ = env.reset(seed=11)
    np.testing.assert_array_equal(first["map"], again["map"])


def test_a_batch_steps_every_environment_and_resets_finished_ones():
    vec = symrl.CartPoleVec(16, seed=4)
    obs = vec.reset()
    assert obs.shape == (16, 4) and obs.dtype == np.float32
    ended = np.zeros(16, dtype=bool)
    for _ in range(60):  # always pushing left ends every episode in a few dozen steps
        obs, rewards, terminated, truncated = vec.step(np.zeros(16))
        ended |= terminated
        assert rewards.shape == (16,) and not truncated.any()
        # A finished episode starts again in the same call, from a start state (within
        # +-0.05 in every entry, as Gymnasium draws them).
        assert (np.abs(obs[terminated]) <= 0.05).all()
    assert ended.all()


def test_batches_of_uav_environments_give_dicts_and_masks():
    vec = symrl.UavCppVec(4, side=12, maps=2)
    obs = vec.reset(seed=0)
    assert obs["map"].shape == (4, vec.side, vec.side, 6) and obs["features"].shape == (4, 2)
    masks = vec.action_masks()
    assert masks.shape == (4, 7)
    actions = np.array([np.flatnonzero(m)[0] for m in masks])
    obs, rewards, terminated, truncated = vec.step(actions)
    assert np.isfinite(rewards).all()


def test_bad_input_to_a_batch_raises():
    vec = symrl.CartPoleVec(2)
    vec.reset(seed=0)
    with pytest.raises(ValueError, match="1 actions for 2 environments"):
        vec.step(np.zeros(1))
    with pytest.raises(ValueError, match="action 2 of environment 1 is not an action"):
        vec.step(np.array([0, 2]))
    with pytest.raises(ValueError, match="num_envs must be at least 1"):
        symrl.CartPoleVec(0)
    with pytest.raises(ValueError, match="shape"):
        vec.transform_observation(np.zeros(3), 1)
    with pytest.raises(ValueError, match="element 2"):
        vec.transform_action(0, 2)
    pendulum = symrl.PendulumVec(1)
    pendulum.reset(seed=0)
    with pytest.raises(ValueError, match="not an action"):
        pendulum.step(np.array([np.nan]))
