"""Tiny training runs shared by the ``rcdpr-train`` / ``rcdpr-eval`` tests (session scope).

Tests that change a run folder work on a copy (``shutil.copytree``); these fixtures'
folders are only read. Helpers live in ``train_cli_testlib.py`` beside this file.
"""

from __future__ import annotations

import signal

import pytest

from tests.train.train_cli_testlib import (
    SHARED_STEPS,
    SINGLE_STEPS,
    Run,
    assert_ok,
    interrupt_run,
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


@pytest.fixture(scope="session")
def interrupted_run(tmp_path_factory: pytest.TempPathFactory) -> Run:
    """A tiny ``demo`` run stopped by SIGINT (Ctrl-C) after its first checkpoint."""
    return interrupt_run(tmp_path_factory.mktemp("interrupted") / "interrupted-run", signal.SIGINT)
