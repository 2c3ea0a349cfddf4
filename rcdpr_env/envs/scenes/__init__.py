"""The tasks, one module each: what each puts around the team (reference, goal, obstacles).

* :mod:`~rcdpr_env.envs.scenes.balance` — a random smooth 6-DoF payload trajectory; keep
  the resting formation (and, through the rewards, balanced tensions).
* :mod:`~rcdpr_env.envs.scenes.formation` — a gentle trajectory and a target formation
  radius that jumps every few seconds.
* :mod:`~rcdpr_env.envs.scenes.gap` — carry the payload through a window narrower than
  the resting formation, drawn per episode.

:data:`SCENES` is the registry; a new task is a module with a :class:`Scene` subclass, a
``configs/tasks/<name>.yaml`` with its settings, and an entry here.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from rcdpr_env.core.geometry import Array
from rcdpr_env.envs.scenes.balance import BalanceScene
from rcdpr_env.envs.scenes.base import Scene, formation_radius
from rcdpr_env.envs.scenes.formation import FormationScene
from rcdpr_env.envs.scenes.gap import GAP_LOOKAHEAD, WALL_NAMES, GapPath, GapScene

SCENES: dict[str, type[Scene]] = {
    "balance": BalanceScene,
    "formation": FormationScene,
    "gap": GapScene,
}
"""The scene class of each task, by the task's name."""


def make_scene(
    task: str,
    reference: Mapping[str, Any],
    goal: Mapping[str, Any],
    start: Array,
    rest_radius: float,
    drone_radius: float,
) -> Scene:
    """The scene of ``task``, its settings parsed and checked."""
    if task not in SCENES:
        raise ValueError(f"unknown task {task!r}; tasks: {sorted(SCENES)}")
    return SCENES[task](reference, goal, start, rest_radius, drone_radius)


__all__ = [
    "GAP_LOOKAHEAD",
    "SCENES",
    "WALL_NAMES",
    "BalanceScene",
    "FormationScene",
    "GapPath",
    "GapScene",
    "Scene",
    "formation_radius",
    "make_scene",
]
