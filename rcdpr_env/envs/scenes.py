"""What each task puts around the team: payload reference, goal and obstacles.

* ``balance`` — a random smooth 6-DoF payload trajectory per episode; the goal is
  to keep the resting formation radius (and, through the rewards, balanced tensions).
* ``formation`` — a gentle trajectory; a target formation radius that jumps to a new
  random value every ``change_every`` seconds, observed as the goal.
* ``gap`` — the payload is carried along +x through a window (two walls) narrower
  than the resting formation: the team must shrink to pass (paper, Remark 4).

The goal vector observed by every agent has 3 entries for every task.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import mujoco
import numpy as np

from rcdpr_env.config import ConfigError
from rcdpr_env.core.geometry import Array
from rcdpr_env.sim.references import MinimumJerkWaypoints, ReferenceSource, SmoothTrajectory6D


def _get(spec: Mapping[str, Any], key: str, default: Any, path: str) -> Any:
    value = spec.get(key, default)
    if value is None:
        raise ConfigError(f"{path}.{key}", "missing")
    return value


class Scene:
    """A task's reference, goal and obstacles for one episode (re-drawn at reset)."""

    def __init__(
        self,
        task: str,
        reference: Mapping[str, Any],
        goal: Mapping[str, Any],
        start: Array,
        rest_radius: float,
        drone_radius: float,
    ) -> None:
        self.task = task
        self.reference_spec = dict(reference)
        self.goal_spec = dict(goal)
        self.start = np.asarray(start, dtype=float)
        self.rest_radius = rest_radius
        self.drone_radius = drone_radius
        self.targets = np.array([rest_radius])
        if task == "gap":
            self.window_x = float(_get(goal, "window_x", 0.0, "task.goal"))
            self.half_width = float(_get(goal, "half_width", 0.7, "task.goal"))
            self.thickness = float(_get(goal, "thickness", 0.1, "task.goal"))
            if self.half_width <= drone_radius:
                raise ConfigError(
                    "task.goal.half_width",
                    f"must be > drone radius {drone_radius}, got {self.half_width}",
                )

    # ------------------------------------------------------------------ per episode
    def new_episode(self, rng: np.random.Generator) -> ReferenceSource:
        """Draw this episode's reference and goal schedule."""
        spec, path = self.reference_spec, "task.reference"
        if self.task == "gap":
            speed = float(_get(spec, "speed", 0.5, path))  # peak speed
            x0, x1 = float(_get(spec, "x_start", 0.0, path)), float(_get(spec, "x_end", 4.0, path))
            t0 = float(_get(spec, "start_time", 1.0, path))
            p0 = self.start + np.array([x0, 0.0, 0.0])
            p1 = self.start + np.array([x1, 0.0, 0.0])
            # A minimum-jerk move's peak speed is 1.875 × its mean speed.
            duration = 1.875 * (x1 - x0) / speed
            return MinimumJerkWaypoints(
                [(0.0, p0, np.zeros(3)), (t0, p0, np.zeros(3)), (t0 + duration, p1, np.zeros(3))]
            )
        amp_pos = np.asarray(_get(spec, "amplitude_pos", [0.3, 0.3, 0.2], path), dtype=float)
        amp_rpy = np.radians(
            np.asarray(_get(spec, "amplitude_rpy_deg", [8, 8, 10], path), dtype=float)
        )
        periods = np.asarray(_get(spec, "period_range", [6.0, 12.0], path), dtype=float)
        scale = rng.uniform(0.3, 1.0, 6)
        if self.task == "formation":
            targets = _get(self.goal_spec, "radius_range", [0.6, 1.0], "task.goal")
            count = int(_get(self.goal_spec, "changes", 8, "task.goal"))
            self.targets = rng.uniform(targets[0], targets[1], count)
        return SmoothTrajectory6D(
            center=self.start,
            amplitude_pos=amp_pos * scale[:3],
            amplitude_rpy=amp_rpy * scale[3:],
            period=rng.uniform(periods[0], periods[1], 6),
            phases=rng.uniform(0.0, 2 * np.pi, 6),
            ramp_time=float(_get(spec, "ramp_time", 2.0, path)),
        )

    # ------------------------------------------------------------------ goal
    def target_radius(self, t: float) -> float:
        """Formation radius the team should have at time t."""
        if self.task != "formation":
            return self.rest_radius
        every = float(_get(self.goal_spec, "change_every", 5.0, "task.goal"))
        return float(self.targets[min(int(t // every), len(self.targets) - 1)])

    def goal_vector(self, t: float, payload_pos: Array, drone_pos: Array) -> Array:
        """The 3 goal entries every agent observes."""
        if self.task == "gap":
            half_extent = np.abs(drone_pos[:, 1] - payload_pos[1]).max() + self.drone_radius
            return np.array([self.window_x - payload_pos[0], self.half_width, half_extent])
        radius = formation_radius(payload_pos, drone_pos)
        target = self.target_radius(t)
        return np.array([target, radius - target, 0.0])

    def formation_error(self, t: float, payload_pos: Array, drone_pos: Array) -> float:
        """Distance from the goal shape (m): radius error, or for ``gap`` the excess width
        over the window while the payload is within the resting radius + 0.5 m of it."""
        if self.task == "gap":
            if abs(payload_pos[0] - self.window_x) > self.rest_radius + 0.5:
                return 0.0
            half_extent = np.abs(drone_pos[:, 1] - payload_pos[1]).max() + self.drone_radius
            return float(max(0.0, half_extent - self.half_width))
        return abs(formation_radius(payload_pos, drone_pos) - self.target_radius(t))

    # ------------------------------------------------------------------ obstacles
    def wall_collision(self, drone_pos: Array) -> bool:
        """True when a drone touches a wall of the window (``gap`` only)."""
        if self.task != "gap":
            return False
        near = np.abs(drone_pos[:, 0] - self.window_x) < self.thickness / 2 + self.drone_radius
        outside = np.abs(drone_pos[:, 1]) > self.half_width - self.drone_radius
        return bool(np.any(near & outside))

    def add_obstacles(self, spec: mujoco.MjSpec) -> None:
        """Visual walls of the window (collisions are checked geometrically)."""
        if self.task != "gap":
            return
        length, height = 3.0, 3.0
        for side in (-1, 1):
            spec.worldbody.add_geom(
                name=f"wall_{'left' if side > 0 else 'right'}",
                type=mujoco.mjtGeom.mjGEOM_BOX,
                pos=[self.window_x, side * (self.half_width + length / 2), height / 2],
                size=[self.thickness / 2, length / 2, height / 2],
                contype=0,
                conaffinity=0,
                rgba=[0.6, 0.6, 0.65, 0.5],
            )


def formation_radius(payload_pos: Array, drone_pos: Array) -> float:
    """Mean horizontal distance of the drones from the payload origin (m)."""
    return float(np.linalg.norm(drone_pos[:, :2] - payload_pos[:2], axis=1).mean())
