"""An agent's training curves: `metrics.jsonl` and a TensorBoard event file, one curve
across a resumed run."""

import json

import pytest

import symrl

EVENT_FILE_PREFIX = "events.out.tfevents"
# Iterations of 256 steps.
TINY_PPO = {"num_envs": 2, "rollout_steps": 256, "batch_size": 64}


def logged_steps(log_dir):
    with open(log_dir / "metrics.jsonl") as f:
        return [json.loads(line)["env_steps"] for line in f]


def test_a_resumed_run_continues_one_curve_in_both_logs(tmp_path, cartpole_mirror):
    run_dir, log_dir = tmp_path / "run", tmp_path / "logs"
    first = symrl.Agent(
        "CartPole-v1", cartpole_mirror, total_steps=6 * 256, seed=2, ppo=TINY_PPO, log_dir=log_dir
    )
    first.train(iterations=2)
    first.save(run_dir)
    # Logged after the checkpoint: the resumed run drops it and logs its step again.
    first.train(iterations=1)
    assert logged_steps(log_dir) == [256, 512, 768]
    resumed = symrl.Agent.load(run_dir, "CartPole-v1", log_dir=log_dir)
    reports = resumed.train()
    assert [r["env_steps"] for r in reports] == [768, 1024, 1280, 1536]
    steps = logged_steps(log_dir)
    assert steps == [256 * i for i in range(1, 7)]
    assert all(a < b for a, b in zip(steps, steps[1:]))
    events = [p for p in log_dir.iterdir() if p.name.startswith(EVENT_FILE_PREFIX)]
    assert len(events) == 1 and events[0].stat().st_size > 0, events
    accumulator = pytest.importorskip(
        "tensorboard.backend.event_processing.event_accumulator",
        reason="tensorboard is not installed: the event file's scalars were not read back",
    )
    board = accumulator.EventAccumulator(str(events[0]))
    board.Reload()
    for tag in ("charts/SPS", "losses/approx_kl"):
        assert [e.step for e in board.Scalars(tag)] == steps, tag


def test_a_damaged_log_is_repaired_on_resume_with_a_warning_that_says_what_was_dropped(
    tmp_path, cartpole_mirror
):
    run_dir, log_dir = tmp_path / "run", tmp_path / "logs"
    first = symrl.Agent(
        "CartPole-v1", cartpole_mirror, total_steps=4 * 256, seed=2, ppo=TINY_PPO, log_dir=log_dir
    )
    first.train(iterations=2)
    first.save(run_dir)
    with open(log_dir / "metrics.jsonl", "a") as f:
        f.write("garbage\n")
    with pytest.warns(RuntimeWarning, match=r"metrics\.jsonl: line 3 .*dropped") as caught:
        resumed = symrl.Agent.load(run_dir, "CartPole-v1", log_dir=log_dir)
    assert len([w for w in caught if "metrics.jsonl" in str(w.message)]) == 1, [
        str(w.message) for w in caught
    ]
    resumed.train()
    assert logged_steps(log_dir) == [256 * i for i in range(1, 5)]


def test_an_intact_log_resumes_without_a_warning(tmp_path, cartpole_mirror, recwarn):
    run_dir, log_dir = tmp_path / "run", tmp_path / "logs"
    first = symrl.Agent(
        "CartPole-v1", cartpole_mirror, total_steps=4 * 256, seed=2, ppo=TINY_PPO, log_dir=log_dir
    )
    first.train(iterations=2)
    first.save(run_dir)
    symrl.Agent.load(run_dir, "CartPole-v1", log_dir=log_dir).train()
    assert not [w for w in recwarn if issubclass(w.category, RuntimeWarning)], [
        str(w.message) for w in recwarn
    ]


def test_without_log_dir_an_agent_writes_no_logs(tmp_path, cartpole_mirror, monkeypatch):
    monkeypatch.chdir(tmp_path)
    agent = symrl.Agent("CartPole-v1", cartpole_mirror, total_steps=256, ppo=TINY_PPO)
    agent.train()
    agent.save(tmp_path / "run")
    symrl.Agent.load(tmp_path / "run", "CartPole-v1").train(iterations=0)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]
