"""The Gaussian ensemble against the baseline on Gymnasium's Swimmer-v5 or Ant-v5, under
the robot's left-right mirror, over several seeds; resumable.

    nice -n 10 python symrl-py/benchmarks/locomotion.py --env Swimmer-v5 --steps 300000 --seeds 5 --out runs/swimmer-study

The mirrors are the reflection y -> -y: Ant's from examples/ant_mirrors.py; the swimmer's
(a planar chain of three links, forward +x) negates the sideways slide, the heading and
both joints, their velocities and both torques.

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
import symrl.mujoco as names_of

sys.path.insert(0, os.path.join(os.path.dirname(__file__), os.pardir, "examples"))
from ant_mirrors import ant_symmetry  # noqa: E402

# PPO for locomotion: CleanRL's ppo_continuous_action learning rate (3e-4, here divided
# by ten over the run), observation normalisation and discount (0.99) for the ant; for the
# swimmer the discount of RL Baselines3 Zoo's tuned PPO (0.9999); the rest is symrl's
# Gaussian default (8 environments, 2048-step rollouts, 10 epochs of 256-sample batches,
# normalised rewards).
DISCOUNT = {"Swimmer-v5": 0.9999, "Ant-v5": 0.99}
AGENTS = ("baseline", "ensemble")


def ppo(env_id: str, steps: int) -> dict:
    lr = {"base": 3e-4, "decay_rate": 0.1, "decay_steps": float(steps)}
    discount = {"base": DISCOUNT[env_id], "decay_rate": 1.0, "decay_solved": 1.0}
    return {"normalize_observations": True, "discount": discount, "actor_lr": lr, "critic_lr": lr}


def swimmer_mirror(env: gym.Env) -> symrl.Symmetry:
    """The swimmer's left-right mirror, from its joints' names."""
    joints = ["slider2", "free_body_rot", "motor?_rot"]  # y, heading, the two joints
    on_joints = [f"q*:{j}" for j in joints]
    return symrl.Symmetry.generated(
        observation=[symrl.table_from_names(names_of.observation_names(env), negate=on_joints)],
        action=[symrl.table_from_names(names_of.action_names(env), negate=["motor?_rot"])],
        state=[symrl.table_from_names(names_of.state_names(env), negate=on_joints)],
        names=["left_right"],
    )


MIRRORS = {"Swimmer-v5": swimmer_mirror, "Ant-v5": lambda env: ant_symmetry(env, ["left_right"])}


def run(env_id: str, kind: str, seed: int, steps: int, run_dir: Path, sym: symrl.Symmetry, save_every: int) -> dict:
    """Trains (or resumes, or reads back) one run and evaluates it."""
    result_file = run_dir / "result.json"
    if result_file.exists():
        result = json.loads(result_file.read_text())
        if (result["env"], result["total_steps"]) != (env_id, steps):
            raise SystemExit(f"{result_file} is a run of {result['env']} for {result['total_steps']} steps: use another --out")
        return result
    seconds_file = run_dir / "train_seconds.json"
    if (run_dir / "checkpoints").exists():
        agent = symrl.Agent.load(run_dir, env_id, log_dir=run_dir, symmetry=sym)
        seconds = json.loads(seconds_file.read_text())["seconds"]
        print(f"{kind} seed {seed}: resumed at {agent.progress['env_steps']:,} steps", flush=True)
    else:
        run_dir.mkdir(parents=True, exist_ok=True)
        agent = symrl.Agent(env_id, sym, kind, total_steps=steps, seed=seed, ppo=ppo(env_id, steps), log_dir=run_dir)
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
        "env": env_id,
        "total_steps": steps,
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
    parser.add_argument("--env", choices=sorted(MIRRORS), default="Swimmer-v5")
    parser.add_argument("--steps", type=int, default=300_000)
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--out", type=Path, default=Path("runs/swimmer-study"))
    parser.add_argument("--save-every", type=int, default=10, help="iterations between checkpoints")
    args = parser.parse_args()
    sym = MIRRORS[args.env](gym.make(args.env))
    report = symrl.check_symmetry(gym.make(args.env), sym, warmup_steps=20, tolerance=1e-5)
    print(f"{args.env}, check_symmetry: {report}", flush=True)
    results = {kind: [] for kind in AGENTS}
    for seed in range(args.seeds):
        for kind in AGENTS:
            r = run(args.env, kind, seed, args.steps, args.out / f"{kind}-seed{seed}", sym, args.save_every)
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
