"""Validated configuration of an RCDPR system: m quadrotors carrying a rigid payload on cables.

Maths and notation follow Masone et al., "Cooperative Transportation of a Payload using
Quadrotors: a Reconfigurable Cable-Driven Parallel Robot". Conventions: world z up, SI units,
payload frame L at O_L (the centre of the payload box), attachments b_i^L in L, cable i runs
from its attachment B_i *up* to drone i, and ``cable_dirs`` are the unit vectors n_i in L at
the initial (identity-rotation) pose.

Every config object is a frozen dataclass validated in ``__post_init__`` (so
``dataclasses.replace`` re-validates). Array fields accept any array-like and are stored as
read-only float64 numpy arrays. Invalid values raise :class:`ConfigError`, whose message starts
with the dotted path of the offending field in the YAML schema (e.g. ``system.tension.t_max``).
"""

from __future__ import annotations

import copy
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import MISSING, dataclass, field, fields, is_dataclass
from pathlib import Path
from typing import Any, ClassVar, Literal, get_args

import numpy as np
import yaml

from rcdpr_env.validation import (
    ConfigError,
    UnknownKeyError,
    check_keys,
    load_yaml,
    parse_override,
    store,
)
from rcdpr_env.validation import choice as _choice
from rcdpr_env.validation import number as _number
from rcdpr_env.validation import positive as _positive

__all__ = [
    "DOF_NAMES",
    "DroneConfig",
    "GainsConfig",
    "PayloadConfig",
    "SystemConfig",
    "TensionConfig",
    "TimingConfig",
    "config_dir",
    "load_system_config",
    "solid_box_inertia",
    "system_config_from_dict",
    "system_config_to_dict",
]

DroneController = Literal["geometric", "near_hover"]
CableModel = Literal["slack", "rigid"]
Integrator = Literal["implicitfast", "Euler", "RK4"]
DroneYaw = Literal["fixed"]
Layout = Literal["ring", "corners", "explicit"]
TensionSolverName = Literal["osqp", "dual_newton"]
Backend = Literal["numpy", "numba"]

DOF_NAMES: tuple[str, ...] = ("x", "y", "z", "roll", "pitch", "yaw")
"""Canonical order of the payload task-space DoF (rows of the 6x6 identity)."""

MAX_PHYSICS_DT = 0.010
"""s; the largest physics step admitted. The convergence study
(``benchmarks/physics_step.py``) measured every step up to 10 ms stable on the paper's
scenarios, the tasks' baselines and random actions; 1 ms, the default, is the largest whose
metrics stay within 5 % of a 0.5 ms reference (2 ms: within 6.4 %; 5 ms: within 23 %)."""
_MAX_CABLE_ANGLE_DEG = 85.0  # near-horizontal cables cannot hold the payload up
_GEOM_TOL = 1e-9  # m; slack for points lying exactly on the box surface
_MIN_ATTACH_SPACING = 1e-6  # m; closer attachments are treated as duplicates
_UNIT_TOL = 1e-12  # vectors this close to unit norm are kept bit-for-bit (exact round trips)


# ----------------------------------------------------------------------------- value helpers


def _fmt(value: object) -> str:
    """Compact text of a number or array for error messages."""
    return str(np.round(np.asarray(value, dtype=np.float64), 6).tolist())


