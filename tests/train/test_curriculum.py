"""``curriculum:``: the training envs draw a setting from a range that moves linearly from
``start`` to the task's own over ``steps`` steps, across a resume too; bad settings are
refused at construction, naming the field."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from rcdpr_env.envs.core import TransportCore
from rcdpr_env.validation import ConfigError
from rcdpr_train.config import load_train_config
from rcdpr_train.engines.curriculum import Curriculum, apply_curriculum, training_scenes
from rcdpr_train.engines.vec import make_vec_env
from tests.train.train_cli_testlib import TINY_SHARED_CONFIG, interrupt_then_resume

ROLLOUT = 2 * 8 * 16  # drone slots per update: 2 envs x 8 drones x 16 steps
STEPS = 2 * ROLLOUT  # the curriculum's length
TASK_RANGE = (0.8, 0.95)  # configs/tasks/gap.yaml's goal.half_width
START = (1.05, 1.2)

TINY_GAP: dict[str, Any] = {
    **TINY_SHARED_CONFIG,
    "task": "gap",
    "algo": "mappo",
    "n_envs": 2,
    "vec_env": "batched",
    "env": {"action_mode": "offset", "max_offset": 0.8},
    "total_timesteps": 4 * ROLLOUT,
    "checkpoint_every": ROLLOUT,
    "ppo": {**TINY_SHARED_CONFIG["ppo"], "n_steps": 16},
    "curriculum": {"setting": "half_width", "start": list(START), "steps": STEPS},
}


def _expected(steps: int) -> tuple[float, float]:
    """The range after ``steps`` steps, worked out by hand from the linear rule."""
    f = min(1.0, steps / STEPS)
    return (1.05 - 0.25 * f, 1.2 - 0.25 * f)


def test_the_range_moves_linearly_then_stays() -> None:
    curriculum = Curriculum("half_width", START, TASK_RANGE, 1000)
    assert curriculum.bounds(0) == START
    assert curriculum.bounds(500) == pytest.approx((0.925, 1.075))
    assert curriculum.bounds(1000) == pytest.approx(TASK_RANGE)
    assert curriculum.bounds(5000) == pytest.approx(TASK_RANGE)


def test_training_envs_draw_from_the_current_range() -> None:
    cfg = load_train_config(TINY_GAP)
    venv = make_vec_env(cfg)
    try:
        curriculum = Curriculum("half_width", START, TASK_RANGE, STEPS)
        for steps in (0, STEPS // 2, STEPS):
            low, high = _expected(steps)
            apply_curriculum(venv, curriculum, steps)
            widths = []
            for _ in range(5):
                venv.reset()
                widths += [scene.half_width for scene in training_scenes(venv)]
            assert all(low <= w <= high for w in widths), (steps, widths)
            assert len(set(widths)) > 1  # drawn, not pinned
    finally:
        venv.close()


def test_a_scene_refuses_a_bad_range_and_keeps_its_own() -> None:
    scene = TransportCore("gap").scene
    with pytest.raises(ConfigError, match="drone radius"):
        scene.set_range("half_width", 0.01, 0.9)
    with pytest.raises(ConfigError, match="low <= high"):
        scene.set_range("half_width", 1.0, 0.9)
    with pytest.raises(ConfigError, match="drawn settings"):
        scene.set_range("thickness", 0.1, 0.2)  # fixed, not drawn
    assert scene.drawn_ranges()["half_width"] == TASK_RANGE
    scene.set_range("half_width", *START)
    rng = np.random.default_rng(0)
    for _ in range(20):
        scene.new_episode(rng)
        assert START[0] <= scene.half_width <= START[1]
    with pytest.raises(ConfigError, match="balance's drawn settings"):
        TransportCore("balance").scene.set_range("half_width", 1.0, 1.1)


def _logged_bounds(run_dir: Path) -> list[tuple[int, float, float]]:
    """``(steps when the rollout began, low, high)`` per row of ``progress.csv``."""
    with (run_dir / "tb" / "progress.csv").open() as file:
        rows = list(csv.DictReader(file))
    return [
        (
            int(row["time/total_timesteps"]) - ROLLOUT,
            float(row["curriculum/low"]),
            float(row["curriculum/high"]),
        )
        for row in rows
    ]


def test_a_run_follows_the_curriculum_across_a_resume(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    run_dir = tmp_path / "run"
    interrupt_then_resume(load_train_config(TINY_GAP), run_dir, 2 * ROLLOUT, monkeypatch)
    logged = _logged_bounds(run_dir)
    # the rollout that Ctrl-C cut short (from ROLLOUT on) wrote no row; the resume began
    # at 2 * ROLLOUT, where the interrupted run's checkpoint was saved
    assert [steps for steps, _, _ in logged] == [0, 2 * ROLLOUT, 3 * ROLLOUT]
    for steps, low, high in logged:
        assert (low, high) == pytest.approx(_expected(steps), rel=1e-12)


@pytest.mark.parametrize(
    ("change", "field", "says"),
    [
        ({"setting": "thickness"}, "train.curriculum.setting", "drawn settings"),
        ({"setting": "width"}, "train.curriculum.setting", "drawn settings"),
        ({"start": [0.01, 0.9]}, "train.curriculum.start", "drone radius"),
        ({"start": [1.2, 1.0]}, "train.curriculum.start", "low <= high"),
        ({"start": 1.0}, "train.curriculum.start", "pair"),
        ({"steps": 10**9}, "train.curriculum.steps", r"in 1\.\.1024"),
        ({"steps": 0}, "train.curriculum.steps", r"in 1\.\.1024"),
        ({"speed": 1}, "train.curriculum.speed", "unknown key"),
    ],
)
def test_bad_curricula_name_the_field(change: dict[str, Any], field: str, says: str) -> None:
    spec = {**TINY_GAP["curriculum"], **change}
    with pytest.raises(ConfigError, match=says) as err:
        load_train_config({**TINY_GAP, "curriculum": spec})
    assert err.value.path == field


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"vec_env": "dummy"}, "train.vec_env"),
        ({"task": "balance", "env": {"action_mode": "offset"}}, "train.curriculum.setting"),
        ({"curriculum": {"setting": "half_width"}}, "train.curriculum.start"),
    ],
)
def test_a_curriculum_needs_a_drawn_range_in_one_process(
    change: dict[str, Any], field: str
) -> None:
    with pytest.raises(ConfigError) as err:
        load_train_config({**TINY_GAP, **change})
    assert err.value.path == field
