"""``gap``: the payload is carried along +x through a window (two walls, normal to x)
narrower than the resting formation: the team must shrink to pass (paper, Remark 4).

Every episode draws the window (``goal``: position ``window_x``, lateral centre
``window_y``, ``half_width``) and the path (``reference``: peak speed ``speed``,
flight-height change ``height`` and lateral end offset ``end_y``), each uniformly from
its ``[low, high]`` pair in ``configs/tasks/gap.yaml`` (a scalar is a fixed value;
``thickness``, ``x_start``, ``x_end``, ``start_time`` and ``straight`` are always fixed).
The path (:class:`GapPath`) is one minimum-jerk move along x; before the window the
payload also shifts sideways to the window's centre line and up or down by ``height``,
it crosses straight (along +x at ``window_y``) within ``straight`` m of the window, and
then drifts sideways by ``end_y``. There is no top edge: the walls are checked in the
horizontal plane only (the drones rise when they shrink).

The observed goal is ``(window_x − p_x, half_width, team half extent)`` in m, the half
extent being the largest lateral distance of a drone from the window's centre line plus
the drone radius: the team fits when the third entry is below the second.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from rcdpr_env.core.geometry import Array
from rcdpr_env.envs.scenes.base import Scene, read_range
from rcdpr_env.sim.references import PayloadReference, quintic_smoothstep
from rcdpr_env.validation import ConfigError, check_keys

GOAL_KEYS = ("window_x", "window_y", "half_width", "thickness")
"""``task.goal``: the window (world x of its mid-plane, y of its centre line, half width;
wall thickness), in m."""
REFERENCE_KEYS = ("x_start", "x_end", "speed", "start_time", "height", "end_y", "straight")
"""``task.reference``: the path (start and end x relative to the system's initial position,
m; peak speed, m/s; rest before moving, s; height change before the window, m; lateral end
offset from the window's centre line, m; straight part either side of the window, m)."""
FIXED = ("thickness", "x_start", "x_end", "start_time", "straight")
"""Settings that take a number, not a range."""
WALL_NAMES = ("wall_left", "wall_right")
"""Names of the two wall geoms of the ``gap`` window (``+y`` side first)."""
_WALL_LENGTH, _WALL_HEIGHT = 3.0, 3.0  # m, extent of each visual wall
MIN_SHIFT_TIME = 1.0
"""s: the shortest sideways / vertical shift of a :class:`GapPath`."""


def _smoothstep_inverse(s: float) -> float:
    """The u in [0, 1] with ``quintic_smoothstep(u)[0] == s`` (bisection, deterministic)."""
    lo, hi = 0.0, 1.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if quintic_smoothstep(mid)[0] < s:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


class GapPath:
    """Payload reference of one ``gap`` episode (identity attitude throughout).

    x makes one rest-to-rest minimum-jerk move ``x0 → x0 + dx`` over
    ``[t0, end_time]``, ``end_time = t0 + duration``. y and z make minimum-jerk shifts
    of their own, by ``approach`` (y, z) over ``[t0, t_straight]`` and by ``leave`` over
    ``[t_leave, leave_end]``, where ``t_straight`` / ``t_leave`` are when x reaches
    ``x_straight`` / ``x_leave`` and ``leave_end = end_time``: in between the payload
    flies straight along +x. A shift lasts at least :data:`MIN_SHIFT_TIME` (a window
    too close to an end of the path shortens the straight part, or the drift goes on
    after x has stopped).
    """

    def __init__(
        self,
        start: Array,
        t0: float,
        duration: float,
        dx: float,
        x_straight: float,
        x_leave: float,
        approach: Array,
        leave: Array,
    ) -> None:
        if not (duration > 0 and dx > 0 and t0 >= 0):
            raise ValueError(f"GapPath: need duration, dx > 0, t0 >= 0, got {duration, dx, t0}")
        self.start = np.asarray(start, dtype=float).copy()
        self.t0, self.duration, self.dx = float(t0), float(duration), float(dx)
        self.end_time = self.t0 + self.duration
        self.t_straight = max(self.time_at_x(x_straight), self.t0 + MIN_SHIFT_TIME)
        self.t_leave = max(self.time_at_x(x_leave), self.t_straight)
        self.leave_end = max(self.end_time, self.t_leave + MIN_SHIFT_TIME)
        self.approach = np.asarray(approach, dtype=float).copy()
        self.leave = np.asarray(leave, dtype=float).copy()

    def time_at_x(self, x: float) -> float:
        """When the reference's x reaches ``x`` (within the move)."""
        u = _smoothstep_inverse((x - self.start[0]) / self.dx)
        return self.t0 + u * self.duration

    def reset(self) -> None:
        """Nothing to reset: the path is a pure function of time."""

    def sample(self, t: float) -> PayloadReference:
        """Position, velocity and acceleration at time ``t`` (zero rotation rates)."""
        t = float(t)
        pos, vel, acc = self.start.copy(), np.zeros(6), np.zeros(6)
        s, ds, dds = quintic_smoothstep((t - self.t0) / self.duration)
        pos[0] += self.dx * s
        vel[0] = self.dx * ds / self.duration
        acc[0] = self.dx * dds / self.duration**2
        for delta, begin, end in (
            (self.approach, self.t0, self.t_straight),
            (self.leave, self.t_leave, self.leave_end),
        ):
            T = end - begin
            s, ds, dds = quintic_smoothstep((t - begin) / T)
            pos[1:] += delta * s
            vel[1:3] += delta * (ds / T)
            acc[1:3] += delta * (dds / (T * T))
        return PayloadReference(position=pos, rotation=np.eye(3), velocity=vel, acceleration=acc)


GAP_LOOKAHEAD = 1.0
"""m beyond the resting radius, either side of the window, where ``gap`` scores the width."""


class GapScene(Scene):
    """The window and the path of one episode: ``ranges`` holds each setting's ``(low,
    high)`` and ``draw`` the values of the current episode; ``window_x``, ``window_y`` and
    ``half_width`` are the current window (before the first episode: the middle of each
    range)."""

    task = "gap"
    summary = (
        "carry the payload along +x through a window narrower than the resting formation; "
        "the team must shrink to pass (paper, Remark 4). Touching a wall ends the episode. "
        "Every episode draws the window (position, lateral centre, half width) and the path "
        "(peak speed, flight-height change, sideways shift to the window's centre line "
        "before it and a drift after it)."
    )
    baseline_options = MappingProxyType(
        {
            # Planned per episode from the window and the reference
            # (ShrinkBloom.window_schedule): shrink at 0.2 rad/s (faster when time is
            # short) just enough to pass the window with 6 cm to spare, hold, bloom back by
            # as much at 0.2 rad/s once the team is clear of it.
            "shrink-bloom": {"window_alpha": 0.2, "window_margin": 0.06},
        }
    )

    def parse(self, reference: Mapping[str, Any], goal: Mapping[str, Any]) -> None:
        check_keys(goal, GOAL_KEYS, "task.goal")
        check_keys(reference, REFERENCE_KEYS, "task.reference")
        self.ranges: dict[str, tuple[float, float]] = {}
        for spec, keys, path in (
            (goal, GOAL_KEYS, "task.goal"),
            (reference, REFERENCE_KEYS, "task.reference"),
        ):
            for key in keys:
                low, high = read_range(spec, key, path)
                if key in FIXED and low != high:
                    raise ConfigError(f"{path}.{key}", f"must be a number, got {spec[key]!r}")
                self.ranges[key] = (low, high)
        self._check_ranges()
        self.thickness = self.ranges["thickness"][0]
        self.draw = {key: 0.5 * (low + high) for key, (low, high) in self.ranges.items()}
        self._set_window()

    def _check_ranges(self) -> None:
        r = self.ranges
        if r["half_width"][0] <= self.drone_radius:
            raise ConfigError(
                "task.goal.half_width",
                f"must be > drone radius {self.drone_radius}, got {r['half_width'][0]}",
            )
        for key, path in (("thickness", "task.goal"), ("speed", "task.reference")):
            if r[key][0] <= 0:
                raise ConfigError(f"{path}.{key}", f"must be > 0, got {r[key][0]}")
        for key in ("straight", "start_time"):
            if r[key][0] < 0:
                raise ConfigError(f"task.reference.{key}", f"must be >= 0, got {r[key][0]}")
        if r["x_end"][0] <= r["x_start"][0]:
            raise ConfigError("task.reference.x_end", "must be > x_start")

    def drawn_ranges(self) -> dict[str, tuple[float, float]]:
        """Every setting but the fixed ones (:data:`FIXED`)."""
        return {k: v for k, v in self.ranges.items() if k not in FIXED}

    def set_range(self, key: str, low: float, high: float) -> None:
        """Checked as the task's YAML is; refused (and the range kept) if invalid."""
        if key not in self.drawn_ranges():
            super().set_range(key, low, high)
        before = self.ranges[key]
        self.ranges[key] = read_range({key: [low, high]}, key, "task")
        try:
            self._check_ranges()
        except ConfigError:
            self.ranges[key] = before
            raise

    def _set_window(self) -> None:
        self.window_x = self.draw["window_x"]
        self.window_y = self.draw["window_y"]
        self.half_width = self.draw["half_width"]

    def new_episode(self, rng: np.random.Generator) -> GapPath:
        """Draw the window and the path (in a fixed order; fixed values draw nothing)."""
        for key, (low, high) in self.ranges.items():
            self.draw[key] = low if low == high else float(rng.uniform(low, high))
        self._set_window()
        d = self.draw
        dx = d["x_end"] - d["x_start"]
        start = self.start + np.array([d["x_start"], 0.0, 0.0])
        return GapPath(
            start=start,
            t0=d["start_time"],
            duration=1.875 * dx / d["speed"],  # minimum jerk: peak = 1.875 × mean speed
            dx=dx,
            x_straight=self.window_x - d["straight"],
            x_leave=self.window_x + d["straight"],
            approach=np.array([self.window_y - start[1], d["height"]]),
            leave=np.array([d["end_y"], 0.0]),
        )

    def half_extent(self, drone_pos: Array) -> float:
        """Largest drone distance from the window's centre line + drone radius (m)."""
        return float(np.abs(drone_pos[:, 1] - self.window_y).max() + self.drone_radius)

    def goal_vector(self, t: float, payload_pos: Array, drone_pos: Array) -> Array:
        """``(window_x − p_x, half_width, team half extent)``."""
        return np.array(
            [self.window_x - payload_pos[0], self.half_width, self.half_extent(drone_pos)]
        )

    def formation_error(self, t: float, payload_pos: Array, drone_pos: Array) -> float:
        """The mean over drones of each drone's excess lateral reach over the window's half
        width (``|y_i − y_w| + r − half_width``, when positive) while the payload is within
        ``GAP_LOOKAHEAD`` + the resting radius of the window.

        Each drone's own excess (not only the widest drone's) gives every drone a share
        of the signal, and the lookahead leaves the team the seconds a shrink takes."""
        if abs(payload_pos[0] - self.window_x) > self.rest_radius + GAP_LOOKAHEAD:
            return 0.0
        reach = np.abs(drone_pos[:, 1] - self.window_y) + self.drone_radius
        return float(np.mean(np.maximum(0.0, reach - self.half_width)))

    def wall_hits(self, drone_pos: Array, margin: float = 0.0) -> NDArray[np.bool_]:
        """Which drones touch a wall of the window. ``margin`` (m) thickens the walls and
        narrows the window by that much (for planning)."""
        pos = np.asarray(drone_pos, dtype=float)
        reach = self.thickness / 2 + self.drone_radius + margin
        near = np.abs(pos[..., 0] - self.window_x) < reach
        outside = np.abs(pos[..., 1] - self.window_y) > (
            self.half_width - self.drone_radius - margin
        )
        return near & outside

    def _wall_positions(self) -> list[list[float]]:
        """Centres of the two wall boxes of the current window (``+y`` side first)."""
        offset = self.half_width + _WALL_LENGTH / 2
        return [
            [self.window_x, self.window_y + side * offset, _WALL_HEIGHT / 2] for side in (1, -1)
        ]

    def add_obstacles(self, spec: mujoco.MjSpec) -> None:
        """Visual walls of the window (collisions are checked geometrically)."""
        for name, pos in zip(WALL_NAMES, self._wall_positions(), strict=True):
            spec.worldbody.add_geom(
                name=name,
                type=mujoco.mjtGeom.mjGEOM_BOX,
                pos=pos,
                size=[self.thickness / 2, _WALL_LENGTH / 2, _WALL_HEIGHT / 2],
                contype=0,
                conaffinity=0,
                rgba=[0.6, 0.6, 0.65, 0.5],
            )

    def place_obstacles(self, model: mujoco.MjModel) -> None:
        """Move the walls of ``model`` (built by :meth:`add_obstacles`) to this episode's
        window; the next ``mj_forward`` (the simulator's reset) updates what is rendered."""
        for name, pos in zip(WALL_NAMES, self._wall_positions(), strict=True):
            geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)
            if geom < 0:
                raise ValueError(f"model has no geom {name!r}: build it with add_obstacles")
            model.geom_pos[geom] = pos