def _array(value: object, shape: tuple[int | None, ...], path: str) -> np.ndarray:
    """A read-only float64 copy of ``value`` with ``shape`` (None matches any length >= 1)."""
    wanted = str(tuple("m" if dim is None else dim for dim in shape)).replace("'", "")
    try:
        array = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ConfigError(path, f"must be numeric with shape {wanted}, got {value!r}") from None
    if (
        array.ndim != len(shape)
        or array.size == 0
        or any(dim not in (None, got) for dim, got in zip(shape, array.shape, strict=True))
    ):
        raise ConfigError(path, f"must have shape {wanted}, got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ConfigError(path, f"must contain only finite numbers, got {_fmt(array)}")
    array.flags.writeable = False
    return array


def _positive_array(value: object, shape: tuple[int | None, ...], path: str) -> np.ndarray:
    array = _array(value, shape, path)
    if np.any(array <= 0.0):
        raise ConfigError(path, f"all entries must be > 0, got {_fmt(array)}")
    return array


def _frozen(array: np.ndarray) -> np.ndarray:
    array.flags.writeable = False
    return array


def solid_box_inertia(mass: float, box_size: Any) -> np.ndarray:
    """Inertia (3, 3) of a homogeneous box about its centre: m/12 * (b^2 + c^2) etc."""
    a2, b2, c2 = np.square(np.asarray(box_size, dtype=np.float64))
    return _frozen(np.diag([b2 + c2, a2 + c2, a2 + b2]) * (float(mass) / 12.0))


def _validated_inertia(value: object, path: str) -> np.ndarray:
    """Symmetric, positive definite inertia whose principal moments obey the triangle rule."""
    inertia = _array(value, (3, 3), path)
    scale = float(np.max(np.abs(inertia)))
    if float(np.max(np.abs(inertia - inertia.T))) > 1e-9 * scale:
        raise ConfigError(path, f"must be symmetric within 1e-9 relative, got {_fmt(inertia)}")
    inertia = _frozen((inertia + inertia.T) / 2.0)
    moments = np.linalg.eigvalsh(inertia)  # ascending
    if moments[0] <= 0.0:
        raise ConfigError(path, f"must be positive definite, got eigenvalues {_fmt(moments)}")
    if moments[0] + moments[1] < moments[2] * (1.0 - 1e-9):
        raise ConfigError(
            path,
            f"principal moments {_fmt(moments)} must satisfy the triangle inequality "
            "I1 + I2 >= I3 (a physical body cannot violate it)",
        )
    return inertia


# ----------------------------------------------------------------------------- dataclasses


class _ArrayFieldsEq:
    """Field-wise equality that compares numpy array fields by shape and value."""

    __dataclass_fields__: ClassVar[dict[str, Any]]

    def __eq__(self, other: object) -> bool:
        if type(other) is not type(self):
            return NotImplemented
        return all(
            _values_equal(getattr(self, f.name), getattr(other, f.name)) for f in fields(self)
        )


def _values_equal(a: Any, b: Any) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return bool(np.array_equal(a, b))
    return bool(a == b)


@dataclass(frozen=True, eq=False, kw_only=True)
class PayloadConfig(_ArrayFieldsEq):
    """Rigid box payload; its geometry bounds the attachment points, its inertia the dynamics.

    ``inertia`` is explicit here (the YAML loader defaults it to :func:`solid_box_inertia`), so
    ``replace(p, mass=2.0)`` keeps the old inertia; pass a new one to change it.
    """

    mass: float
    box_size: np.ndarray  # (3,) full extents, box centred at O_L
    com: np.ndarray = field(default_factory=lambda: np.zeros(3))  # (3,) in L, inside the box
    inertia: np.ndarray  # (3, 3) about the COM, in L axes (see solid_box_inertia)

    def __post_init__(self) -> None:
        path = "system.payload"
        store(self, "mass", _positive(self.mass, f"{path}.mass"))
        box = _positive_array(self.box_size, (3,), f"{path}.box_size")
        store(self, "box_size", box)
        com = _array(self.com, (3,), f"{path}.com")
        if np.any(np.abs(com) > box / 2.0 + _GEOM_TOL):
            raise ConfigError(
                f"{path}.com", f"must lie inside the box |com| <= {_fmt(box / 2)}, got {_fmt(com)}"
            )
        store(self, "com", com)
        store(self, "inertia", _validated_inertia(self.inertia, f"{path}.inertia"))


@dataclass(frozen=True, eq=False, kw_only=True)
class DroneConfig(_ArrayFieldsEq):
    """One quadrotor of the (homogeneous) team; thrust must at least lift the drone itself."""

    mass: float
    inertia: np.ndarray  # (3,) diagonal, kg m^2
    radius: float  # collision / visual radius, m
    max_thrust: float  # N, checked against mass * gravity in SystemConfig
    max_torque: np.ndarray  # (3,) N m

    def __post_init__(self) -> None:
        path = "system.drone"
        store(self, "mass", _positive(self.mass, f"{path}.mass"))
        store(self, "inertia", _positive_array(self.inertia, (3,), f"{path}.inertia"))
        store(self, "radius", _positive(self.radius, f"{path}.radius"))
        store(self, "max_thrust", _positive(self.max_thrust, f"{path}.max_thrust"))
        store(self, "max_torque", _positive_array(self.max_torque, (3,), f"{path}.max_torque"))


@dataclass(frozen=True, eq=False, kw_only=True)
class TensionConfig(_ArrayFieldsEq):
    """Admissible cable tensions t_min <= t <= t_max (cables can pull, never push).

    ``solver`` picks the tension-distribution solver: ``osqp`` (the reference) or
    ``dual_newton`` (exact and faster; see ``rcdpr_env.core.tension``).
    """

    t_min: float
    t_max: float
    solver: TensionSolverName = "osqp"

    def __post_init__(self) -> None:
        t_min = _number(self.t_min, "system.tension.t_min")
        if t_min < 0.0:
            raise ConfigError("system.tension.t_min", f"must be >= 0, got {t_min:g}")
        t_max = _number(self.t_max, "system.tension.t_max")
        if t_max <= t_min:
            raise ConfigError("system.tension.t_max", f"must be > t_min = {t_min:g}, got {t_max:g}")
        store(self, "t_min", t_min)
        store(self, "t_max", t_max)
        _choice(self.solver, get_args(TensionSolverName), "system.tension.solver")

    @property
    def t_mid(self) -> float:
        """Centre of the tension interval, the natural target of the tension distribution."""
        return (self.t_min + self.t_max) / 2.0


def _gain6(value: object, path: str) -> np.ndarray:
    """Expand a scalar, a 6-list or {pos: s, rot: s} into positive (6,) task-space gains."""
    if isinstance(value, Mapping):
        check_keys(value, ("pos", "rot"), path, required=("pos", "rot"))
        pos = np.broadcast_to(_array(value["pos"], (), f"{path}.pos"), 3)
        rot = np.broadcast_to(_array(value["rot"], (), f"{path}.rot"), 3)
        value = np.concatenate([pos, rot])
    elif not isinstance(value, (list, tuple, np.ndarray)):
        value = np.full(6, _number(value, path))
    return _positive_array(value, (6,), path)


@dataclass(frozen=True, eq=False, kw_only=True)
class GainsConfig(_ArrayFieldsEq):
    """Controller gains: payload task space (eq. 23: K2 = kp, K1 = kd) and drone loops."""

    payload_kp: np.ndarray = field(default_factory=lambda: np.full(6, 16.0))  # K2, (6,)
    payload_kd: np.ndarray = field(default_factory=lambda: np.full(6, 8.0))  # K1, (6,)
    drone_kp: float = 25.0  # k2, position gain per unit mass, 1/s^2
    drone_kd: float = 10.0  # k1, velocity gain per unit mass, 1/s
    att_kR: float = 2.0  # noqa: N815  (geometric attitude gain, N m/rad)
    att_kOmega: float = 0.25  # noqa: N815  (geometric rate gain, N m s/rad)
    hover_kp: float = 100.0  # near-hover attitude gain, 1/s^2
    hover_kd: float = 20.0  # near-hover rate gain, 1/s

    def __post_init__(self) -> None:
        for f in fields(self):
            path = f"system.gains.{f.name}"
            value = getattr(self, f.name)
            if f.name in ("payload_kp", "payload_kd"):
                store(self, f.name, _gain6(value, path))
            else:
                store(self, f.name, _positive(value, path))


@dataclass(frozen=True, eq=False, kw_only=True)
class TimingConfig(_ArrayFieldsEq):
    """Physics step and control period; the controller runs every ``substeps`` physics steps."""

    physics_dt: float = 0.001
    control_dt: float = 0.01
    integrator: Integrator = "implicitfast"

    def __post_init__(self) -> None:
        path = "system.timing"
        physics_dt = _number(self.physics_dt, f"{path}.physics_dt")
        if not 0.0 < physics_dt <= MAX_PHYSICS_DT:
            raise ConfigError(
                f"{path}.physics_dt",
                f"must be in (0, {MAX_PHYSICS_DT}] s (larger steps were not studied; "
                f"benchmarks/physics_step.py), got {physics_dt:g}",
            )
        control_dt = _number(self.control_dt, f"{path}.control_dt")
        ratio = control_dt / physics_dt
        if round(ratio) < 1 or abs(ratio - round(ratio)) > 1e-9:
            raise ConfigError(
                f"{path}.control_dt",
                f"must be an integer multiple (>= 1) of physics_dt = {physics_dt:g} s within 1e-9,"
                f" got {control_dt:g}",
            )
        store(self, "physics_dt", physics_dt)
        store(self, "control_dt", control_dt)
        _choice(self.integrator, get_args(Integrator), f"{path}.integrator")

    @property
    def substeps(self) -> int:
        """Physics steps per control step."""
        return round(self.control_dt / self.physics_dt)


_SECTIONS: dict[str, type] = {
    "payload": PayloadConfig,
    "drone": DroneConfig,
    "tension": TensionConfig,
    "gains": GainsConfig,
    "timing": TimingConfig,
}


BACKEND_ENV = "RCDPR_BACKEND"


def default_backend() -> Backend:
    """The backend of configs that do not set one: ``$RCDPR_BACKEND``, else ``numba``."""
    value = os.environ.get(BACKEND_ENV, "numba")
    if value not in get_args(Backend):
        raise ConfigError(BACKEND_ENV, f"must be one of {get_args(Backend)}, got {value!r}")
    return value  # type: ignore[return-value]


@dataclass(frozen=True, eq=False, kw_only=True)
class SystemConfig(_ArrayFieldsEq):
    """The whole RCDPR: payload, m identical drones, their cables and the control task.

    Error paths for the per-cable arrays use the YAML names (``system.team.attach_points``,
    ``system.team.cable_length``, ``system.team.cable_dirs``).
    """

    payload: PayloadConfig
    drone: DroneConfig
    tension: TensionConfig
    gains: GainsConfig = field(default_factory=GainsConfig)
    timing: TimingConfig = field(default_factory=TimingConfig)
    attach_points: np.ndarray  # (m, 3) b_i in L, inside or on the box
    cable_lengths: np.ndarray  # (m,) m
    cable_dirs: np.ndarray  # (m, 3) unit n_i in L at the initial pose, n_z > 0
    task_dofs: tuple[str, ...] = DOF_NAMES  # controlled payload DoF, canonical order
    drone_controller: DroneController = "geometric"
    cable_model: CableModel = "slack"
    gravity: float = 9.81
    initial_position: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    td_relax_weight: float = 1e4  # weight of the tension-distribution slack variables
    drone_yaw: DroneYaw = "fixed"  # desired drone yaw is held at 0
    # Control-tick implementation: one compiled numba call (rcdpr_env.sim.compiled_tick,
    # the default: same maths, compiled dual-Newton tension solver) or the numpy core
    # (the readable reference, with tension.solver choosing OSQP or dual Newton). When a
    # config does not set it, the RCDPR_BACKEND environment variable may (default numba).
    backend: Backend = field(default_factory=default_backend)

    def __post_init__(self) -> None:
        for name, cls in _SECTIONS.items():
            if not isinstance(getattr(self, name), cls):
                raise ConfigError(f"system.{name}", f"must be a {cls.__name__}")
        self._validate_task_dofs()
        _choice(self.drone_controller, get_args(DroneController), "system.drone_controller")
        _choice(self.cable_model, get_args(CableModel), "system.cable_model")
        _choice(self.drone_yaw, get_args(DroneYaw), "system.drone_yaw")
        _choice(self.backend, get_args(Backend), "system.backend")
        store(self, "gravity", _positive(self.gravity, "system.gravity"))
        store(self, "td_relax_weight", _positive(self.td_relax_weight, "system.td_relax_weight"))
        store(
            self, "initial_position", _array(self.initial_position, (3,), "system.initial_position")
        )
        self._validate_cables()
        m, n = self.num_drones, self.num_task_dofs
        if m < n:
            raise ConfigError(
                "system.team.num_drones",
                f"must be >= len(system.task_dofs) = {n} (m < n leaves the task "
                f"under-actuated), got {m}",
            )
        weight = self.drone.mass * self.gravity
        if self.drone.max_thrust <= weight:
            raise ConfigError(
                "system.drone.max_thrust",
                f"must be > drone mass * gravity = {weight:g} N, got {self.drone.max_thrust:g}",
            )

    def _validate_task_dofs(self) -> None:
        path = "system.task_dofs"
        dofs = self.task_dofs
        if isinstance(dofs, str) or not isinstance(dofs, Sequence) or not dofs:
            raise ConfigError(path, f"must be a non-empty list from {DOF_NAMES}, got {dofs!r}")
        for i, dof in enumerate(dofs):
            _choice(dof, DOF_NAMES, f"{path}[{i}]")
        if len(set(dofs)) != len(dofs):
            raise ConfigError(path, f"must not contain duplicates, got {list(dofs)}")
        canonical = tuple(d for d in DOF_NAMES if d in dofs)
        if tuple(dofs) != canonical:
            raise ConfigError(
                path,
                f"must be in canonical order {DOF_NAMES}, got {list(dofs)} (use {list(canonical)})",
            )
        store(self, "task_dofs", canonical)

    def _validate_cables(self) -> None:
        path = "system.team"
        points = _array(self.attach_points, (None, 3), f"{path}.attach_points")
        half = self.payload.box_size / 2.0
        for i, point in enumerate(points):
            if np.any(np.abs(point) > half + _GEOM_TOL):
                raise ConfigError(
                    f"{path}.attach_points[{i}]",
                    f"must lie inside or on the payload box |b| <= {_fmt(half)}, got {_fmt(point)}",
                )
        gaps = np.linalg.norm(points[:, None, :] - points[None, :, :], axis=-1)
        close = np.argwhere(np.triu(gaps <= _MIN_ATTACH_SPACING, k=1))
        if close.size:
            i, j = close[0]
            raise ConfigError(
                f"{path}.attach_points[{j}]",
                f"must be > {_MIN_ATTACH_SPACING:g} m from every other attachment, but "
                f"coincides with attach_points[{i}] = {_fmt(points[i])}",
            )
        lengths = _array(self.cable_lengths, (None,), f"{path}.cable_length")
        dirs = np.array(_array(self.cable_dirs, (None, 3), f"{path}.cable_dirs"))
        for name, array in (("cable_length", lengths), ("cable_dirs", dirs)):
            if len(array) != len(points):
                raise ConfigError(
                    f"{path}.{name}",
                    f"must have one entry per drone (num_drones = {len(points)}), got {len(array)}",
                )
        for i, length in enumerate(lengths):
            if length <= 0.0:
                raise ConfigError(f"{path}.cable_length[{i}]", f"must be > 0, got {length:g}")
        for i, direction in enumerate(dirs):
            norm = float(np.linalg.norm(direction))
            if norm < 1e-12:
                raise ConfigError(
                    f"{path}.cable_dirs[{i}]", f"must be a non-zero vector, got {_fmt(direction)}"
                )
            if abs(norm - 1.0) > _UNIT_TOL:
                dirs[i] = direction / norm
            if dirs[i, 2] <= 0.0:
                raise ConfigError(
                    f"{path}.cable_dirs[{i}]",
                    f"must point upward from its attachment (n_z > 0), got {_fmt(direction)}",
                )
        store(self, "attach_points", points)
        store(self, "cable_lengths", lengths)
        store(self, "cable_dirs", _frozen(dirs))

    @property
    def num_drones(self) -> int:
        """m, the number of drones (= cables)."""
        return int(self.attach_points.shape[0])

    @property
    def num_task_dofs(self) -> int:
        """n, the number of controlled payload DoF."""
        return len(self.task_dofs)

    @property
    def selection(self) -> np.ndarray:
        """(n, 6) selection matrix S: rows of the 6x6 identity for the task DoF, in order."""
        return _frozen(np.eye(6)[[DOF_NAMES.index(d) for d in self.task_dofs]])

    @property
    def drone_radius(self) -> float:
        """Collision / visual radius of each drone, m."""
        return self.drone.radius


# ----------------------------------------------------------------------------- YAML schema

_TEAM_KEYS = (
    "num_drones",
    "layout",
    "attach_scale",
    "cable_length",
    "cable_angle_deg",
    "cable_twist_deg",
    "attach_points",
    "cable_dirs",
)
_CABLE_FIELDS = ("attach_points", "cable_lengths", "cable_dirs")  # built from the team section
_SCHEMA: dict[str, tuple[str, ...]] = {
    "": ("team", *(f.name for f in fields(SystemConfig) if f.name not in _CABLE_FIELDS)),
    "team": _TEAM_KEYS,
    **{name: tuple(f.name for f in fields(cls)) for name, cls in _SECTIONS.items()},
}
_REQUIRED_TOP = ("payload", "drone", "tension", "team")


def _layout_points(team: Mapping[str, Any], layout: str, box_size: np.ndarray) -> np.ndarray:
    """Attachment points of the ``ring`` or ``corners`` layout, on the box's top face."""
    path = "system.team"
    m = team["num_drones"]
    if isinstance(m, bool) or not isinstance(m, int) or m < 1:
        raise ConfigError(f"{path}.num_drones", f"must be an integer >= 1, got {m!r}")
    scale = _number(team.get("attach_scale", 1.0), f"{path}.attach_scale")
    if not 0.0 < scale <= 1.0:
        raise ConfigError(f"{path}.attach_scale", f"must be in (0, 1], got {scale:g}")
    half = box_size / 2.0
    if layout == "ring":
        theta = 2.0 * np.pi * np.arange(m) / m
        xy = np.column_stack([half[0] * np.cos(theta), half[1] * np.sin(theta)])
    elif m == 4:  # corners, counter-clockwise from (+x, +y)
        xy = half[:2] * np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])
    else:
        raise ConfigError(f"{path}.num_drones", f"layout 'corners' requires exactly 4, got {m}")
    return np.column_stack([scale * xy, np.full(m, half[2])])


