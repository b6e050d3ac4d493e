"""Groups generated from tables: the closure, its checks, any action size, training,
checkpoints, JSON, tables from names and rsl_rl's augmentation."""

import json

import gymnasium as gym
import numpy as np
import pytest

import symrl


def gather(perm, negated=()):
    return (list(perm), [-1.0 if i in negated else 1.0 for i in range(len(perm))])


# A quadruped's two mirrors (K4 = C2 x C2). Observation: four leg heights (front-left,
# front-right, hind-left, hind-right), a lateral and a longitudinal velocity. Action: two
# joints per leg in the same leg order, a lateral and a longitudinal body force.
OBS_LR = gather([1, 0, 3, 2, 4, 5], negated={4})
OBS_FB = gather([2, 3, 0, 1, 4, 5], negated={5})
ACT_LR = gather([1, 0, 3, 2, 5, 4, 7, 6, 8, 9], negated={8})
ACT_FB = gather([2, 3, 0, 1, 6, 7, 4, 5, 8, 9], negated={9})


def quadruped_symmetry():
    return symrl.Symmetry.generated(
        observation=[OBS_LR, OBS_FB], action=[ACT_LR, ACT_FB], names=["left_right", "front_back"]
    )


class Quadruped(gym.Env):
    """A toy quadruped whose dynamics commute with both mirrors: each leg's height follows
    its first joint, the velocities follow the body forces; the reward is invariant."""

    observation_space = gym.spaces.Box(-np.inf, np.inf, (6,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (10,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.state = self.np_random.uniform(-0.5, 0.5, 6)
        self.t = 0
        return self.state.astype(np.float32), {}

    def step(self, action):
        a = np.clip(np.asarray(action, np.float64), -1.0, 1.0)
        self.state[:4] += 0.1 * a[:4] - 0.05 * a[4:8] ** 2
        self.state[4:] += 0.1 * a[8:]
        self.t += 1
        reward = -float(np.sum(self.state**2))
        return self.state.astype(np.float32), reward, False, self.t >= 20, {}


def test_generated_k4_has_four_named_elements_and_its_products():
    sym = quadruped_symmetry()
    assert sym.group == "generated" and sym.order == 4
    assert sym.generators == ["left_right", "front_back"]
    assert sym.elements == ["e", "left_right", "front_back", "left_right*front_back"]
    both = sym.elements.index("left_right*front_back")
    assert sym.compose("left_right", "front_back") == both
    assert all(sym.inverse(g) == g for g in range(4))
    obs = np.arange(6.0)
    # left_right*front_back applies front_back first.
    twice = sym.transform_observation(sym.transform_observation(obs, "front_back"), "left_right")
    np.testing.assert_array_equal(sym.transform_observation(obs, both), twice)


def test_the_k4_ensemble_trains_on_a_python_quadruped_and_acts_equivariantly():
    sym = quadruped_symmetry()
    agent = symrl.Agent(Quadruped, sym, "ensemble", total_steps=2048, seed=2, ppo={"num_envs": 4})
    reports = agent.train()
    assert reports[-1]["env_steps"] == 2048 and np.isfinite(reports[-1]["actor_loss"])
    rng = np.random.default_rng(0)
    for _ in range(10):
        obs = rng.normal(size=6).astype(np.float32)
        action = agent.act(obs)
        assert action.shape == (10,)
        for g in range(4):
            moved = agent.act(sym.transform_observation(obs, g))
            np.testing.assert_allclose(moved, sym.transform_action(action, g), atol=1e-5)


class Sized(gym.Env):
    """An environment of any observation and action size whose reward rewards matching
    the action to the observation's sign pattern (invariant under entry swaps paired with
    action swaps)."""

    def __init__(self, obs_size, action_space):
        self.observation_space = gym.spaces.Box(-1.0, 1.0, (obs_size,), np.float32)
        self.action_space = action_space

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        self.obs = self.np_random.uniform(-1, 1, self.observation_space.shape).astype(np.float32)
        return self.obs, {}

    def step(self, action):
        self.t += 1
        self.obs = np.roll(self.obs, 1)
        return self.obs, float(np.mean(action)) if np.ndim(action) else 0.0, False, self.t >= 8, {}


def mirror_of(n):
    """The reversal of n entries."""
    return list(reversed(range(n)))


def test_a_17_entry_box_trains_under_a_generated_mirror():
    n_obs, n_act = 348, 17
    sym = symrl.Symmetry.generated(
        observation=[gather(mirror_of(n_obs))], action=[gather(mirror_of(n_act), negated={8})]
    )
    space = gym.spaces.Box(-0.4, 0.4, (n_act,), np.float32)
    ppo = {"num_envs": 2, "rollout_steps": 256, "batch_size": 64}
    agent = symrl.Agent(lambda: Sized(n_obs, space), sym, "ens-reg", total_steps=256, seed=1, ppo=ppo)
    (report,) = agent.train()
    assert report["env_steps"] == 256
    obs = np.random.default_rng(1).normal(size=n_obs).astype(np.float32)
    moved = agent.act(sym.transform_observation(obs, 1))
    np.testing.assert_allclose(moved, sym.transform_action(agent.act(obs), 1), atol=1e-5)


def test_300_discrete_actions_train_under_a_generated_group():
    # Sym(3) acting on three blocks of 100 actions, generated by two swaps.
    def swap_blocks(i, j):
        order = [0, 1, 2]
        order[i], order[j] = order[j], order[i]
        return [order[a // 100] * 100 + a % 100 for a in range(300)]

    sym = symrl.Symmetry.generated(
        observation=[gather([1, 0, 2]), gather([0, 2, 1])],
        action=[swap_blocks(0, 1), swap_blocks(1, 2)],
    )
    assert sym.order == 6 and sym.action_size == 300
    agent = symrl.Agent(
        lambda: Sized(3, gym.spaces.Discrete(300)),
        sym,
        "ensemble",
        total_steps=256,
        seed=0,
        ppo={"num_envs": 2, "rollout_steps": 256, "batch_size": 64},
    )
    (report,) = agent.train()
    assert report["env_steps"] == 256
    obs = np.array([0.3, -0.7, 0.1], np.float32)
    for g in range(6):
        assert agent.act(sym.transform_observation(obs, g)) == sym.transform_action(agent.act(obs), g)


@pytest.mark.parametrize(
    ("observation", "action", "message"),
    [
        # A mirror on observations, a quarter turn on the actions.
        ([gather([1, 0])], [([1, 0], [1, -1])], r"g0\^2 = e holds for the observation tables but not for the action"),
        # Commuting swaps of disjoint pairs on observations, non-commuting swaps on actions.
        (
            [gather([1, 0, 2, 3]), gather([0, 1, 3, 2])],
            [[1, 0, 2], [0, 2, 1]],
            r"g1\*g0 = g0\*g1 holds for the observation tables but not for the action",
        ),
        ([gather([1, 0])], [[1, 0], [0, 1]], "the action has 2 generator table"),
        ([gather([1, 0])], [[0, 0]], "not a permutation"),
        ([], [], "at least one generator"),
    ],
)
def test_tables_that_are_not_one_group_are_refused_naming_the_relation(observation, action, message):
    with pytest.raises(ValueError, match=message):
        symrl.Symmetry.generated(observation=observation, action=action)


def test_state_tables_must_keep_the_relations_and_give_a_state_symmetry():
    with pytest.raises(ValueError, match="not for the state tables"):
        # A three-cycle on the state for the mirror of the observation.
        symrl.Symmetry.generated(observation=[gather([1, 0])], action=[[1, 0]], state=[gather([1, 2, 0])])
    sym = symrl.Symmetry.generated(
        observation=[gather([1, 0])], action=[[1, 0]], state=[gather([1, 0, 2], negated={2})]
    )
    assert sym.state_size == 3
    state = sym.state_symmetry
    assert state.order == 2 and state.observation_size == 3
    np.testing.assert_array_equal(state.transform_observation(np.array([1.0, 2.0, 3.0]), 1), [2.0, 1.0, -3.0])
    np.testing.assert_array_equal(sym.transform_state(np.array([1.0, 2.0, 3.0]), 1), [2.0, 1.0, -3.0])
    assert quadruped_symmetry().state_symmetry is None


def test_named_groups_take_numpy_tables_and_state_tables():
    sym = symrl.Symmetry(
        "Mirror",
        observation=(np.array([0, 1, 2, 3]), np.array([-1.0, -1, -1, -1])),
        action=np.array([1, 0]),
        state=(np.arange(4), -np.ones(4)),
    )
    assert sym.order == 2 and sym.state_symmetry.observation_size == 4
    with pytest.raises(ValueError, match="entry 1 is -1"):
        symrl.Symmetry("Mirror", observation=([0, -1], [1, 1]), action=[0, 1])


def test_json_round_trips_and_bad_files_are_refused():
    sym = quadruped_symmetry()
    text = sym.to_json()
    assert json.loads(text)["format"] == "symrl.symmetry.v1"
    again = symrl.Symmetry.from_json(text)
    assert again == sym and again.elements == sym.elements
    named = symrl.Symmetry("C4", observation=([1, 2, 3, 0], [1, 1, 1, 1]), action=[1, 2, 3, 0])
    assert symrl.Symmetry.from_json(named.to_json()) == named
    data = json.loads(text)
    del data["format"]
    with pytest.raises(ValueError, match="lacks \"format\""):
        symrl.Symmetry.from_json(json.dumps(data))
    data = json.loads(text)
    data["extra"] = 1
    with pytest.raises(ValueError, match="unknown field `extra`"):
        symrl.Symmetry.from_json(json.dumps(data))
    data = json.loads(text)
    data["action"]["box"][0][1][0] = 0.5
    with pytest.raises(ValueError, match="must be 1 or -1"):
        symrl.Symmetry.from_json(json.dumps(data))
    with pytest.raises(ValueError, match="not a symmetry's JSON"):
        symrl.Symmetry.from_json("{")


def without_timing(reports):
    return [{k: v for k, v in r.items() if k != "seconds"} for r in reports]


def test_a_generated_group_checkpoint_resumes_exactly_and_refuses_other_tables(tmp_path):
    sym = quadruped_symmetry()
    config = dict(total_steps=4 * 512, seed=4, ppo={"num_envs": 2})
    straight = symrl.Agent(Quadruped, sym, "ens-reg", **config)
    straight.train(iterations=2)
    straight.save(tmp_path)
    rest = straight.train()
    resumed = symrl.Agent.load(tmp_path, Quadruped, symmetry=quadruped_symmetry())
    assert resumed.symmetry == sym
    assert without_timing(resumed.train()) == without_timing(rest)
    other = symrl.Symmetry.generated(observation=[OBS_FB, OBS_LR], action=[ACT_FB, ACT_LR])
    with pytest.raises(ValueError, match="trained under another symmetry"):
        symrl.Agent.load(tmp_path, Quadruped, symmetry=other)


def test_tables_from_names_build_a_mirror_and_refuse_unmatched_rules():
    names = ["torso_z", "torso_y", "left_hip_y", "right_hip_y", "left_knee", "right_knee"]
    table = symrl.table_from_names(names, swap=[("left", "right")], negate=["*_y"])
    assert table == ([0, 1, 3, 2, 5, 4], [1.0, -1.0, -1.0, -1.0, 1.0, 1.0])
    with pytest.raises(ValueError, match="no partner"):
        symrl.table_from_names(["left_hip"], swap=[("left", "right")])
    with pytest.raises(ValueError, match="matches no name"):
        symrl.table_from_names(names, swap=[("front", "hind")])
    with pytest.raises(ValueError, match="matches no name"):
        symrl.table_from_names(names, negate=["*_x"])
    with pytest.raises(ValueError, match="given twice"):
        symrl.table_from_names(["a", "a"])


def test_rsl_rl_augmentation_follows_rsl_rl_contract():
    torch = pytest.importorskip("torch", reason="torch is not installed: rsl_rl's augmentation is not tested")
    sym = quadruped_symmetry()
    augment = sym.rsl_rl_augmentation()
    obs = torch.randn(5, 6)
    actions = torch.randn(5, 10)
    obs_aug, actions_aug = augment(obs=obs, actions=actions, env=None, obs_type="policy")
    assert obs_aug.shape == (20, 6) and actions_aug.shape == (20, 10)
    for g in range(4):
        block = slice(5 * g, 5 * (g + 1))
        want_obs = np.stack([sym.transform_observation(o, g) for o in obs.numpy()])
        want_act = np.stack([sym.transform_action(a, g) for a in actions.numpy()])
        np.testing.assert_allclose(obs_aug[block].numpy(), want_obs, rtol=1e-6)
        np.testing.assert_allclose(actions_aug[block].numpy(), want_act, rtol=1e-6)
    torch.testing.assert_close(obs_aug[:5], obs)  # identity first
    assert augment(obs=None, actions=actions, env=None)[0] is None
    assert augment(obs=obs, actions=None, env=None)[1] is None
    with pytest.raises(ValueError, match="6\\]"):
        augment(obs=torch.zeros(2, 5), actions=None, env=None)
    discrete = symrl.Symmetry.generated(observation=[gather([1, 0])], action=[[1, 0, 2]])
    _, moved = discrete.rsl_rl_augmentation()(obs=None, actions=torch.tensor([[0], [2]]), env=None)
    assert moved.tolist() == [[0], [2], [1], [2]]
