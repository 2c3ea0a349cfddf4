"""``lr_schedule: linear``: the learning rate falls from the section's value to 0 at
``total_timesteps``, across an interruption and ``resume`` too."""

from __future__ import annotations

import csv
import itertools
from pathlib import Path
from typing import Any

import pytest
from stable_baselines3 import PPO

from rcdpr_agents.learned import LearnedPolicy
from rcdpr_train.config import load_train_config
from rcdpr_train.engines.ppo import train
from tests.train.train_cli_testlib import TINY_SHARED_CONFIG, interrupt_then_resume

LR = 1e-3
ROLLOUT = 256  # drone slots per update of TINY_SHARED_CONFIG: 1 env x 8 drones x 32 steps
TOTAL = 4 * ROLLOUT

TINY: dict[str, Any] = {
    **TINY_SHARED_CONFIG,
    "total_timesteps": TOTAL,
    "checkpoint_every": ROLLOUT,
    "ppo": {**TINY_SHARED_CONFIG["ppo"], "learning_rate": LR},
}


def _logged_rates(run_dir: Path) -> list[tuple[int, float]]:
    """``(steps of the previous row, train/learning_rate)`` per row of ``progress.csv``.

    SB3 writes a row before each update, so a row's ``train/*`` entries are those of the
    update that followed the previous row's rollout; the first row a process writes has
    none (empty), and is skipped."""
    with (run_dir / "tb" / "progress.csv").open() as file:
        rows = list(csv.DictReader(file))
    return [
        (int(before["time/total_timesteps"]), float(row["train/learning_rate"]))
        for before, row in itertools.pairwise(rows)
        if row["train/learning_rate"]
    ]


def _final_rate(run_dir: Path) -> float:
    model = PPO.load(run_dir / "model.zip", device="cpu")
    return float(model.policy.optimizer.param_groups[0]["lr"])


@pytest.mark.parametrize("algo", ["ppo", "mappo"])
def test_linear_schedule_falls_to_zero_at_total_timesteps(tmp_path: Path, algo: str) -> None:
    run_dir = tmp_path / "linear"
    assert train(load_train_config({**TINY, "algo": algo, "lr_schedule": "linear"}), run_dir, False)
    rates = _logged_rates(run_dir)
    assert [steps for steps, _ in rates] == [ROLLOUT, 2 * ROLLOUT, 3 * ROLLOUT]
    for steps, rate in rates:
        assert rate == pytest.approx(LR * (1.0 - steps / TOTAL), rel=1e-9)
    assert _final_rate(run_dir) == pytest.approx(0.0, abs=1e-15)  # the last update: 1 - T/T
    # The deployable policy loads with the safe loader, schedule object and all.
    assert LearnedPolicy.load(run_dir).model.num_timesteps == TOTAL


def test_constant_schedule_is_the_default(tmp_path: Path) -> None:
    run_dir = tmp_path / "constant"
    assert train(load_train_config(TINY), run_dir, False)
    assert {rate for _, rate in _logged_rates(run_dir)} == {LR}
    assert _final_rate(run_dir) == LR


def test_a_resumed_run_continues_the_schedule(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    run_dir = tmp_path / "resumed"
    interrupt_then_resume(
        load_train_config({**TINY, "lr_schedule": "linear"}), run_dir, 2 * ROLLOUT, monkeypatch
    )
    rates = _logged_rates(run_dir)
    assert [steps for steps, _ in rates if steps >= 2 * ROLLOUT], "no update after the resume"
    for steps, rate in rates:  # one line across both parts, not restarted at LR
        assert rate == pytest.approx(LR * (1.0 - steps / TOTAL), rel=1e-9)
    assert _final_rate(run_dir) == pytest.approx(0.0, abs=1e-15)
