"""``balance``: a random smooth 6-DoF payload trajectory per episode.

The goal is to keep the resting formation radius (and, through the rewards, balanced
tensions); the observed goal is ``(target radius, radius − target, 0)``.
``configs/tasks/balance.yaml`` gives the reference (:class:`SmoothReferenceParams`); the
goal takes no settings.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np

from rcdpr_env.core.geometry import Array
from rcdpr_env.envs.scenes.base import Scene, formation_radius, read_vector, required
from rcdpr_env.sim.references import ReferenceSource, SmoothTrajectory6D
from rcdpr_env.validation import check_keys, positive


@dataclass(frozen=True)
class SmoothReferenceParams:
    """The smooth trajectory's settings (``task.reference``). Each episode draws every
    amplitude at 30–100 % of its maximum, a period per DoF from ``period_range`` and a
    phase; ``ramp_time`` fades the motion in from rest."""

    amplitude_pos: Array  # m, maximum per axis
    amplitude_rpy: Array  # rad, maximum roll, pitch, yaw (``amplitude_rpy_deg`` in YAML)
    period_range: Array  # s, [low, high]
    ramp_time: float  # s

    @classmethod
    def parse(cls, spec: Mapping[str, Any], path: str = "task.reference") -> SmoothReferenceParams:
        check_keys(spec, ("amplitude_pos", "amplitude_rpy_deg", "period_range", "ramp_time"), path)
        return cls(
            amplitude_pos=read_vector(spec, "amplitude_pos", 3, path, low=0.0),
            amplitude_rpy=np.radians(read_vector(spec, "amplitude_rpy_deg", 3, path, low=0.0)),
            period_range=read_vector(spec, "period_range", 2, path, low=1e-3, ordered=True),
            ramp_time=positive(required(spec, "ramp_time", path), f"{path}.ramp_time"),
        )


class BalanceScene(Scene):
    """``balance``: the smooth trajectory; the resting radius is the target."""

    task = "balance"
    summary = (
        "follow a random smooth 6-DoF payload trajectory (new amplitudes, periods and "
        "phases every episode) while keeping the cable tensions near the middle of their range."
    )
    GOAL_KEYS: tuple[str, ...] = ()
    baseline_options = MappingProxyType(
        {
            # A mild shrink and bloom back while the payload moves: (t_start, t_end, α) in
            # s, s, rad/s.
            "shrink-bloom": {"schedule": [(2.0, 6.0, 0.1), (10.0, 14.0, -0.1)], "ramp": 1.0},
            "radius-feedback": {},  # the goal is (target radius, radius − target, ·)
        }
    )

    def parse(self, reference: Mapping[str, Any], goal: Mapping[str, Any]) -> None:
        self.reference = SmoothReferenceParams.parse(reference)
        check_keys(goal, self.GOAL_KEYS, "task.goal")

    def draw_goal(self, rng: np.random.Generator) -> None:
        """Draw this episode's goal schedule (none: the resting radius)."""

    def new_episode(self, rng: np.random.Generator) -> ReferenceSource:
        """Amplitude scales, then the goal schedule, periods and phases (in this order)."""
        ref = self.reference
        scale = rng.uniform(0.3, 1.0, 6)
        self.draw_goal(rng)
        return SmoothTrajectory6D(
            center=self.start,
            amplitude_pos=ref.amplitude_pos * scale[:3],
            amplitude_rpy=ref.amplitude_rpy * scale[3:],
            period=rng.uniform(ref.period_range[0], ref.period_range[1], 6),
            phases=rng.uniform(0.0, 2 * np.pi, 6),
            ramp_time=ref.ramp_time,
        )

    def goal_vector(self, t: float, payload_pos: Array, drone_pos: Array) -> Array:
        """``(target radius, radius − target, 0)``."""
        radius = formation_radius(payload_pos, drone_pos)
        target = self.target_radius(t)
        return np.array([target, radius - target, 0.0])

    def formation_error(self, t: float, payload_pos: Array, drone_pos: Array) -> float:
        """``|radius − target|`` (m)."""
        return abs(formation_radius(payload_pos, drone_pos) - self.target_radius(t))