def _angled_dirs(points: np.ndarray, team: Mapping[str, Any]) -> np.ndarray:
    """Cable directions at ``cable_angle_deg`` from +z, azimuth radial +/- the alternating twist."""
    path = "system.team"
    angle = _number(team["cable_angle_deg"], f"{path}.cable_angle_deg")
    if not 0.0 <= angle < _MAX_CABLE_ANGLE_DEG:
        raise ConfigError(
            f"{path}.cable_angle_deg",
            f"must be in [0, {_MAX_CABLE_ANGLE_DEG:g}) deg, got {angle:g}",
        )
    twist = math.radians(_number(team.get("cable_twist_deg", 0.0), f"{path}.cable_twist_deg"))
    polar = math.radians(angle)
    azimuth = np.arctan2(points[:, 1], points[:, 0]) + twist * (-1.0) ** np.arange(len(points))
    return np.column_stack(
        [
            math.sin(polar) * np.cos(azimuth),
            math.sin(polar) * np.sin(azimuth),
            np.full(len(points), math.cos(polar)),
        ]
    )


def _team_arrays(team_raw: object, box_size: np.ndarray) -> tuple[np.ndarray, Any, Any]:
    """Resolve the team section into (attach_points, cable_lengths, cable_dirs)."""
    path = "system.team"
    team = check_keys(team_raw, _TEAM_KEYS, path, required=("layout", "cable_length"))
    layout = _choice(team["layout"], get_args(Layout), f"{path}.layout")
    given_dirs = layout == "explicit" and "cable_dirs" in team
    unused: tuple[str, ...] = ("attach_scale",)
    required: tuple[str, ...] = ("attach_points", "cable_angle_deg")
    if layout != "explicit":
        unused, required = ("attach_points", "cable_dirs"), ("num_drones", "cable_angle_deg")
    elif given_dirs:
        unused, required = (
            ("attach_scale", "cable_angle_deg", "cable_twist_deg"),
            ("attach_points",),
        )
    context = f"layout {layout!r}" + (" with cable_dirs" if given_dirs else "")
    for key in unused:
        if key in team:
            raise ConfigError(f"{path}.{key}", f"is not used with {context}; remove it")
    for key in required:
        if key not in team:
            raise ConfigError(f"{path}.{key}", f"is required with {context}")

    if layout == "explicit":
        points = _array(team["attach_points"], (None, 3), f"{path}.attach_points")
        if "num_drones" in team and team["num_drones"] != len(points):
            raise ConfigError(
                f"{path}.num_drones",
                f"must equal len(system.team.attach_points) = {len(points)}, "
                f"got {team['num_drones']!r}",
            )
    else:
        points = _layout_points(team, layout, box_size)
    lengths = team["cable_length"]
    if not isinstance(lengths, (list, tuple, np.ndarray)):
        lengths = np.full(len(points), _number(lengths, f"{path}.cable_length"))
    dirs = team["cable_dirs"] if given_dirs else _angled_dirs(points, team)
    return points, lengths, dirs


