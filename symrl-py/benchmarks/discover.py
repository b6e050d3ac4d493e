"""discover_symmetries on Gymnasium's environments: the group found, the near misses, the
steps and the time of each.

    python symrl-py/benchmarks/discover.py            # the issue's table
    python symrl-py/benchmarks/discover.py --more     # and Walker2d, Ant, Humanoid

Prints a Markdown table (symrl-py/README.md quotes it).
"""

import argparse
import time

import gymnasium as gym

import symrl

# The environments of the acceptance table and their tolerances.
TABLE = [
    ("CartPole-v1", 1e-6),
    ("Pendulum-v1", 1e-6),
    ("Acrobot-v1", 1e-6),
    ("MountainCar-v0", 1e-6),
    ("InvertedDoublePendulum-v5", 1e-2),
    ("Reacher-v5", 1e-5),
    ("Swimmer-v5", 1e-5),
    ("HalfCheetah-v5", 1e-5),
    ("Hopper-v5", 1e-5),
]
MORE = [("Walker2d-v5", 1e-5), ("Ant-v5", 1e-5), ("Humanoid-v5", 1e-5)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--more", action="store_true", help="also Walker2d, Ant and Humanoid")
    args = parser.parse_args()
    print("| environment | state / observation / action entries | order | near misses | candidates confirmed | steps | seconds |")
    print("|---|---|---|---|---|---|---|")
    for name, tolerance in TABLE + (MORE if args.more else []):
        env = gym.make(name)
        started = time.perf_counter()
        found = symrl.discover_symmetries(env, tolerance=tolerance)
        seconds = time.perf_counter() - started
        s = found.summary
        space = env.action_space
        actions = space.n if hasattr(space, "n") else space.shape[0]
        print(
            f"| {name} | {s['state_len']} / {s['observation_len']} / {actions} | {found.exact.order} | "
            f"{len(found.approximate)} | {s['confirmed']} | {s['steps']} | {seconds:.2f} |"
        )


if __name__ == "__main__":
    main()
