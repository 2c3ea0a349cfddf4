"""The tasks, one module each, and their registry.

* :mod:`~rcdpr_env.envs.scenes.balance` — a random smooth 6-DoF payload trajectory; keep
  the resting formation (and, through the rewards, balanced tensions).
* :mod:`~rcdpr_env.envs.scenes.formation` — a gentle trajectory and a target formation
  radius that jumps every few seconds.
* :mod:`~rcdpr_env.envs.scenes.gap` — carry the payload through a window narrower than
  the resting formation, drawn per episode.
* :mod:`~rcdpr_env.envs.scenes.unknown_load` — ``balance`` with a payload the controller
  does not know, drawn per episode.
* :mod:`~rcdpr_env.envs.scenes.drone_fault` — ``balance``, and a drone loses part of its
  thrust at a random time.
* :mod:`~rcdpr_env.envs.scenes.gusts` — ``balance`` under strong discrete gusts and
  turbulence.

A task is a module with a :class:`Scene` subclass (its reference, goal, obstacles, task
cost and the settings the baselines need for it), a YAML file with its settings (over
``configs/tasks/defaults.yaml``) and a :func:`register_task` call; every list of tasks
(the task config's choices, the CLIs, the baselines, BenchMARL's enum) is read from here.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from rcdpr_env.config import config_dir
from rcdpr_env.envs.scenes.balance import BalanceScene
from rcdpr_env.envs.scenes.base import Scene, formation_radius
from rcdpr_env.envs.scenes.drone_fault import DroneFaultScene
from rcdpr_env.envs.scenes.formation import FormationScene
from rcdpr_env.envs.scenes.gap import GAP_LOOKAHEAD, WALL_NAMES, GapPath, GapScene
from rcdpr_env.envs.scenes.gusts import GustsScene
from rcdpr_env.envs.scenes.unknown_load import UnknownLoadScene
from rcdpr_env.validation import ConfigError


@dataclass(frozen=True)
class TaskSpec:
    """A registered task: its scene class and the YAML file of its settings."""

    scene: type[Scene]
    config: Path


_REGISTRY: dict[str, TaskSpec] = {}

DEFAULT_TASK = "balance"
"""The task an env builds when none is named."""


def register_task(scene: type[Scene], config: str | Path | None = None) -> None:
    """Register ``scene``'s task under ``scene.task``, its settings in ``config`` (default:
    the shipped ``configs/tasks/<task>.yaml``). A name registers once."""
    name = scene.task
    if not isinstance(name, str) or not name.isidentifier():
        raise ValueError(f"a task's name must be an identifier, got {name!r}")
    if name in _REGISTRY:
        raise ValueError(f"task {name!r} is registered already")
    path = Path(config) if config is not None else config_dir() / "tasks" / f"{name}.yaml"
    if not path.is_file():
        raise FileNotFoundError(f"task {name!r}: no settings file {path}")
    _REGISTRY[name] = TaskSpec(scene, path)


def unregister_task(name: str) -> None:
    """Forget a registered task (a plugin's or a test's)."""
    _REGISTRY.pop(name, None)


def task_names() -> tuple[str, ...]:
    """The registered tasks, in the order they were registered."""
    return tuple(_REGISTRY)


def task_spec(name: object) -> TaskSpec:
    """The registered task ``name``; an unknown one raises :class:`ConfigError`."""
    spec = _REGISTRY.get(name) if isinstance(name, str) else None
    if spec is None:
        raise ConfigError("task", f"must be one of {task_names()}, got {name!r}")
    return spec


for _scene in (
    BalanceScene,
    FormationScene,
    GapScene,
    UnknownLoadScene,
    DroneFaultScene,
    GustsScene,
):
    register_task(_scene)

__all__ = [
    "DEFAULT_TASK",
    "GAP_LOOKAHEAD",
    "WALL_NAMES",
    "BalanceScene",
    "DroneFaultScene",
    "FormationScene",
    "GapPath",
    "GapScene",
    "GustsScene",
    "Scene",
    "TaskSpec",
    "UnknownLoadScene",
    "formation_radius",
    "register_task",
    "task_names",
    "task_spec",
    "unregister_task",
]