def _unwrap(data: object, required: Sequence[str] = ()) -> Mapping[str, Any]:
    """The system mapping, with or without its top-level ``system:`` key; keys checked."""
    if isinstance(data, Mapping) and set(data) == {"system"}:
        data = data["system"]
    return check_keys(data, _SCHEMA[""], "system", required=required)


def system_config_from_dict(data: Mapping[str, Any]) -> SystemConfig:
    """Build and validate a SystemConfig from a plain (YAML-shaped) mapping."""
    raw = _unwrap(data, _REQUIRED_TOP)
    payload_raw = dict(
        check_keys(
            raw["payload"], _SCHEMA["payload"], "system.payload", required=("mass", "box_size")
        )
    )
    if "inertia" not in payload_raw:  # default: homogeneous solid box
        payload_raw["inertia"] = solid_box_inertia(
            _positive(payload_raw["mass"], "system.payload.mass"),
            _positive_array(payload_raw["box_size"], (3,), "system.payload.box_size"),
        )
    sections: dict[str, Any] = {"payload": PayloadConfig(**payload_raw)}
    for name in ("drone", "tension", "gains", "timing"):
        cls = _SECTIONS[name]
        required = [
            f.name for f in fields(cls) if f.default is MISSING and f.default_factory is MISSING
        ]
        section = check_keys(raw.get(name, {}), _SCHEMA[name], f"system.{name}", required)
        sections[name] = cls(**section)
    points, lengths, dirs = _team_arrays(raw["team"], sections["payload"].box_size)
    scalars = {k: v for k, v in raw.items() if k not in (*_SECTIONS, "team")}
    return SystemConfig(
        **sections, **scalars, attach_points=points, cable_lengths=lengths, cable_dirs=dirs
    )


