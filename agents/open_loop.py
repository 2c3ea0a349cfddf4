"""The open-loop baseline: the best action schedule that depends on time only.

A schedule is a table of actions at knot times, ``actions[k]`` ``(m, 2)`` at ``times[k]``
(s from the episode's start), linearly interpolated between knots and held after the
last one; the actions are the rate interface's (the one every baseline uses), per drone.
It sees neither the observations nor the simulator state, only the clock, so it answers
what a task's reward owes to feedback at all: a learned policy that does not beat it
clearly has learned a motion, not a controller.

Each task's schedule is the result of a search on tuning seeds (cross-entropy method,
:mod:`rcdpr_train.engines.open_loop`), committed as ``configs/open_loop/<task>.yaml``
(the schedule and a record of the search that found it); ``make_baseline("open-loop",
task)`` loads it, and tasks without one do not run this baseline.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray

from rcdpr_env.config import config_dir
from rcdpr_env.envs.core import TransportCore
from rcdpr_env.envs.spaces import ACTION_DIM

__all__ = ["OpenLoop", "Schedule", "schedule_path"]


def schedule_path(task: str) -> Path:
    """Where ``task``'s committed schedule lives: ``configs/open_loop/<task>.yaml``."""
    return config_dir() / "open_loop" / f"{task}.yaml"


@dataclass(frozen=True)
class Schedule:
    """Actions ``(K, m, 2)`` in [−1, 1] at increasing knot times ``(K,)`` (s), and the
    record of the search that found them (free-form, kept with the file)."""

    times: NDArray[np.float64]
    actions: NDArray[np.float64]
    search: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        times = np.asarray(self.times, dtype=float)
        actions = np.asarray(self.actions, dtype=float)
        if times.ndim != 1 or times.size < 1 or np.any(np.diff(times) <= 0):
            raise ValueError(f"knot times must be increasing, got {times.tolist()}")
        if actions.ndim != 3 or actions.shape[0] != times.size or actions.shape[2] != ACTION_DIM:
            raise ValueError(
                f"actions must have shape ({times.size}, m, {ACTION_DIM}), got {actions.shape}"
            )
        if not np.all(np.isfinite(actions)) or np.abs(actions).max() > 1.0:
            raise ValueError("actions must be finite and in [-1, 1]")
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "actions", actions)

    @property
    def num_drones(self) -> int:
        """The team size the schedule is for."""
        return int(self.actions.shape[1])

    def at(self, t: float) -> NDArray[np.float64]:
        """Actions ``(m, 2)`` at time ``t``: linear between knots, held outside them."""
        k = int(np.searchsorted(self.times, t, side="right"))
        if k == 0:
            return self.actions[0].copy()
        if k == self.times.size:
            return self.actions[-1].copy()
        w = (t - self.times[k - 1]) / (self.times[k] - self.times[k - 1])
        return (1.0 - w) * self.actions[k - 1] + w * self.actions[k]

    def to_yaml(self) -> str:
        """The file's text: the search record, then the knots (actions rounded to 1e-4)."""
        data = {
            "search": dict(self.search),
            "times": [round(float(t), 6) for t in self.times],
            "actions": np.round(self.actions, 4).tolist(),
        }
        return yaml.safe_dump(
            {"open_loop": data}, sort_keys=False, width=100, default_flow_style=None
        )

    @classmethod
    def from_yaml(cls, text: str, where: str) -> Schedule:
        """Read :meth:`to_yaml`'s text; ``ValueError`` naming ``where`` if it is not one."""
        try:
            data = yaml.safe_load(text)["open_loop"]
            return cls(np.array(data["times"]), np.array(data["actions"]), data.get("search", {}))
        except (yaml.YAMLError, KeyError, TypeError, ValueError) as err:
            raise ValueError(f"{where}: not an open-loop schedule ({err})") from None

    @classmethod
    def load(cls, task: str) -> Schedule:
        """``task``'s committed schedule (:func:`schedule_path`)."""
        path = schedule_path(task)
        return cls.from_yaml(path.read_text(), str(path))


class OpenLoop:
    """Plays a :class:`Schedule` against the episode clock, whatever happens."""

    def __init__(self, schedule: Schedule) -> None:
        self.schedule = schedule

    def reset(self, core: TransportCore, seed: int | None) -> None:
        """Refuse a team the schedule was not searched for."""
        if core.num_agents != self.schedule.num_drones:
            raise ValueError(
                f"the open-loop schedule is for {self.schedule.num_drones} drones, "
                f"the env has {core.num_agents}"
            )

    def act(self, observations: NDArray[np.floating], core: TransportCore) -> NDArray[np.float64]:
        """The scheduled actions at the current time."""
        return self.schedule.at(core.loop.sim.time)
