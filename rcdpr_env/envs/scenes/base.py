"""What every task's scene is: the :class:`Scene` interface and the parsing it shares.

A scene puts a task around the team for one episode at a time: the payload reference,
the goal the agents observe (3 entries), the distance from the goal shape, and the
obstacles. Each task is one module of this package with its parameter records, parsed
and checked when the env is made (an unknown or bad key names its field); the task's
values live in its YAML (``configs/tasks/<task>.yaml``) and nowhere else.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType
from typing import Any, ClassVar

import mujoco
import numpy as np
from numpy.typing import NDArray

from rcdpr_env.config import SystemConfig
from rcdpr_env.core.geometry import Array
from rcdpr_env.sim.references import ReferenceSource
from rcdpr_env.validation import ConfigError, check_keys, number


def formation_radius(payload_pos: Array, drone_pos: Array) -> float:
    """Mean horizontal distance of the drones from the payload origin (m)."""
    d = drone_pos[:, :2] - payload_pos[:2]
    return float(np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1]).mean())  # np.linalg.norm's sums


def required(spec: Mapping[str, Any], key: str, path: str) -> Any:
    """``spec[key]``, which the task's YAML must give."""
    value = spec.get(key)
    if value is None:
        raise ConfigError(f"{path}.{key}", "missing (the task's YAML gives every setting)")
    return value


def read_range(spec: Mapping[str, Any], key: str, path: str) -> tuple[float, float]:
    """A ``[low, high]`` pair, or a scalar as the pair ``(value, value)``."""
    value = required(spec, key, path)
    pair = value if isinstance(value, (list, tuple)) else (value, value)
    if len(pair) != 2:
        raise ConfigError(f"{path}.{key}", f"must be a number or a [low, high] pair, got {value!r}")
    low, high = (number(v, f"{path}.{key}") for v in pair)
    if not low <= high:
        raise ConfigError(f"{path}.{key}", f"must be finite with low <= high, got {value!r}")
    return low, high


def read_vector(
    spec: Mapping[str, Any], key: str, size: int, path: str, low: float, ordered: bool = False
) -> Array:
    """``size`` finite numbers >= ``low`` (non-decreasing with ``ordered``)."""
    value = required(spec, key, path)
    where = f"{path}.{key}"
    if not isinstance(value, (list, tuple)) or len(value) != size:
        raise ConfigError(where, f"must be a list of {size} numbers, got {value!r}")
    out = np.array([number(v, where) for v in value])
    if np.any(out < low):
        raise ConfigError(where, f"entries must be >= {low:g}, got {value!r}")
    if ordered and np.any(np.diff(out) < 0):
        raise ConfigError(where, f"must be [low, high] with low <= high, got {value!r}")
    return out


