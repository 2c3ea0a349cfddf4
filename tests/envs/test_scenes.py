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

from rcdpr_env.config import config_dir, load_system_config
from rcdpr_env.envs.core import TransportCore
from rcdpr_env.envs.scenes import task_names, task_spec
from rcdpr_env.envs.scenes.gap import GOAL_KEYS, REFERENCE_KEYS
from rcdpr_env.validation import ConfigError

from .env_testlib import TASKS

SMOOTH_REFERENCE = {"amplitude_pos", "amplitude_rpy_deg", "period_range", "ramp_time"}
EXPECTED_KEYS = {
    "balance": (SMOOTH_REFERENCE, set()),
    "formation": (
        SMOOTH_REFERENCE,
        {
            "radius_range",
            "changes",
            "change_every",
            "fine_error_scale",
            "feasible_targets",
            "target_tension_margin",
        },
    ),
    "gap": (set(REFERENCE_KEYS), set(GOAL_KEYS)),
}


def _task_yaml(task: str) -> dict:
    return yaml.safe_load((config_dir() / "tasks" / f"{task}.yaml").read_text())["task"]


def _scene(task: str, reference: dict, goal: dict):
    return task_spec(task).scene(reference, goal, load_system_config("paper_sim"))


def test_the_registry_is_the_task_list() -> None:
    assert task_names()[: len(TASKS)] == TASKS
    for task in TASKS:
        assert task_spec(task).scene.task == task
        assert task_spec(task).config == config_dir() / "tasks" / f"{task}.yaml"
    with pytest.raises(ConfigError, match=r"task: must be one of .*got 'juggle'"):
        _scene("juggle", {}, {})


@pytest.mark.parametrize("task", TASKS)
def test_each_yaml_gives_exactly_the_keys_its_scene_reads(task: str) -> None:
    spec = _task_yaml(task)
    reference, goal = EXPECTED_KEYS[task]
    assert set(spec["reference"]) == reference
    assert set(spec.get("goal") or {}) == goal
    _scene(task, spec["reference"], spec.get("goal") or {})  # parses


@pytest.mark.parametrize("task", TASKS)
def test_a_missing_or_unknown_setting_names_its_field(task: str) -> None:
    spec = _task_yaml(task)
    reference, goal = dict(spec["reference"]), dict(spec.get("goal") or {})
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


@pytest.mark.parametrize("scale", [None, 0.01])
def test_formation_goal_is_target_and_radius_error_fine_entry_optional(scale) -> None:
    """``(target, radius − target, fine)``, the radius being the drones' mean horizontal
    distance from the payload (computed here from the positions), ``fine`` the error over
    ``fine_error_scale`` or 0 without it."""
    spec = _task_yaml("formation")
    scene = _scene("formation", spec["reference"], {**spec["goal"], "fine_error_scale": scale})
    rng = np.random.default_rng(3)
    scene.new_episode(rng)
    payload = rng.normal(size=3)
    drones = payload + rng.normal(size=(8, 3))
    radius = np.mean([np.hypot(*(d - payload)[:2]) for d in drones])
    for t in (0.0, 7.0, 12.5):
        target = scene.targets[int(t // spec["goal"]["change_every"])]
        goal = scene.goal_vector(t, payload, drones)
        np.testing.assert_allclose(goal[:2], [target, radius - target], rtol=0, atol=1e-12)
        fine = 0.0 if scale is None else (radius - target) / scale
        assert goal[2] == pytest.approx(fine, abs=1e-9)


def test_formation_fine_error_reaches_the_observation_clipped() -> None:
    core = TransportCore("formation", goal={"fine_error_scale": 0.01})
    core.reset(np.random.default_rng(0))
    for _ in range(3):
        obs = core.step(np.zeros((8, 2))).observations
    coarse, fine = obs[:, 23].astype(float), obs[:, 24].astype(float)
    np.testing.assert_allclose(fine, np.clip(coarse / 0.01, -10, 10), rtol=1e-5)
    assert np.abs(coarse).max() > 0.1  # the rest radius, 0.18 m off: the fine entry clips
    with pytest.raises(ConfigError, match=re.escape("task.goal.fine_error_scale: must be > 0")):
        TransportCore("formation", goal={"fine_error_scale": 0.0})
