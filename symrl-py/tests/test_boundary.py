"""The Python boundary: bad input is a Python exception that names the value, never a
Rust panic."""

import gymnasium as gym
import numpy as np
import pytest

import symrl


class OldApi(gym.Env):
    """An environment of the old Gym API: step returns four values."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (4,), np.float32)
    action_space = gym.spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(4, np.float32), {}

    def step(self, action):
        return np.zeros(4, np.float32), 0.0, False, {}


def with_spaces(observation_space, action_space):
    class Spaces(OldApi):
        pass

    Spaces.observation_space = observation_space
    Spaces.action_space = action_space
    return Spaces


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [
        ({"hidden": [0]}, ValueError, r"hidden is \[0\]"),
        ({"hidden": [64, -1]}, ValueError, "at least one unit"),
        ({"seed": -1}, TypeError, "argument 'seed': expected an int from 0 to 2\\*\\*64 - 1, got -1"),
        ({"seed": 2**64}, TypeError, "argument 'seed': expected an int from 0"),
        ({"seed": "zero"}, TypeError, "argument 'seed': expected an int, got 'zero'"),
        ({"total_steps": -5}, TypeError, "argument 'total_steps': expected an int from 0"),
        ({"ppo": {"gae_lambda": float("nan")}}, ValueError, "gae_lambda = nan"),
        ({"ppo": {"entropy_coef": "a lot"}}, ValueError, "entropy_coef"),
        ({"ppo": {"ensemble_subset": 5}}, ValueError, "ensemble_subset"),
    ],
)
def test_bad_arguments_name_themselves(cartpole_mirror, kwargs, error, message):
    with pytest.raises(error, match=message):
        symrl.Agent("CartPole-v1", cartpole_mirror, **kwargs)


def test_spaces_symrl_does_not_train_on_are_refused_by_name(cartpole_mirror):
    empty = with_spaces(gym.spaces.Box(-1.0, 1.0, (0,), np.float32), gym.spaces.Discrete(2))
    with pytest.raises(ValueError, match="has no entries"):
        symrl.Agent(empty, cartpole_mirror)
    grid = with_spaces(gym.spaces.Box(-1.0, 1.0, (4,), np.float32), gym.spaces.Box(-1.0, 1.0, (2, 3), np.float32))
    with pytest.raises(TypeError, match=r"Box of shape \[2, 3\] is not supported"):
        symrl.Agent(grid, cartpole_mirror)


def test_an_old_api_environment_is_refused_not_misread(cartpole_mirror):
    agent = symrl.Agent(OldApi, cartpole_mirror, total_steps=1024)
    with pytest.raises(TypeError, match=r"step\(\) returned 4 values; Gymnasium's API returns 5"):
        agent.train()
    # The refusal leaves the package usable.
    assert symrl.Agent("CartPole-v1", cartpole_mirror, total_steps=1024).train()[0]["env_steps"] == 1024


def test_arguments_of_agent_calls_name_themselves(cartpole_mirror):
    agent = symrl.Agent("CartPole-v1", cartpole_mirror, total_steps=1024)
    with pytest.raises(TypeError, match="argument 'iterations': expected an int from 0"):
        agent.train(iterations=-1)
    with pytest.raises(ValueError, match="episodes is 0"):
        agent.evaluate(episodes=0)
    with pytest.raises(TypeError, match="argument 'seed': expected an int from 0"):
        agent.act(np.zeros(4, np.float32), seed=-3)


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: symrl.CartPoleVec(-2), "argument 'num_envs': expected an int from 0"),
        (lambda: symrl.CartPoleVec(2, seed=-1), "argument 'seed': expected an int from 0"),
        (lambda: symrl.PendulumVec(2).reset(seed=-1), "argument 'seed': expected an int from 0"),
        (lambda: symrl.CartPoleVec(2).transform_observation(np.zeros(4), -1), "argument 'g': expected an int from 0"),
        (lambda: symrl.UavCppVec(2, maps=-1), "argument 'maps': expected an int from 0"),
        (lambda: symrl.UavCppVec(2).transform_observation(np.zeros(3), 1), "a dict of map, features"),
    ],
)
def test_the_vector_environments_name_bad_arguments(make, message):
    with pytest.raises(TypeError, match=message):
        make()


def test_large_generated_maps_are_refused_before_generating_them():
    with pytest.raises(ValueError, match="side is 256; UavCppVec generates maps of side 1 to 64"):
        symrl.UavCppVec(side=256)
