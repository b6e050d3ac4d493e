"""The Gaussian ensemble against the baseline on Gymnasium's InvertedDoublePendulum-v5,
with the mirror given as tables, over several seeds.

    python symrl-py/benchmarks/double_pendulum.py --steps 100000 --seeds 3

Prints a Markdown table (docs/benchmarks.md and symrl-py/README.md quote it).
"""

import argparse
import statistics
import time

import gymnasium as gym

import symrl

SIGNS = [-1, -1, -1, 1, 1, -1, -1, -1, -1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=100_000)
    parser.add_argument("--seeds", type=int, default=3)
    args = parser.parse_args()
    mirror = symrl.Symmetry("Mirror", observation=(list(range(9)), SIGNS), action=([0], [-1]))
    state = mirror.with_observation((list(range(6)), [-1] * 6))
    report = symrl.check_symmetry(gym.make("InvertedDoublePendulum-v5"), mirror, state_symmetry=state, tolerance=1e-5)
    print(f"check_symmetry: {report}")
    print("| agent | seed | env steps | train s | mean return (20 greedy episodes) |")
    print("|---|---|---|---|---|")
    means = {}
    for kind in ("baseline", "ensemble"):
        for seed in range(args.seeds):
            agent = symrl.Agent(
                "InvertedDoublePendulum-v5",
                mirror,
                kind,
                total_steps=args.steps,
                seed=seed,
                ppo={"normalize_observations": True},
            )
            start = time.perf_counter()
            agent.train()
            seconds = time.perf_counter() - start
            result = agent.evaluate(episodes=20)["mean_return"]
            means.setdefault(kind, []).append(result)
            print(f"| {kind} | {seed} | {agent.progress['env_steps']:,} | {seconds:.1f} | {result:.1f} |", flush=True)
    for kind, values in means.items():
        print(f"{kind}: mean {statistics.mean(values):.1f} over {len(values)} seeds, min {min(values):.1f}, max {max(values):.1f}")


if __name__ == "__main__":
    main()
