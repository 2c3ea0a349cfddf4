"""Tiny training runs shared by the ``rcdpr-train`` / ``rcdpr-eval`` tests (session scope).

Tests that change a run folder work on a copy (``shutil.copytree``); these fixtures'
folders are only read. Helpers live in ``train_cli_testlib.py`` beside this file.
"""

from __future__ import annotations

import signal
import subprocess
import time
from pathlib import Path

import pytest

from tests.train.train_cli_testlib import (
    INTERRUPT_TARGET,
    REPO,
    SHARED_STEPS,
    SINGLE_STEPS,
    TIMEOUT_S,
    Run,
    assert_ok,
    cli_command,
    cli_env,
    describe,
    run_cli,
    tiny_demo,
)


@pytest.fixture(scope="session")
def shared_run(tmp_path_factory: pytest.TempPathFactory) -> Run:
    """``demo`` (shared policy, balance, 8 drones) for 1024 slots, a checkpoint every 256."""
    run_dir = tmp_path_factory.mktemp("shared") / "shared-run"
    result = run_cli(*tiny_demo(run_dir, SHARED_STEPS))
    assert_ok(result)
    return Run(run_dir, result)


@pytest.fixture(scope="session")
def single_run(tmp_path_factory: pytest.TempPathFactory) -> Run:
    """``balance_single`` on 4 drones (one team policy), 2 envs, with one evaluation."""
    run_dir = tmp_path_factory.mktemp("single") / "single-run"
    result = run_cli(
        "train",
        "--config",
        "balance_single",
        "--run-dir",
        run_dir,
        "--no-progress",
        "-o",
        f"total_timesteps={SINGLE_STEPS}",
        "-o",
        "n_envs=2",
        "-o",
        "vec_env=dummy",
        "-o",
        "ppo.n_steps=64",
        "-o",
        "ppo.batch_size=64",
        "-o",
        "ppo.n_epochs=2",
        "-o",
        "ppo.learning_rate=1e-4",  # YAML 1.1 would read this as a string
        "-o",
        "env.num_drones=4",
        "-o",
        "checkpoint_every=128",
        "-o",
        "eval_episodes=1",
        "-o",
        f"eval_every={SINGLE_STEPS}",
        "-o",
        "eval_baselines=[fixed-frame]",
        "-o",
        "normalize_obs=true",  # off in the shipped configs; on here, so that its files are tested
    )
    assert_ok(result)
    return Run(run_dir, result)


def _progress_rows(run_dir: Path) -> int:
    path = run_dir / "tb" / "progress.csv"
    return max(len(path.read_text().splitlines()) - 1, 0) if path.is_file() else 0


@pytest.fixture(scope="session")
def interrupted_run(tmp_path_factory: pytest.TempPathFactory) -> Run:
    """``demo`` aiming at 4096 slots, interrupted (SIGINT, i.e. Ctrl-C) once its first
    checkpoint and first progress.csv row exist."""
    run_dir = tmp_path_factory.mktemp("interrupted") / "interrupted-run"
    command = cli_command(*tiny_demo(run_dir, INTERRUPT_TARGET))
    proc = subprocess.Popen(
        command,
        cwd=REPO,
        env=cli_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        # A shell without job control starts background jobs with SIGINT ignored, and
        # Python then never raises KeyboardInterrupt: give the child the default handler.
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.monotonic() + TIMEOUT_S
    try:
        while not ((run_dir / "checkpoints" / "latest.json").is_file() and _progress_rows(run_dir)):
            if proc.poll() is not None:
                out, err = proc.communicate()
                pytest.fail(
                    "the run ended before it could be interrupted:\n"
                    + describe(subprocess.CompletedProcess(command, proc.returncode, out, err))
                )
            if time.monotonic() > deadline:
                pytest.fail("no checkpoint appeared in time")
            time.sleep(0.02)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=TIMEOUT_S)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return Run(run_dir, subprocess.CompletedProcess(command, proc.returncode, out, err))
