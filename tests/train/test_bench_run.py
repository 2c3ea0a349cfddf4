"""A tiny ``rcdpr-bench`` run end to end: two training seeds of a few thousand drone steps,
one evaluation episode per policy, stopped by SIGINT during the evaluation, then the same
command again, which reuses what finished (run folders and cached episodes)."""

from __future__ import annotations

import hashlib
import json
import signal
import subprocess
import time
from pathlib import Path

import pytest

from rcdpr_agents.baselines import baselines_for
from tests.train.train_cli_testlib import (
    REPO,
    TIMEOUT_S,
    assert_ok,
    cli_command,
    cli_env,
    describe,
    run_in_repo,
    snapshot,
)

pytestmark = pytest.mark.cli
pytest.importorskip("rliable")  # the bench extra: not in the RLlib venv

SEEDS = (100000, 100001)  # one env per run, so neighbours do not share env seeds
TINY_BENCH = (
    "-o",
    "n_envs=1",
    "-o",
    "vec_env=dummy",
    "-o",
    "total_timesteps=2048",  # drone slots: 256 env steps of 8 drones
    "-o",
    "checkpoint_every=1024",
    "-o",
    "ppo.n_steps=64",
    "-o",
    "ppo.batch_size=128",
    "-o",
    "ppo.n_epochs=1",
)


def _command(tmp_path: Path) -> list[str]:
    return cli_command(
        "bench",
        "demo",
        "--train-seeds",
        ",".join(map(str, SEEDS)),
        "--eval-seeds",
        "1000-1000",
        "--runs",
        tmp_path / "runs",
        "--out",
        tmp_path / "out",
        "--bootstrap-reps",
        200,
        "--ship",
        tmp_path / "ship",
        "--no-progress",
        *TINY_BENCH,
    )


def _episode_caches(out: Path) -> list[Path]:
    return sorted(p for p in (out / "cache").glob("*.json") if not p.name.startswith("train-"))


def _interrupt_during_evaluation(tmp_path: Path) -> subprocess.CompletedProcess:
    """Start the bench and send SIGINT once its first policy's episodes are cached."""
    command = _command(tmp_path)
    proc = subprocess.Popen(
        command, cwd=REPO, env=cli_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    deadline = time.monotonic() + TIMEOUT_S
    try:
        while not _episode_caches(tmp_path / "out"):
            if proc.poll() is not None or time.monotonic() > deadline:
                out, err = proc.communicate()
                pytest.fail(
                    describe(subprocess.CompletedProcess(command, proc.returncode, out, err))
                )
            time.sleep(0.05)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=TIMEOUT_S)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return subprocess.CompletedProcess(command, proc.returncode, out, err)


def test_tiny_benchmark_stops_and_resumes(tmp_path: Path) -> None:
    out, runs = tmp_path / "out", tmp_path / "runs"
    stopped = _interrupt_during_evaluation(tmp_path)
    assert stopped.returncode == 130, describe(stopped)
    assert "interrupted" in stopped.stderr and "same command" in stopped.stderr
    assert not (out / "benchmark.json").exists()
    kept = {p.name: p.stat().st_mtime_ns for p in _episode_caches(out)}
    folders = {seed: runs / f"demo-seed{seed}" for seed in SEEDS}
    trained = {seed: snapshot(folder / "checkpoints") for seed, folder in folders.items()}
    assert all(trained.values())  # both seeds trained before the evaluation began

    result = run_in_repo(_command(tmp_path))
    assert_ok(result)
    for name, mtime in kept.items():  # reused, not evaluated again
        assert (out / "cache" / name).stat().st_mtime_ns == mtime
    for seed, folder in folders.items():  # reused, not trained again
        assert snapshot(folder / "checkpoints") == trained[seed]

    data = json.loads((out / "benchmark.json").read_text())
    entry = data["recipes"]["demo"]
    assert entry["task"] == "balance" and entry["training_seeds"] == list(SEEDS)
    assert entry["eval_seeds"] == [1000, 1000]
    assert entry["cost"]["column"] == "tension_balance_cost"
    for seed in SEEDS:
        s = entry["seeds"][str(seed)]
        assert Path(s["run_dir"]) == folders[seed]
        assert s["train_wall_s"] > 0 and s["train_wall_from"] == "bench"
        shipped = Path(s["shipped"])
        assert shipped == tmp_path / "ship" / f"demo-seed{seed}"
        assert {p.name for p in shipped.iterdir()} == {
            "config.yaml",
            "model.zip",
            "obs_norm.npz",
            "progress.csv",
        }
        assert hashlib.sha256((shipped / "model.zip").read_bytes()).hexdigest() == s["model_sha256"]
        (episode,) = s["episodes"]
        assert episode["seed"] == 1000 and episode["termination"]
    baselines = baselines_for("balance")
    assert "open-loop" in baselines and list(entry["baselines"]) == list(baselines)
    assert list(entry["aggregates"]) == ["demo", *baselines]
    assert entry["aggregates"]["demo"]["runs"] == 2
    for agg in entry["aggregates"].values():
        for key in ("episode_reward", "cost"):
            lo, hi = agg[key]["ci"]
            assert lo <= agg[key]["value"] <= hi
    assert set(entry["probability_of_improvement"]) == set(baselines)
    for pair in entry["probability_of_improvement"].values():
        assert 0.0 <= pair["episode_reward"]["value"] <= 1.0
    assert len(_episode_caches(out)) == len(SEEDS) + len(baselines)
    assert (out / "profile_demo.png").read_bytes()[:4] == b"\x89PNG"
    markdown = (out / "benchmark.md").read_text()
    assert "**`demo`** on `balance`" in markdown and "| open-loop |" in markdown
    assert "P(demo better): reward" in result.stdout
