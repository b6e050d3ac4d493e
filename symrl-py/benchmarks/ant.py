"""The Gaussian ensemble against the baseline on Gymnasium's Ant-v5, under the ant's
left-right mirror (examples/ant_mirrors.py), over several seeds; resumable.

    nice -n 10 python symrl-py/benchmarks/ant.py --steps 300000 --seeds 3 --out runs/ant-study

Each run lives in ``OUT/<agent>-seed<k>/``: a checkpoint every ``--save-every``
iterations (an interrupted study resumes there, exactly), its training curves
(``metrics.jsonl``, TensorBoard) and, once done, ``result.json``, which a later call reuses
instead of training again. Prints a Markdown table of the greedy returns (symrl-py/README.md
quotes it).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

import gymnasium as gym

import symrl

sys.path.insert(0, os.path.join(os.path.dirname(__file__), os.pardir, "examples"))
from ant_mirrors import ant_symmetry  # noqa: E402

# PPO for locomotion: CleanRL's ppo_continuous_action horizon (discount 0.99), learning
# rate (3e-4, here divided by ten over the run) and observation normalisation; the rest is
# symrl's Gaussian default (8 environments, 2048-step rollouts, 10 epochs of 256-sample
# batches, normalised rewards).
def ppo(steps: int) -> dict:
    lr = {"base": 3e-4, "decay_rate": 0.1, "decay_steps": float(steps)}
    discount = {"base": 0.99, "decay_rate": 1.0, "decay_solved": 1.0}
    return {"normalize_observations": True, "discount": discount, "actor_lr": lr, "critic_lr": lr}


AGENTS = ("baseline", "ensemble")


def make_ant() -> gym.Env:
    return gym.make("Ant-v5")


def run(kind: str, seed: int, steps: int, run_dir: Path, sym: symrl.Symmetry, save_every: int) -> dict:
    """Trains (or resumes, or reads back) one run and evaluates it."""
    result_file = run_dir / "result.json"
    if result_file.exists():
        return json.loads(result_file.read_text())
    seconds_file = run_dir / "train_seconds.json"
    if (run_dir / "checkpoints").exists():
        agent = symrl.Agent.load(run_dir, make_ant, log_dir=run_dir, symmetry=sym)
        seconds = json.loads(seconds_file.read_text())["seconds"]
        print(f"{kind} seed {seed}: resumed at {agent.progress['env_steps']:,} steps", flush=True)
    else:
        run_dir.mkdir(parents=True, exist_ok=True)
        agent = symrl.Agent(make_ant, sym, kind, total_steps=steps, seed=seed, ppo=ppo(steps), log_dir=run_dir)
        seconds = 0.0
    while True:
        start = time.perf_counter()
        done = len(agent.train(iterations=save_every)) < save_every
        seconds += time.perf_counter() - start
        agent.save(run_dir)
        seconds_file.write_text(json.dumps({"seconds": seconds}))
        if done:
            break
    evaluation = agent.evaluate(episodes=20)
    result = {
        "agent": kind,
        "seed": seed,
        "env_steps": agent.progress["env_steps"],
        "train_seconds": seconds,
        "mean_return": evaluation["mean_return"],
        "mean_length": statistics.mean(evaluation["lengths"]),
    }
    result_file.write_text(json.dumps(result, indent=1))
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=300_000)
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--out", type=Path, default=Path("runs/ant-study"))
    parser.add_argument("--save-every", type=int, default=10, help="iterations between checkpoints")
    args = parser.parse_args()
    sym = ant_symmetry(make_ant(), ["left_right"])
    print(f"check_symmetry: {symrl.check_symmetry(make_ant(), sym, tolerance=1e-5)}", flush=True)
    results = {kind: [] for kind in AGENTS}
    for seed in range(args.seeds):
        for kind in AGENTS:
            r = run(kind, seed, args.steps, args.out / f"{kind}-seed{seed}", sym, args.save_every)
            results[kind].append(r)
            print(
                f"{kind} seed {seed}: {r['mean_return']:.1f} (episodes of {r['mean_length']:.0f} steps), "
                f"{r['train_seconds']:.0f} s of training",
                flush=True,
            )
    seeds = " | ".join(f"seed {s}" for s in range(args.seeds))
    print(f"\n| agent | {seeds} | mean | std | train s (mean) |")
    print("|---|" + "---|" * args.seeds + "---|---|---|")
    for kind, rs in results.items():
        returns = [r["mean_return"] for r in rs]
        spread = statistics.stdev(returns) if len(returns) > 1 else 0.0
        cells = " | ".join(f"{v:,.1f}" for v in returns)
        train = statistics.mean(r["train_seconds"] for r in rs)
        print(f"| {kind} | {cells} | {statistics.mean(returns):,.1f} | {spread:,.1f} | {train:.0f} |")


if __name__ == "__main__":
    main()
