"""A training curriculum over one of the task's drawn ranges (``curriculum:`` in the config).

``curriculum: {setting: half_width, start: [1.05, 1.2], steps: 1000000}`` draws the
training episodes' ``half_width`` from ``start`` at first and moves the range linearly to
the task's own over the first ``steps`` steps (``num_timesteps``: drone steps in mode
``shared``), where it then stays. The range is set at every rollout's start from the step
count alone, so a resumed run draws what an uninterrupted one would. Only the training
envs follow it: the tuning evaluations, ``best/`` and every evaluation after training run
the task as it is. Why ``gap`` trains with one: ``docs/learning.md``, "`gap`: a
curriculum from wide windows".
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from rcdpr_env.envs.scenes import task_spec
from rcdpr_env.envs.scenes.base import Scene
from rcdpr_env.envs.tasks import make_task_config, task_system
from rcdpr_env.validation import ConfigError, check_keys, integer, number

CURRICULUM_KEYS = ("setting", "start", "steps")
"""The keys of ``train.curriculum`` (empty: no curriculum)."""


@dataclass(frozen=True)
class Curriculum:
    """One setting's range, moved linearly from ``start`` to the task's ``end`` over the
    first ``steps`` training steps."""

    setting: str
    start: tuple[float, float]
    end: tuple[float, float]
    steps: int

    def bounds(self, num_timesteps: int) -> tuple[float, float]:
        """The range the episodes that start after ``num_timesteps`` steps are drawn from."""
        f = min(1.0, num_timesteps / self.steps)
        low, high = (s + f * (e - s) for s, e in zip(self.start, self.end, strict=True))
        return low, high


def _scene(task: str, env: Mapping[str, Any]) -> Scene:
    """The task's scene in the run's configuration, without a simulator."""
    config = make_task_config(task, env)
    return task_spec(task).scene(
        config.reference, config.goal, task_system(config), config.disturbance
    )


def curriculum_of(
    spec: Mapping[str, Any], task: str, env: Mapping[str, Any], total_timesteps: int
) -> Curriculum | None:
    """Validate ``train.curriculum`` against the task (None when empty): the setting must
    be a range the task draws, ``start`` a range the task admits, ``steps`` within the run."""
    if not spec:
        return None
    check_keys(spec, CURRICULUM_KEYS, "train.curriculum")
    for key in CURRICULUM_KEYS:
        if key not in spec:
            raise ConfigError(f"train.curriculum.{key}", "missing (setting, start, steps)")
    setting, start = spec["setting"], spec["start"]
    if not isinstance(setting, str):
        raise ConfigError("train.curriculum.setting", f"must be a name, got {setting!r}")
    if not isinstance(start, (list, tuple)) or len(start) != 2:
        raise ConfigError("train.curriculum.start", f"must be a [low, high] pair, got {start!r}")
    low, high = (number(v, "train.curriculum.start") for v in start)
    steps = integer(spec["steps"], "train.curriculum.steps", 1, total_timesteps)
    scene = _scene(task, env)
    drawn = scene.drawn_ranges()
    if setting not in drawn:
        raise ConfigError(
            "train.curriculum.setting", f"must be one of {task}'s drawn settings {list(drawn)}"
        )
    try:
        scene.set_range(setting, low, high)
    except ConfigError as err:
        raise ConfigError("train.curriculum.start", f"{err.message}") from None
    return Curriculum(setting, (low, high), drawn[setting], steps)


def training_scenes(venv: VecEnv) -> list[Scene]:
    """The scenes of the training envs (``vec_env: batched``: one process holds them)."""
    while isinstance(venv, VecEnvWrapper):
        venv = venv.venv
    return list(venv.get_attr("scene"))


def apply_curriculum(venv: VecEnv, curriculum: Curriculum, num_timesteps: int) -> None:
    """Set every training env's range for the episodes that start from now on."""
    low, high = curriculum.bounds(num_timesteps)
    for scene in training_scenes(venv):
        scene.set_range(curriculum.setting, low, high)


class CurriculumStep(BaseCallback):
    """Moves the training envs' range at every rollout's start (SB3 callback)."""

    def __init__(self, curriculum: Curriculum, venv: VecEnv) -> None:
        super().__init__()
        self.curriculum, self.venv = curriculum, venv

    def _on_rollout_start(self) -> None:
        apply_curriculum(self.venv, self.curriculum, self.num_timesteps)
        low, high = self.curriculum.bounds(self.num_timesteps)
        self.logger.record("curriculum/low", low)
        self.logger.record("curriculum/high", high)

    def _on_step(self) -> bool:
        return True