def _to_plain(value: object) -> Any:
    """Dataclasses, arrays and tuples as plain dicts, lists and floats (safe for yaml.dump)."""
    if is_dataclass(value) and not isinstance(value, type):
        return {f.name: _to_plain(getattr(value, f.name)) for f in fields(value)}
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (tuple, list)):
        return [_to_plain(item) for item in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def system_config_to_dict(cfg: SystemConfig) -> dict[str, Any]:
    """The config as a YAML-ready dict with an explicit team; loading it gives ``cfg`` back."""
    data = {
        f.name: _to_plain(getattr(cfg, f.name)) for f in fields(cfg) if f.name not in _CABLE_FIELDS
    }
    data["team"] = {
        "num_drones": cfg.num_drones,
        "layout": "explicit",
        "cable_length": cfg.cable_lengths.tolist(),
        "attach_points": cfg.attach_points.tolist(),
        "cable_dirs": cfg.cable_dirs.tolist(),
    }
    return data


# ----------------------------------------------------------------------------- loading


def config_dir() -> Path:
    """The shipped ``configs/`` folder: ``rcdpr_env/configs`` in an installed wheel, the
    repository's top-level ``configs/`` in a checkout (and an editable install)."""
    package = Path(__file__).resolve().parent
    installed = package / "configs"
    return installed if installed.is_dir() else package.parent / "configs"


def _read_source(source: str | Path | Mapping[str, Any]) -> Any:
    """Raw data of a mapping (deep-copied), a YAML file, or a shipped config's bare name."""
    if isinstance(source, Mapping):
        return copy.deepcopy(dict(source))
    path = Path(source)
    if (
        not path.is_file()
        and isinstance(source, str)
        and path.suffix == ""
        and len(path.parts) == 1
    ):
        systems = config_dir() / "systems"
        path = systems / f"{source}.yaml"
        if not path.is_file():
            names = ", ".join(sorted(p.stem for p in systems.glob("*.yaml")))
            raise ConfigError("system", f"no system config named {source!r}; shipped: {names}")
    with path.open(encoding="utf-8") as stream:
        try:
            return load_yaml(stream)
        except yaml.YAMLError as exc:
            raise ConfigError("system", f"{path} is not valid YAML: {exc}") from None


def _apply_override(raw: dict[str, Any], key: str, value: object) -> None:
    """Set ``raw[dotted.key] = value``, creating absent sections; unknown keys are errors."""
    parts = key.removeprefix("system.").split(".")
    node, section = raw, ""
    for depth, part in enumerate(parts):
        where = ".".join(["system", *parts[:depth]])
        allowed = _SCHEMA[section]
        if part not in allowed:
            raise UnknownKeyError(
                f"{where}.{part}",
                f"override {key!r}: unknown key; allowed keys: {', '.join(sorted(allowed))}",
            )
        if depth == len(parts) - 1:
            node[part] = value
            return
        if part not in _SCHEMA:
            raise ConfigError(f"{where}.{part}", f"override {key!r}: {part!r} has no sub-keys")
        child = node.setdefault(part, {})
        if not isinstance(child, dict):
            raise ConfigError(f"{where}.{part}", f"must be a mapping, got {type(child).__name__}")
        node, section = child, part


def load_system_config(
    source: str | Path | Mapping[str, Any],
    overrides: Sequence[str] | Mapping[str, object] | None = None,
) -> SystemConfig:
    """Load a SystemConfig from a YAML path, a shipped name ("paper_sim") or a dict.

    ``overrides`` are ``"dotted.key=value"`` strings (the value read as YAML by
    :func:`rcdpr_env.validation.load_yaml`) or a mapping of dotted keys to values, applied
    to the raw data before validation.
    """
    raw = dict(_unwrap(_read_source(source)))
    if isinstance(overrides, str):
        overrides = [overrides]
    items: list[tuple[str, object]] = []
    if isinstance(overrides, Mapping):
        items.extend(overrides.items())
    else:
        items.extend(parse_override(text) for text in overrides or ())
    for key, value in items:
        _apply_override(raw, key, value)
    return system_config_from_dict(raw)
