"""A task that lives in the test folder only: the team holds the payload still, bobbing
gently up and down, while keeping its resting radius (goal ``(target radius, radius −
target, 0)``). It is what a task of one's own costs: this module, ``hover.yaml`` beside it
and a :func:`rcdpr_env.envs.scenes.register_task` call (:func:`register`)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from rcdpr_env.core.geometry import Array
from rcdpr_env.envs.scenes import Scene, formation_radius, register_task, unregister_task
from rcdpr_env.envs.scenes.base import required
from rcdpr_env.sim.references import ReferenceSource, SmoothTrajectory6D
from rcdpr_env.validation import check_keys, positive

NAME = "toy_hover"


class HoverScene(Scene):
    """The payload bobs by up to ``bob`` m with period ``period`` s; keep the radius."""

    task = NAME
    baseline_options = MappingProxyType(
        {
            "shrink-bloom": {"schedule": [(1.0, 3.0, 0.05)], "ramp": 0.5},
            "radius-feedback": {},
        }
    )

    def parse(self, reference: Mapping[str, Any], goal: Mapping[str, Any]) -> None:
        check_keys(reference, ("bob", "period"), "task.reference")
        check_keys(goal, (), "task.goal")
        self.bob = positive(required(reference, "bob", "task.reference"), "task.reference.bob")
        self.period = positive(
            required(reference, "period", "task.reference"), "task.reference.period"
        )

    def new_episode(self, rng: np.random.Generator) -> ReferenceSource:
        zeros = np.zeros(3)
        return SmoothTrajectory6D(
            center=self.start,
            amplitude_pos=np.array([0.0, 0.0, self.bob * rng.uniform(0.5, 1.0)]),
            amplitude_rpy=zeros,
            period=np.full(6, self.period),
            phases=np.zeros(6),
            ramp_time=1.0,
        )

    def goal_vector(self, t: float, payload_pos: Array, drone_pos: Array) -> Array:
        radius = formation_radius(payload_pos, drone_pos)
        return np.array([self.rest_radius, radius - self.rest_radius, 0.0])

    def formation_error(self, t: float, payload_pos: Array, drone_pos: Array) -> float:
        return abs(formation_radius(payload_pos, drone_pos) - self.rest_radius)


def register() -> None:
    """Register the task with its settings file."""
    register_task(HoverScene, Path(__file__).with_name("hover.yaml"))


def unregister() -> None:
    unregister_task(NAME)
