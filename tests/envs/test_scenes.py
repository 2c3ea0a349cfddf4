"""The task registry and the tasks' parameter records (rcdpr_env.envs.scenes).

Each task's settings live in its YAML alone: the scene reads exactly the keys the YAML
gives (no Python default to disagree with it), a missing one names its field, an unknown
one is refused, and the parsed records are frozen.
"""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest
import yaml

from rcdpr_env.config import config_dir
from rcdpr_env.envs.core import TransportCore
from rcdpr_env.envs.scenes import SCENES, make_scene
from rcdpr_env.envs.scenes.gap import GOAL_KEYS, REFERENCE_KEYS
from rcdpr_env.envs.tasks import TASKS
from rcdpr_env.validation import ConfigError

SMOOTH_REFERENCE = {"amplitude_pos", "amplitude_rpy_deg", "period_range", "ramp_time"}
EXPECTED_KEYS = {
    "balance": (SMOOTH_REFERENCE, set()),
    "formation": (SMOOTH_REFERENCE, {"radius_range", "changes", "change_every"}),
    "gap": (set(REFERENCE_KEYS), set(GOAL_KEYS)),
}


def _task_yaml(task: str) -> dict:
    return yaml.safe_load((config_dir() / "tasks" / f"{task}.yaml").read_text())["task"]


def _scene(task: str, reference: dict, goal: dict):
    return make_scene(task, reference, goal, np.zeros(3), 1.0, 0.1)


def test_the_registry_is_the_task_list() -> None:
    assert tuple(SCENES) == TASKS
    for task, cls in SCENES.items():
        assert cls.task == task
    with pytest.raises(ValueError, match="unknown task 'juggle'"):
        _scene("juggle", {}, {})


@pytest.mark.parametrize("task", TASKS)
def test_each_yaml_gives_exactly_the_keys_its_scene_reads(task: str) -> None:
    spec = _task_yaml(task)
    reference, goal = EXPECTED_KEYS[task]
    assert set(spec["reference"]) == reference
    assert set(spec["goal"] or {}) == goal
    _scene(task, spec["reference"], spec["goal"] or {})  # parses


@pytest.mark.parametrize("task", TASKS)
def test_a_missing_or_unknown_setting_names_its_field(task: str) -> None:
    spec = _task_yaml(task)
    reference, goal = dict(spec["reference"]), dict(spec["goal"] or {})
    key = sorted(reference)[0]
    with pytest.raises(ConfigError, match=re.escape(f"task.reference.{key}: missing")):
        _scene(task, {k: v for k, v in reference.items() if k != key}, goal)
    with pytest.raises(ConfigError, match=re.escape("task.goal.speed: unknown key")):
        _scene(task, reference, {**goal, "speed": 1.0})


@pytest.mark.parametrize("prefix", ["", "system."])
def test_a_team_size_keeps_the_task_dofs_the_user_set(prefix: str) -> None:
    """With fewer than 6 drones the env picks 3 task DoF unless the user set them, with or
    without the accepted ``system.`` prefix (the prefix used to go unnoticed)."""
    core = TransportCore("balance", num_drones=4, system_overrides=[f"{prefix}task_dofs=[x, y]"])
    assert tuple(core.system.task_dofs) == ("x", "y")
    assert tuple(TransportCore("balance", num_drones=4).system.task_dofs) == ("x", "y", "z")


def test_parsed_records_are_frozen() -> None:
    spec = _task_yaml("formation")
    scene = _scene("formation", spec["reference"], spec["goal"])
    with pytest.raises(dataclasses.FrozenInstanceError):
        scene.goal.changes = 3  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        scene.reference.ramp_time = 1.0  # type: ignore[misc]
