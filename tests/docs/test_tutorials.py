"""The tutorials of ``docs/tutorials`` that run in the main venv, run as a reader would
(their ``main``) on tiny budgets. The BenchMARL and RLlib ones run in the venvs of those
stacks (``tests/clients/test_benchmarl.py``, ``tests/rllib/test_tutorial.py``)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from rcdpr_agents.baselines import baselines_for
from rcdpr_env.envs.scenes import task_names, unregister_task
from tests.docs.docs_testlib import ROOT, tutorial


@pytest.mark.slow
def test_train_mappo_trains_and_compares(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    run = tmp_path / "run"
    args = ["--drone-steps", "512", "--n-steps", "16", "--eval-steps", "20"]
    assert tutorial("train_mappo")([*args, "--run-dir", str(run)]) == 0
    assert (run / "model.zip").is_file() and (run / "config.yaml").is_file()
    out = capsys.readouterr().out
    assert "fixed-frame (eq. 29): reward" in out and "MAPPO: reward" in out


@pytest.mark.slow
def test_evaluate_compares_a_shipped_policy_with_every_baseline(tmp_path: Path) -> None:
    policy = ROOT / "policies" / "balance_mappo"
    out = tmp_path / "eval"
    args = ["--policy", str(policy), "--episodes", "1", "--max-steps", "10", "--out", str(out)]
    assert tutorial("evaluate")(args) == 0
    results = json.loads((out / "results.json").read_text())["policies"]
    assert len(results) == len(baselines_for("balance")) + 1
    assert set(baselines_for("balance")) < set(results)


@pytest.mark.filterwarnings("ignore::UserWarning", "ignore::DeprecationWarning")
def test_torchrl_mappo_runs_an_iteration(capsys: pytest.CaptureFixture) -> None:
    args = ["--iterations", "1", "--frames", "50", "--episode-steps", "25", "--drones", "3"]
    assert tutorial("torchrl_mappo")(args) == 0
    assert "iteration 0: mean drone reward per step" in capsys.readouterr().out


@pytest.mark.filterwarnings("ignore::UserWarning")
def test_custom_task_registers_and_runs_every_baseline(capsys: pytest.CaptureFixture) -> None:
    try:
        assert tutorial("custom_task")(["--steps", "15"]) == 0
        assert "sway" in task_names()
        out = capsys.readouterr().out
        for name in baselines_for("sway"):
            assert f"{name}: reward" in out
        assert "radius-feedback" in baselines_for("sway")  # its scene gives the settings
    finally:
        unregister_task("sway")