class Scene:
    """A task's reference, goal and obstacles, re-drawn at every reset.

    Subclasses (one per task module) parse their ``reference`` and ``goal`` mappings in
    :meth:`parse` and implement :meth:`new_episode`, :meth:`goal_vector` and
    :meth:`formation_error`; a task without obstacles keeps the methods below. The class
    attributes say what the rest of the project needs to know of the task.
    """

    task: ClassVar[str] = ""
    """The task's name, as registered (:func:`rcdpr_env.envs.scenes.register_task`)."""
    summary: ClassVar[str] = ""
    """One or two sentences for the env card's list of tasks."""
    cost_term: ClassVar[str] = "tension_balance"
    """The reward term whose unweighted value is the task's cost (curves, benchmarks)."""
    baseline_options: ClassVar[Mapping[str, Mapping[str, Any]]] = MappingProxyType({})
    """The baselines that need this task's settings, each with its keyword options
    (:func:`rcdpr_agents.baselines.make_baseline`): the task runs these besides the
    baselines that run on every task."""
    oracle_motions: ClassVar[tuple[str, ...]] = ()
    """Baselines the privileged oracle plays ahead beside its constant shapes
    (:func:`rcdpr_agents.oracle.oracle_for`): motions that follow the task's disturbance."""
    measured_randomize: ClassVar[Mapping[str, float] | None] = None
    """The largest ``randomize`` spreads the task's results were measured on (None: the
    task config's own limits); a larger one is refused at construction, saying why."""
    measured_disturbance: ClassVar[Mapping[str, tuple[float, float]] | None] = None
    """The ``task.disturbance`` ranges the task's results were measured on (None: any
    valid range); a range reaching outside one is refused at construction, saying why."""

    def __init__(
        self,
        reference: Mapping[str, Any],
        goal: Mapping[str, Any],
        system: SystemConfig,
        disturbance: Mapping[str, Any] = MappingProxyType({}),
    ) -> None:
        self.system = system
        """The team the task is flown with (its geometry, payload and bounds)."""
        self.start = np.asarray(system.initial_position, dtype=float)
        rest_dirs = np.asarray(system.cable_dirs, dtype=float)
        anchors = (
            np.asarray(system.attach_points) + np.asarray(system.cable_lengths)[:, None] * rest_dirs
        )
        self.rest_radius = formation_radius(np.zeros(3), anchors)
        """The resting team's formation radius (m)."""
        self.drone_radius = system.drone.radius
        self.targets = np.array([self.rest_radius])
        self.parse(reference, goal)
        self.parse_disturbance(disturbance)
        self._check_measured(disturbance)

    def parse(self, reference: Mapping[str, Any], goal: Mapping[str, Any]) -> None:
        """Read and check the task's settings (``task.reference``, ``task.goal``)."""
        raise NotImplementedError

    def parse_disturbance(self, spec: Mapping[str, Any]) -> None:
        """Read and check ``task.disturbance``, what goes wrong in an episode (gusts, a
        fault); a task without one takes no settings there."""
        check_keys(spec, (), "task.disturbance")

    def _check_measured(self, spec: Mapping[str, Any]) -> None:
        for key, (low, high) in (self.measured_disturbance or {}).items():
            got = read_range(spec, key, "task.disturbance")
            if got[0] < low or got[1] > high:
                raise ConfigError(
                    f"task.disturbance.{key}",
                    f"must lie in [{low:g}, {high:g}] on {self.task!r}: its baselines and "
                    f"oracle were measured there, got {spec[key]!r}",
                )

    def drawn_ranges(self) -> dict[str, tuple[float, float]]:
        """The ``task.goal`` / ``task.reference`` settings drawn per episode that
        :meth:`set_range` may move, each with its ``(low, high)`` now (none here)."""
        return {}

    def set_range(self, key: str, low: float, high: float) -> None:
        """Draw the setting ``key`` from ``[low, high]`` from the next episode on, for a
        training curriculum (``train.curriculum``); the episode in flight keeps its draw."""
        drawn = list(self.drawn_ranges())
        raise ConfigError(f"task.{key}", f"must be one of {self.task}'s drawn settings {drawn}")

    def onset(self) -> float:
        """When this episode's disturbance starts (s): a privileged fact, for oracles."""
        return 0.0

    def thrust_shares(self, t: float, num_drones: int) -> Array | None:
        """Each drone's share of its thrust at time t, in (0, 1] (None: all whole). The
        tension distribution is told each cable's upper bound times its drone's share."""
        return None

    def external_forces(self, t: float, num_drones: int) -> tuple[Array, Array] | None:
        """World forces (N) on the payload ``(3,)`` and the drones ``(m, 3)`` at time t,
        held over the env step that starts then (None: none)."""
        return None

    def new_episode(self, rng: np.random.Generator) -> ReferenceSource:
        """Draw this episode's reference (and goal schedule, obstacles)."""
        raise NotImplementedError

    def target_radius(self, t: float) -> float:
        """Formation radius the team should have at time t (the resting one)."""
        return self.rest_radius

    def goal_vector(self, t: float, payload_pos: Array, drone_pos: Array) -> Array:
        """The 3 goal entries every agent observes."""
        raise NotImplementedError

    def formation_error(self, t: float, payload_pos: Array, drone_pos: Array) -> float:
        """Distance from the goal shape (m)."""
        raise NotImplementedError

    def wall_hits(self, drone_pos: Array, margin: float = 0.0) -> NDArray[np.bool_]:
        """Which drones touch an obstacle: bools over ``drone_pos[..., :]``'s leading axes."""
        return np.zeros(np.asarray(drone_pos).shape[:-1], dtype=bool)

    def wall_collision(self, drone_pos: Array) -> bool:
        """True when a drone touches an obstacle."""
        return bool(np.any(self.wall_hits(drone_pos)))

    def add_obstacles(self, spec: mujoco.MjSpec) -> None:
        """Add the obstacles' geoms to the model being built (none by default)."""

    def place_obstacles(self, model: mujoco.MjModel) -> None:
        """Move the obstacles of ``model`` to this episode's places (none by default)."""
