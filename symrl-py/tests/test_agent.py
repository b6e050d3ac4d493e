"""symrl's agents on Gymnasium's own environments, stepped in Python."""

import gymnasium as gym
import numpy as np
import pytest

import symrl

AGENTS = ["baseline", "augment", "ensemble", "regularized", "ens-reg"]


def pendulum_mirror():
    # Gymnasium's Pendulum-v1: (cos, sin, angular velocity); the mirror negates the angle.
    return symrl.Symmetry("Mirror", observation=([0, 1, 2], [1, -1, -1]), action=([0], [-1]))


@pytest.mark.parametrize("agent", AGENTS)
def test_every_agent_runs_an_iteration_with_discrete_and_continuous_actions(agent, cartpole_mirror):
    discrete = symrl.Agent("CartPole-v1", cartpole_mirror, agent, total_steps=1024, seed=3)
    (report,) = discrete.train()
    assert report["env_steps"] == 1024 and np.isfinite(report["actor_loss"])
    continuous = symrl.Agent("Pendulum-v1", pendulum_mirror(), agent, total_steps=2048, seed=3)
    (report,) = continuous.train()
    assert report["episodes"] == 8 and np.isfinite(report["critic_loss"])
    assert discrete.agent == continuous.agent == agent


def test_the_ensemble_learns_cartpole_and_acts_equivariantly(cartpole_mirror):
    agent = symrl.Agent("CartPole-v1", cartpole_mirror, "ensemble", total_steps=16_384, seed=1)
    reports = agent.train()
    assert reports[-1]["env_steps"] == 16_384
    result = agent.evaluate(episodes=5)
    # A random policy lasts about 22 steps.
    assert result["mean_return"] > 150, result
    # The ensemble is exactly equivariant: from mirrored start states it acts mirrored and
    # earns the same returns.
    returns = []
    for mirrored in (False, True):
        env = gym.make("CartPole-v1")
        total = 0.0
        for seed in range(3):
            env.reset(seed=seed)
            state = np.array(env.unwrapped.state)
            env.unwrapped.state = -state if mirrored else state
            obs, done = np.array(env.unwrapped.state, dtype=np.float32), False
            while not done:
                obs, reward, terminated, truncated, _ = env.step(agent.act(obs))
                total += reward
                done = terminated or truncated
        returns.append(total)
    assert returns[0] == returns[1]
    obs = np.array([0.01, -0.3, 0.05, 0.2], dtype=np.float32)
    assert agent.act(-obs) == 1 - agent.act(obs)


def without_timing(reports):
    return [{k: v for k, v in r.items() if k != "seconds"} for r in reports]


def test_a_resumed_run_continues_exactly_with_its_normaliser(tmp_path, cartpole_mirror):
    config = dict(total_steps=4 * 1024, seed=5, ppo={"normalize_observations": True, "num_envs": 4})
    straight = symrl.Agent("CartPole-v1", cartpole_mirror, "ens-reg", **config)
    straight.train(iterations=2)
    path = straight.save(tmp_path)
    assert path.name == "iter-000002"
    rest = straight.train()
    assert len(rest) == 2
    resumed = symrl.Agent.load(tmp_path, "CartPole-v1")
    assert resumed.progress["iteration"] == 2 and resumed.config["num_envs"] == 4
    assert without_timing(resumed.train()) == without_timing(rest)
    obs = np.array([0.02, 0.1, -0.04, 0.3], dtype=np.float32)
    assert resumed.act(obs) == straight.act(obs)
    assert resumed.evaluate(episodes=3) == straight.evaluate(episodes=3)


class Exploding(gym.Wrapper):
    """CartPole whose step raises after a few steps, or returns a NaN observation."""

    def __init__(self, failure):
        super().__init__(gym.make("CartPole-v1"))
        self.failure, self.steps = failure, 0

    def step(self, action):
        self.steps += 1
        obs, reward, terminated, truncated, info = self.env.step(action)
        if self.steps == 50:
            if self.failure == "raise":
                raise KeyError("the simulator broke")
            obs = np.full(4, np.nan, dtype=np.float32)
        return obs, reward, terminated, truncated, info


