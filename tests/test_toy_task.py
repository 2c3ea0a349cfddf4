"""The task seam: a task defined in the test folder only (``tests/toy``: a scene module
and its YAML), registered, runs through every layer that lists tasks: both env APIs and
their checkers, every baseline that applies, ``rcdpr-eval`` and a tiny ``rcdpr-train``.
Nothing outside the task's module names it."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import gymnasium
import numpy as np
import pytest
import yaml
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test

import rcdpr_env
from rcdpr_agents.base import run_episode
from rcdpr_agents.baselines import BASELINES, baselines_for, make_baseline
from rcdpr_env.envs.core import TransportCore
from rcdpr_env.envs.scenes import task_names
from tests.toy import hover

TASK = hover.NAME


@pytest.fixture(scope="module", autouse=True)
def toy_task() -> Iterator[None]:
    hover.register()
    yield
    hover.unregister()


def test_the_task_is_registered_with_its_own_settings() -> None:
    assert TASK in task_names()
    core = TransportCore(TASK)
    assert core.num_agents == 4 and core.task.reference == {"bob": 0.1, "period": 4.0}
    assert core.task.control_ticks_per_step == 5  # the shared defaults fill the rest


@pytest.mark.filterwarnings("ignore::UserWarning")
def test_both_env_apis_pass_their_checkers() -> None:
    env = gymnasium.make("rcdpr_env/CableTransport-v0", task=TASK)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()
    parallel_api_test(rcdpr_env.parallel_env(TASK, max_episode_steps=30), num_cycles=30)


@pytest.mark.parametrize("name", BASELINES)
def test_every_baseline_that_applies_runs_and_the_others_are_refused(name: str) -> None:
    if name not in baselines_for(TASK):
        with pytest.raises(ValueError, match=TASK):
            make_baseline(name, TASK)
        return
    stats = run_episode(TransportCore(TASK), make_baseline(name, TASK), seed=0, max_steps=40)
    assert stats.steps == 40 and stats.termination_reason is None
    assert np.isfinite(stats.total_reward)


def test_rcdpr_eval_and_a_tiny_rcdpr_train_run_it(tmp_path: Path) -> None:
    from rcdpr_train.cli import eval_main, train_main

    config = tmp_path / "toy.yaml"
    config.write_text(
        yaml.safe_dump(
            {
                "train": {
                    "task": TASK,
                    "mode": "shared",
                    "algo": "ppo",
                    "n_envs": 1,
                    "vec_env": "dummy",
                    "total_timesteps": 256,
                    "checkpoint_every": 256,
                    "eval_episodes": 0,
                    "ppo": {"n_steps": 32, "batch_size": 64, "n_epochs": 1},
                }
            }
        )
    )
    run = tmp_path / "run"
    assert train_main(["--config", str(config), "--run-dir", str(run), "--no-progress"]) == 0
    out = tmp_path / "eval"
    policies = [arg for name in baselines_for(TASK) for arg in ("--policy", name)]
    code = eval_main(
        [*policies, "--policy", str(run), "--task", TASK, "--episodes", "1", "--out", str(out)]
    )
    assert code == 0
    results = json.loads((out / "results.json").read_text())
    assert set(baselines_for(TASK)) <= set(results["policies"])
    assert len(results["policies"]) == len(baselines_for(TASK)) + 1
