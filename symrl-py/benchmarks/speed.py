"""Speed of symrl from Python: vectorised environment steps and training throughput.

    python symrl-py/benchmarks/speed.py            # both parts
    python symrl-py/benchmarks/speed.py --steps    # environment steps only

Prints Markdown tables (docs/benchmarks.md quotes them).
"""

import argparse
import time

import gymnasium as gym
import numpy as np

import symrl

SECONDS = 2.0


def rate(step, batch: int) -> float:
    """Environment steps per second of ``step()`` (one call steps ``batch`` environments)."""
    step()
    calls, start = 0, time.perf_counter()
    while time.perf_counter() - start < SECONDS:
        for _ in range(20):
            step()
        calls += 20
    return calls * batch / (time.perf_counter() - start)


def symrl_cartpole(n: int) -> float:
    vec = symrl.CartPoleVec(n, seed=0)
    vec.reset()
    rng = np.random.default_rng(0)
    return rate(lambda: vec.step(rng.integers(0, 2, n)), n)


def symrl_uav(n: int) -> float:
    vec = symrl.UavCppVec(n, seed=0)
    vec.reset()
    rng = np.random.default_rng(0)

    def step():
        # A random allowed action per environment.
        masks = vec.action_masks()
        vec.step(np.argmax(masks * rng.random(masks.shape), axis=1))

    return rate(step, n)


def gymnasium_cartpole(n: int) -> float:
    vec = gym.vector.SyncVectorEnv([lambda: gym.make("CartPole-v1") for _ in range(n)])
    vec.reset(seed=0)
    rng = np.random.default_rng(0)
    return rate(lambda: vec.step(rng.integers(0, 2, n)), n)


def steps_table() -> None:
    print("| environments | symrl CartPoleVec | Gymnasium SyncVectorEnv(CartPole-v1) | symrl UavCppVec |")
    print("|---|---|---|---|")
    for n in (1, 16, 64):
        print(f"| {n} | {symrl_cartpole(n):,.0f} | {gymnasium_cartpole(n):,.0f} | {symrl_uav(n):,.0f} |")


def training_table() -> None:
    mirror = symrl.Symmetry("Mirror", observation=([0, 1, 2, 3], [-1] * 4), action=[1, 0])
    print("| agent | environment | env steps | train s | env steps/s | mean return (20 greedy episodes) |")
    print("|---|---|---|---|---|---|")
    for env in ("CartPole-v1", "symrl/CartPole-v1"):
        for kind in ("baseline", "ensemble"):
            agent = symrl.Agent(env, mirror, kind, total_steps=150_000, seed=1)
            start = time.perf_counter()
            agent.train()
            seconds = time.perf_counter() - start
            steps = agent.progress["env_steps"]
            result = agent.evaluate(episodes=20)["mean_return"]
            print(f"| {kind} | {env} | {steps:,} | {seconds:.1f} | {steps / seconds:,.0f} | {result:.1f} |")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", action="store_true", help="only the environment steps")
    parser.add_argument("--training", action="store_true", help="only the training throughput")
    args = parser.parse_args()
    if not args.training:
        steps_table()
    if not args.steps:
        print()
        training_table()