def test_errors_of_the_environment_reach_python(cartpole_mirror):
    agent = symrl.Agent(lambda: Exploding("raise"), cartpole_mirror, total_steps=2048)
    with pytest.raises(KeyError, match="the simulator broke"):
        agent.train()
    agent = symrl.Agent(lambda: Exploding("nan"), cartpole_mirror, total_steps=2048)
    with pytest.raises(ValueError, match="entry 0 is NaN"):
        agent.train()


def test_bad_setups_are_refused_with_a_clear_message(cartpole_mirror):
    with pytest.raises(ValueError, match="unknown agent `ensembel`"):
        symrl.Agent("CartPole-v1", cartpole_mirror, "ensembel")
    with pytest.raises(ValueError, match='unknown setting "learning_rate"'):
        symrl.Agent("CartPole-v1", cartpole_mirror, ppo={"learning_rate": 1e-3})
    with pytest.raises(ValueError, match="3 entries, the environment's observations 4"):
        symrl.Agent("CartPole-v1", pendulum_mirror())
    with pytest.raises(ValueError, match="move 2 discrete entries; the environment's action space has 1 continuous"):
        symrl.Agent("Pendulum-v1", symrl.Symmetry("Mirror", observation=([0, 1, 2], [1, -1, -1]), action=[1, 0]))
    with pytest.raises(TypeError, match="observation space Discrete is not supported"):
        symrl.Agent("FrozenLake-v1", cartpole_mirror)
    with pytest.raises(TypeError, match="a Gymnasium id"):
        symrl.Agent(42, cartpole_mirror)
    with pytest.raises(ValueError, match="ensemble_subset is 3 .*2 elements|ensemble_subset"):
        symrl.Agent("CartPole-v1", cartpole_mirror, ppo={"ensemble_subset": 3})


def test_a_box_that_the_mirror_does_not_keep_is_refused():
    # MountainCarContinuous's force is in [-1, 1]; a Box of [0, 1] would not map onto itself.
    class Shifted(gym.ActionWrapper):
        def __init__(self):
            super().__init__(gym.make("Pendulum-v1"))
            self.action_space = gym.spaces.Box(0.0, 2.0, (1,), np.float32)

        def action(self, action):
            return action - 1.0

    with pytest.raises(ValueError, match="does not map onto itself"):
        symrl.Agent(Shifted, pendulum_mirror())


class Compass(gym.Env):
    """A 3x3 image with one lit edge cell; the right action names its direction
    (east, south, west, north). Symmetric under C4: turning the image turns the answer."""

    observation_space = gym.spaces.Box(0.0, 1.0, (3, 3, 1), np.float32)
    action_space = gym.spaces.Discrete(4)
    CELLS = [(1, 2), (2, 1), (1, 0), (0, 1)]  # east, south, west, north as (row, col)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.goal = int(self.np_random.integers(4))
        image = np.zeros((3, 3, 1), np.float32)
        image[self.CELLS[self.goal]] = 1.0
        return image, {}

    def step(self, action):
        return np.zeros((3, 3, 1), np.float32), float(action == self.goal), True, False, {}


def test_a_c4_ensemble_on_images_is_equivariant():
    # The quarter turn counter-clockwise: east -> north, south -> east, west -> south, north -> west.
    sym = symrl.Symmetry("C4", image=(3, 3, 1), action=[3, 0, 1, 2])
    agent = symrl.Agent(Compass, sym, "ensemble", total_steps=1024, seed=0)
    agent.train()
    rng = np.random.default_rng(0)
    for _ in range(20):
        image = rng.random((3, 3, 1), dtype=np.float32)
        assert agent.act(np.rot90(image)) == sym.transform_action(agent.act(image), 1)
