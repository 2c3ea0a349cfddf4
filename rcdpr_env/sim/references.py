"""Payload reference trajectories for the cable-suspended payload (numpy; the
per-tick sample of :class:`SmoothTrajectory6D` is one compiled numba call).

A *reference source* tells the controller where the payload should be at time
``t``: pose, twist and acceleration, all in the world frame (z up, SI units).
The sources mirror the experiments of Masone et al., "Cooperative
Transportation of a Payload using Quadrotors: a Reconfigurable Cable-Driven
Parallel Robot":

* :class:`HoldReference` -- hover the payload at a fixed pose;
* :class:`SmoothTrajectory6D` -- smooth sinusoidal 6-DoF motion (Fig. 3d-e style);
* :class:`MinimumJerkWaypoints` -- rest-to-rest minimum-jerk moves between waypoints;
* :class:`JoypadReference` -- a human pilot's velocity commands (teleoperation
  experiment), sampled, delayed, saturated and filtered into a C^2 position.

Conventions: ``rotation`` is ``W_R_L`` (payload frame to world), ``velocity`` is
``[p_dot, omega]`` and ``acceleration`` is ``[p_ddot, omega_dot]`` with ``omega``
the angular velocity expressed in the WORLD frame (``R_dot = [omega]x R``).
Orientation trajectories are generated in roll-pitch-yaw ``(roll, pitch, yaw)``
with ``R = Rz(yaw) Ry(pitch) Rx(roll)`` and converted exactly to ``omega`` and
``omega_dot`` by :func:`rpy_rates_to_world`.
"""

from __future__ import annotations

import itertools
import math
from bisect import bisect_right
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol, cast, runtime_checkable

import numba
import numpy as np
from numpy.typing import ArrayLike

from rcdpr_env.core.geometry import Array, rotation_from_rpy
from rcdpr_env.validation import number
from rcdpr_env.validation import positive as check_positive

_Vec3 = tuple[float, float, float]

__all__ = [
    "HoldReference",
    "JoypadReference",
    "MinimumJerkWaypoints",
    "PayloadReference",
    "ReferenceSource",
    "SmoothTrajectory6D",
    "make_reference",
    "quintic_smoothstep",
    "rotation_from_rpy",
    "rpy_rates_to_world",
    "scripted_joypad",
]


# --------------------------------------------------------------------------- #
# Data types
# --------------------------------------------------------------------------- #
@dataclass(frozen=True)
class PayloadReference:
    """Desired payload pose, twist and acceleration at one instant (world frame).

    The constructor copies every field into a fresh float64 array, so a reference
    never aliases the internal state of the source that produced it.
    """

    position: np.ndarray  # (3,)
    rotation: np.ndarray  # (3,3)
    velocity: np.ndarray  # (6,) [p_dot, omega]
    acceleration: np.ndarray  # (6,) [p_ddot, omega_dot]

    def __post_init__(self) -> None:
        for name, shape in (
            ("position", (3,)),
            ("rotation", (3, 3)),
            ("velocity", (6,)),
            ("acceleration", (6,)),
        ):
            arr = np.array(getattr(self, name), dtype=np.float64)  # always a copy
            if arr.shape != shape:
                raise ValueError(
                    f"PayloadReference.{name} must have shape {shape}, got {arr.shape}"
                )
            object.__setattr__(self, name, arr)


@runtime_checkable
class ReferenceSource(Protocol):
    """Anything that yields a :class:`PayloadReference` for a time ``t`` (seconds)."""

    def reset(self) -> None:
        """Restore the initial state (stateless sources do nothing)."""
        ...

    def sample(self, t: float) -> PayloadReference:
        """Reference at time ``t``."""
        ...


StackedReferences = tuple[Array, Array, Array, Array]
"""References at T instants: positions (T, 3), rotations (T, 3, 3), twists (T, 6) and
accelerations (T, 6)."""


def sample_stacked(source: ReferenceSource, times: Sequence[float]) -> StackedReferences:
    """``source.sample(t)`` for every time, stacked (:data:`StackedReferences`). A source
    with a ``sample_stacked`` method of its own (a compiled one) answers in one call."""
    stacked = getattr(source, "sample_stacked", None)
    if stacked is not None:
        return cast(StackedReferences, stacked(times))
    refs = [source.sample(t) for t in times]
    return (
        np.array([r.position for r in refs]),
        np.array([r.rotation for r in refs]),
        np.array([r.velocity for r in refs]),
        np.array([r.acceleration for r in refs]),
    )


# --------------------------------------------------------------------------- #
# Validation helpers (messages start with the parameter name, which is also the
# factory field name, so factory errors name the offending field)
# --------------------------------------------------------------------------- #
def _as_array(value: Any, name: str, shape: tuple[int, ...]) -> Array:
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a numeric array of shape {shape}, got {value!r}") from exc
    if arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return arr


def _as_float(
    value: Any,
    name: str,
    *,
    positive: bool = False,
    nonnegative: bool = False,
    allow_inf: bool = False,
) -> float:
    """A finite number (or +inf with ``allow_inf``), > 0 or >= 0 as asked: the checks of
    :mod:`rcdpr_env.validation` (a :class:`ConfigError` naming ``name``)."""
    if allow_inf and isinstance(value, (int, float)) and value == math.inf:
        return math.inf
    if positive or nonnegative:
        return check_positive(value, name, allow_zero=nonnegative and not positive)
    return number(value, name)


def _as_rotation(value: Any, name: str) -> Array:
    R = _as_array(value, name, (3, 3))
    if np.max(np.abs(R.T @ R - np.eye(3))) > 1e-6 or np.linalg.det(R) <= 0.0:
        raise ValueError(f"{name} must be a proper rotation matrix (R^T R = I, det R = +1)")
    return R


# --------------------------------------------------------------------------- #
# Shared maths
# --------------------------------------------------------------------------- #
@numba.njit(cache=True)
def quintic_smoothstep(u: float) -> tuple[float, float, float]:
    """``(s, ds/du, d2s/du2)`` of ``s(u) = 10u^3 - 15u^4 + 6u^5`` clamped to ``u in [0, 1]``.

    ``s`` goes from 0 to 1 with zero first and second derivative at both ends, so
    the clamped function is C^2 on the whole real line. It is also the normalised
    minimum-jerk rest-to-rest profile.
    """
    if u <= 0.0:
        return 0.0, 0.0, 0.0
    if u >= 1.0:
        return 1.0, 0.0, 0.0
    v = 1.0 - u
    s = u * u * u * (10.0 - 15.0 * u + 6.0 * u * u)
    ds = 30.0 * u * u * v * v
    dds = 60.0 * u * v * (1.0 - 2.0 * u)
    return s, ds, dds


def rpy_rates_to_world(
    rpy: ArrayLike, rpy_dot: ArrayLike, rpy_ddot: ArrayLike
) -> tuple[Array, Array, Array]:
    """Rotation, world angular velocity and acceleration from roll-pitch-yaw and its rates.

    For ``R = Rz(yaw) Ry(pitch) Rx(roll)`` the world-frame angular velocity is
    ``omega = yaw_dot e_z + pitch_dot Rz e_y + roll_dot Rz Ry e_x = E_w(rpy) @ rpy_dot``
    with (columns for roll, pitch, yaw rates)::

        E_w = [[cos(y) cos(p), -sin(y), 0],
               [sin(y) cos(p),  cos(y), 0],
               [-sin(p),        0,      1]]

    and, differentiating, ``omega_dot = E_w @ rpy_ddot + dE_w/dt @ rpy_dot``. Both are
    exact (no finite differences). The map is singular at pitch = +-pi/2 only in
    the inverse direction; this forward map is always well defined.

    Returns ``(R, omega, omega_dot)`` as fresh float64 arrays.
    """
    rpy = np.asarray(rpy, dtype=np.float64)
    rd = np.asarray(rpy_dot, dtype=np.float64)
    rdd = np.asarray(rpy_ddot, dtype=np.float64)
    _, p, y = rpy
    _, pd, yd = rd
    cp, sp, cy, sy = math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    E = np.array(
        [
            [cy * cp, -sy, 0.0],
            [sy * cp, cy, 0.0],
            [-sp, 0.0, 1.0],
        ]
    )
    E_dot = np.array(
        [
            [-sy * cp * yd - cy * sp * pd, -cy * yd, 0.0],
            [cy * cp * yd - sy * sp * pd, -sy * yd, 0.0],
            [-cp * pd, 0.0, 0.0],
        ]
    )
    R = np.array(rotation_from_rpy(rpy), dtype=np.float64)
    omega = E @ rd
    omega_dot = E @ rdd + E_dot @ rd
    return R, omega, omega_dot


def _reference_from_pose6(q: Array, qd: Array, qdd: Array) -> PayloadReference:
    """Build a reference from ``[x, y, z, roll, pitch, yaw]`` and its first two derivatives."""
    R, omega, omega_dot = rpy_rates_to_world(q[3:], qd[3:], qdd[3:])
    return PayloadReference(
        position=q[:3],
        rotation=R,
        velocity=np.concatenate([qd[:3], omega]),
        acceleration=np.concatenate([qdd[:3], omega_dot]),
    )


# --------------------------------------------------------------------------- #
# 1. Hold
# --------------------------------------------------------------------------- #
class HoldReference:
    """Constant pose with zero twist and acceleration (hover / regulation tasks)."""

    def __init__(self, position: ArrayLike, rotation: ArrayLike | None = None) -> None:
        self._position = _as_array(position, "position", (3,))
        self._rotation = np.eye(3) if rotation is None else _as_rotation(rotation, "rotation")

    def reset(self) -> None:
        """Nothing to reset: the source is stateless."""

    def sample(self, t: float) -> PayloadReference:
        """The held pose, independent of ``t``."""
        return PayloadReference(self._position, self._rotation, np.zeros(6), np.zeros(6))


# --------------------------------------------------------------------------- #
# 2. Smooth sinusoidal 6-DoF trajectory
# --------------------------------------------------------------------------- #
_DEFAULT_PHASES = np.arange(6) * (np.pi / 3.0)


class SmoothTrajectory6D:
    r"""Smooth sinusoidal 6-DoF payload trajectory, in the style of the paper's Fig. 3d-e.

    With ``q = [x, y, z, roll, pitch, yaw]`` offsets, each coordinate is::

        q_k(t) = A_k * s(t) * sin(2*pi*t / T_k + phase_k),   k = 0..5

    position ``= center + q[:3]``, orientation ``R = Rz(yaw) Ry(pitch) Rx(roll)`` with
    ``(roll, pitch, yaw) = q[3:]``. The envelope ``s(t)`` is the quintic smoothstep
    ``sigma(u) = 10u^3 - 15u^4 + 6u^5`` ramping from 0 to 1 over ``ramp_time``::

        s(t) = sigma(t / ramp_time) * sigma((duration - t) / ramp_time)

    (sigma clamped to [0, 1]; the second factor is 1 when ``duration`` is infinite).
    Because sigma is C^2 with zero slope and curvature at its ends, the trajectory
    starts at ``center`` at rest (zero velocity and acceleration at t = 0), is C^2
    everywhere, and after ``duration`` returns smoothly to ``center`` and holds.
    Velocities/accelerations are analytic; ``omega`` and ``omega_dot`` come exactly
    from the rpy rates through :func:`rpy_rates_to_world`.

    ``phases`` defaults to ``k * pi / 3`` so the six axes are not in phase.
    """

    def __init__(
        self,
        center: ArrayLike,
        amplitude_pos: ArrayLike,
        amplitude_rpy: ArrayLike,
        period: ArrayLike,
        duration: float = math.inf,
        ramp_time: float = 2.0,
        phases: ArrayLike | None = None,
    ) -> None:
        self._center = _as_array(center, "center", (3,))
        self._amplitude = np.concatenate(
            [
                _as_array(amplitude_pos, "amplitude_pos", (3,)),
                _as_array(amplitude_rpy, "amplitude_rpy", (3,)),
            ]
        )
        period_arr = np.asarray(period, dtype=object)
        if period_arr.ndim == 0:
            period_arr = np.full(6, _as_float(period, "period", positive=True))
        else:
            period_arr = _as_array(period, "period", (6,))
        if not np.all(period_arr > 0.0):
            raise ValueError(f"period must be > 0 (scalar or 6 values), got {period!r}")
        self._period = period_arr.astype(np.float64)
        self._freq = 2.0 * np.pi / self._period
        self._phases = (
            _DEFAULT_PHASES.copy() if phases is None else _as_array(phases, "phases", (6,))
        )
        self._duration = _as_float(duration, "duration", positive=True, allow_inf=True)
        self._ramp_time = _as_float(ramp_time, "ramp_time", positive=True)
        if 2.0 * self._ramp_time > self._duration:
            raise ValueError(
                f"ramp_time must be <= duration / 2 (got ramp_time={self._ramp_time}, "
                f"duration={self._duration})"
            )

    def reset(self) -> None:
        """Nothing to reset: the trajectory is a pure function of time."""

    def sample(self, t: float) -> PayloadReference:
        """Analytic pose, twist and acceleration at time ``t``."""
        position, rotation, velocity, acceleration = _smooth_trajectory_sample(
            float(t), *self._kernel_args()
        )
        return PayloadReference(position, rotation, velocity, acceleration)

    def sample_stacked(self, times: Sequence[float]) -> StackedReferences:
        """:func:`sample_stacked` in one compiled call."""
        return _smooth_trajectory_stacked(np.asarray(times, dtype=float), self._kernel_args())

    def _kernel_args(self) -> tuple[Array, Array, Array, Array, float, float]:
        """The trajectory's parameters as the compiled samplers take them."""
        return (
            self._center,
            self._amplitude,
            self._freq,
            self._phases,
            self._ramp_time,
            self._duration,
        )


@numba.njit(cache=True)
def _smooth_trajectory_stacked(
    times: Array, params: tuple[Array, Array, Array, Array, float, float]
):
    """:func:`_smooth_trajectory_sample` at every time, stacked (``params``: its arguments
    after the time)."""
    T = times.shape[0]
    position, rotation = np.empty((T, 3)), np.empty((T, 3, 3))
    velocity, acceleration = np.empty((T, 6)), np.empty((T, 6))
    for k in range(T):
        position[k], rotation[k], velocity[k], acceleration[k] = _smooth_trajectory_sample(
            times[k], *params
        )
    return position, rotation, velocity, acceleration


@numba.njit(cache=True)
def _smooth_trajectory_sample(
    t: float,
    center: Array,
    amplitude: Array,
    freq: Array,
    phases: Array,
    ramp: float,
    duration: float,
):
    """:meth:`SmoothTrajectory6D.sample` as ``(position, R, [ṗ, ω], [p̈, ω̇])``: the
    documented envelope and sinusoids, then :func:`rpy_rates_to_world`, in one call."""
    s, ds, dds = quintic_smoothstep(t / ramp)
    ds, dds = ds / ramp, dds / (ramp * ramp)
    if not np.isinf(duration):
        b, db, ddb = quintic_smoothstep((duration - t) / ramp)
        db, ddb = -db / ramp, ddb / (ramp * ramp)
        s, ds, dds = s * b, ds * b + s * db, dds * b + 2.0 * ds * db + s * ddb
    q, qd, qdd = np.empty(6), np.empty(6), np.empty(6)
    for k in range(6):
        w = freq[k]
        sin, cos = np.sin(w * t + phases[k]), np.cos(w * t + phases[k])
        A = amplitude[k]
        q[k] = A * s * sin
        qd[k] = A * (ds * sin + s * w * cos)
        qdd[k] = A * (dds * sin + 2.0 * ds * w * cos - s * w * w * sin)
    position = q[:3] + center
    r, p, y = q[3], q[4], q[5]
    pd, yd = qd[4], qd[5]
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    R = np.empty((3, 3))
    R[0, 0], R[0, 1], R[0, 2] = cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr
    R[1, 0], R[1, 1], R[1, 2] = sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr
    R[2, 0], R[2, 1], R[2, 2] = -sp, cp * sr, cp * cr
    E = np.array([[cy * cp, -sy, 0.0], [sy * cp, cy, 0.0], [-sp, 0.0, 1.0]])
    E_dot = np.array(
        [
            [-sy * cp * yd - cy * sp * pd, -cy * yd, 0.0],
            [cy * cp * yd - sy * sp * pd, -sy * yd, 0.0],
            [-cp * pd, 0.0, 0.0],
        ]
    )
    velocity, acceleration = np.empty(6), np.empty(6)
    velocity[:3], acceleration[:3] = qd[:3], qdd[:3]
    for i in range(3):
        omega, omega_dot = 0.0, 0.0
        for j in range(3):
            omega += E[i, j] * qd[3 + j]
            omega_dot += E[i, j] * qdd[3 + j] + E_dot[i, j] * qd[3 + j]
        velocity[3 + i], acceleration[3 + i] = omega, omega_dot
    return position, R, velocity, acceleration


# --------------------------------------------------------------------------- #
# 3. Minimum-jerk waypoints
# --------------------------------------------------------------------------- #
def _parse_waypoint(i: int, wp: Any) -> tuple[float, Array]:
    name = f"waypoints[{i}]"
    if isinstance(wp, Mapping):
        allowed = {"time", "t", "position", "rpy"}
        unknown = set(wp) - allowed
        if unknown:
            raise ValueError(
                f"{name}: unknown key(s) {sorted(unknown)}; allowed: {sorted(allowed)}"
            )
        if "time" in wp and "t" in wp:
            raise ValueError(f"{name}: give only one of 'time' and 't'")
        if ("time" not in wp and "t" not in wp) or "position" not in wp:
            raise ValueError(f"{name} needs 'time' and 'position' (and optionally 'rpy')")
        t_raw = wp["time"] if "time" in wp else wp["t"]
        pos_raw, rpy_raw = wp["position"], wp.get("rpy", (0.0, 0.0, 0.0))
    else:
        if isinstance(wp, (str, bytes)) or not isinstance(wp, Sequence) or len(wp) not in (2, 3):
            raise ValueError(f"{name} must be (time, position(3,), rpy(3,)), got {wp!r}")
        t_raw, pos_raw = wp[0], wp[1]
        rpy_raw = wp[2] if len(wp) == 3 else (0.0, 0.0, 0.0)
    t = _as_float(t_raw, f"{name}.time")
    q = np.concatenate(
        [_as_array(pos_raw, f"{name}.position", (3,)), _as_array(rpy_raw, f"{name}.rpy", (3,))]
    )
    return t, q


class MinimumJerkWaypoints:
    """Piecewise minimum-jerk interpolation through timed ``(time, position, rpy)`` waypoints.

    Between consecutive waypoints ``i`` and ``i+1`` every coordinate of
    ``q = [x, y, z, roll, pitch, yaw]`` follows the rest-to-rest quintic
    ``q = q_i + (q_{i+1} - q_i) * sigma((t - t_i) / (t_{i+1} - t_i))`` with
    ``sigma(u) = 10u^3 - 15u^4 + 6u^5``, so the reference passes through each
    waypoint exactly with zero velocity and acceleration there (C^2 overall). Before
    the first waypoint it holds the first one, after the last it holds the last.
    Roll-pitch-yaw is interpolated as given (no angle wrapping: pass unwrapped
    angles). ``omega``/``omega_dot`` come exactly from :func:`rpy_rates_to_world`.
    """

    def __init__(self, waypoints: Sequence[Any]) -> None:
        if isinstance(waypoints, (str, bytes, Mapping)) or not isinstance(waypoints, Sequence):
            raise ValueError(
                f"waypoints must be a list of (time, position, rpy), got {waypoints!r}"
            )
        if len(waypoints) == 0:
            raise ValueError("waypoints must contain at least one waypoint")
        parsed = [_parse_waypoint(i, wp) for i, wp in enumerate(waypoints)]
        self._times = [t for t, _ in parsed]
        for i in range(1, len(self._times)):
            if not self._times[i] > self._times[i - 1]:
                raise ValueError(
                    f"waypoints times must be strictly increasing: waypoints[{i}].time="
                    f"{self._times[i]} <= waypoints[{i - 1}].time={self._times[i - 1]}"
                )
        self._q = np.stack([q for _, q in parsed])

    def reset(self) -> None:
        """Nothing to reset: the interpolation is a pure function of time."""

    def sample(self, t: float) -> PayloadReference:
        """Interpolated pose, twist and acceleration at time ``t``."""
        t = float(t)
        times = self._times
        zeros = np.zeros(6)
        if t <= times[0]:
            return _reference_from_pose6(self._q[0].copy(), zeros, zeros)
        if t >= times[-1]:
            return _reference_from_pose6(self._q[-1].copy(), zeros, zeros)
        i = bisect_right(times, t) - 1
        T = times[i + 1] - times[i]
        s, ds, dds = quintic_smoothstep((t - times[i]) / T)
        delta = self._q[i + 1] - self._q[i]
        q = self._q[i] + delta * s
        return _reference_from_pose6(q, delta * (ds / T), delta * (dds / (T * T)))


# --------------------------------------------------------------------------- #
# 4. Joypad teleoperation
# --------------------------------------------------------------------------- #
def scripted_joypad(
    segments: Sequence[Sequence[float]],
) -> Callable[[float], np.ndarray]:
    """Velocity command function from ``(t_start, t_end, vx, vy, vz)`` segments.

    Returns ``command_fn(t)`` giving ``(vx, vy, vz)`` for ``t_start <= t < t_end`` of
    the segment containing ``t`` and zeros elsewhere: a reproducible stand-in for
    the pilot of the paper's teleoperation experiment. Segments must not overlap.
    """
    if isinstance(segments, (str, bytes, Mapping)) or not isinstance(segments, Sequence):
        raise ValueError(
            f"segments must be a list of (t_start, t_end, vx, vy, vz), got {segments!r}"
        )
    parsed: list[tuple[float, float, Array]] = []
    for i, seg in enumerate(segments):
        name = f"segments[{i}]"
        row = _as_array(seg, name, (5,))
        t0, t1 = float(row[0]), float(row[1])
        if not t1 > t0:
            raise ValueError(f"{name} needs t_end > t_start, got {seg!r}")
        parsed.append((t0, t1, row[2:].copy()))
    parsed.sort(key=lambda s: s[0])
    for (a0, a1, _), (b0, _b1, _v) in itertools.pairwise(parsed):
        if b0 < a1:
            raise ValueError(f"segments must not overlap: [{a0}, {a1}) and [{b0}, ...)")

    def command_fn(t: float) -> np.ndarray:
        for t0, t1, v in parsed:
            if t0 <= t < t1:
                return v.copy()
        return np.zeros(3)

    return command_fn


def _clip_norm(x: float, y: float, z: float, limit: float) -> _Vec3:
    n = math.sqrt(x * x + y * y + z * z)
    if n > limit:
        k = limit / n
        return x * k, y * k, z * k
    return x, y, z


class JoypadReference:
    """Position reference driven by a (simulated) human pilot's joypad velocity commands.

    Models the paper's teleoperation experiment. The pipeline is:

    1. ``command_fn(t)`` (m/s, world x-y-z) is sampled at ``rate_hz`` at the
       instants ``n / rate_hz`` and held (zero-order hold);
    2. it reaches the filter ``delay`` seconds later (zero command before that;
       the delay is rounded to a whole number of inner steps);
    3. its norm is clipped to ``max_speed`` (the direction is kept);
    4. a critically damped second-order filter, natural frequency
       ``wn = 1 / time_constant``, turns it into the reference velocity ``v``::

           jerk = wn^2 (u - v) - 2 wn a,     a = dv/dt,   v = dp/dt

       The acceleration is updated once per inner step ``inner_dt`` (explicit
       Euler on ``jerk``), its norm clipped to ``max_accel``, and linearly
       interpolated inside the step; ``v`` and ``p`` are its exact integrals. Hence
       position, velocity and acceleration are continuous (position is C^2),
       ``|a| <= max_accel`` at all times, and samples between grid points are
       exact evaluations of that piecewise-cubic position, not approximations.

    The source is stateful: ``sample(t)`` must be called with non-decreasing
    ``t >= 0`` (``ValueError`` otherwise) and integrates on the fixed grid
    ``k * inner_dt`` up to ``t``, so results depend only on ``t``, never on the
    sampling pattern; ``reset()`` restores the initial state (a deterministic
    ``command_fn`` then reproduces the same samples bit for bit). Orientation
    is held at ``initial_rotation`` (identity by default), with zero angular rates.
    """

    def __init__(
        self,
        initial_position: ArrayLike,
        command_fn: Callable[[float], ArrayLike],
        rate_hz: float = 20.0,
        delay: float = 0.0,
        max_speed: float = 0.5,
        max_accel: float = 1.0,
        time_constant: float = 0.3,
        *,
        initial_rotation: ArrayLike | None = None,
        inner_dt: float = 1e-3,
    ) -> None:
        if not callable(command_fn):
            raise ValueError(f"command_fn must be callable, got {command_fn!r}")
        self._p0 = _as_array(initial_position, "initial_position", (3,))
        self._rotation = (
            np.eye(3)
            if initial_rotation is None
            else _as_rotation(initial_rotation, "initial_rotation")
        )
        self._command_fn = command_fn
        self._rate_hz = _as_float(rate_hz, "rate_hz", positive=True)
        self._dt = _as_float(inner_dt, "inner_dt", positive=True)
        self._delay = _as_float(delay, "delay", nonnegative=True)
        self._delay_steps = round(self._delay / self._dt)
        self._max_speed = _as_float(max_speed, "max_speed", positive=True, allow_inf=True)
        self._max_accel = _as_float(max_accel, "max_accel", positive=True, allow_inf=True)
        tau = _as_float(time_constant, "time_constant", positive=True)
        if tau < 10.0 * self._dt:
            raise ValueError(
                f"time_constant must be >= 10 * inner_dt = {10.0 * self._dt} for a stable, "
                f"accurate inner integration, got {tau}"
            )
        self._wn = 1.0 / tau
        self.reset()

    @property
    def inner_dt(self) -> float:
        """Fixed integration step of the internal filter (s)."""
        return self._dt

    @property
    def delay(self) -> float:
        """Effective command delay (s), i.e. ``delay`` rounded to the inner step."""
        return self._delay_steps * self._dt

    def reset(self) -> None:
        """Back to rest at ``initial_position`` at t = 0."""
        self._k = 0
        self._p: _Vec3 = (float(self._p0[0]), float(self._p0[1]), float(self._p0[2]))
        self._v: _Vec3 = (0.0, 0.0, 0.0)
        self._a: _Vec3 = (0.0, 0.0, 0.0)
        self._a_next: _Vec3 | None = None  # end-of-step accel for step _k
        self._last_t = -math.inf
        self._held_index: int | None = None
        self._held_command: _Vec3 = (0.0, 0.0, 0.0)

    def _command_at_step(self, k: int) -> _Vec3:
        """Clipped, delayed, zero-order-held command acting during inner step ``k``."""
        m = k - self._delay_steps
        if m < 0:
            return 0.0, 0.0, 0.0
        n = math.floor(m * self._dt * self._rate_hz + 1e-9)
        if n != self._held_index:
            t_cmd = n / self._rate_hz
            raw = np.asarray(self._command_fn(t_cmd), dtype=np.float64)
            if raw.shape != (3,) or not np.all(np.isfinite(raw)):
                raise ValueError(
                    f"command_fn({t_cmd}) must return a finite array of shape (3,), got {raw!r}"
                )
            self._held_command = _clip_norm(
                float(raw[0]), float(raw[1]), float(raw[2]), self._max_speed
            )
            self._held_index = n
        return self._held_command

    def _end_accel(self) -> _Vec3:
        """Acceleration at the end of the current inner step (cached until the step is taken)."""
        if self._a_next is None:
            u = self._command_at_step(self._k)
            wn, dt = self._wn, self._dt
            wn2 = wn * wn
            v, a = self._v, self._a
            nxt = [a[i] + dt * (wn2 * (u[i] - v[i]) - 2.0 * wn * a[i]) for i in range(3)]
            self._a_next = _clip_norm(nxt[0], nxt[1], nxt[2], self._max_accel)
        return self._a_next

    def _propagate(self, tau: float) -> tuple[_Vec3, _Vec3, _Vec3]:
        """State ``tau`` seconds into the current inner step (linear accel inside the step)."""
        a1 = self._end_accel()
        p, v, a = self._p, self._v, self._a
        dt = self._dt
        t2, t3 = tau * tau / 2.0, tau * tau * tau / 6.0
        jx, jy, jz = (a1[0] - a[0]) / dt, (a1[1] - a[1]) / dt, (a1[2] - a[2]) / dt
        p_new = (
            p[0] + v[0] * tau + a[0] * t2 + jx * t3,
            p[1] + v[1] * tau + a[1] * t2 + jy * t3,
            p[2] + v[2] * tau + a[2] * t2 + jz * t3,
        )
        v_new = (
            v[0] + a[0] * tau + jx * t2,
            v[1] + a[1] * tau + jy * t2,
            v[2] + a[2] * tau + jz * t2,
        )
        a_new = (a[0] + jx * tau, a[1] + jy * tau, a[2] + jz * tau)
        return p_new, v_new, a_new

    def sample(self, t: float) -> PayloadReference:
        """Reference at time ``t`` (must be >= 0 and >= the previous call's ``t``)."""
        t = float(t)
        if not t >= 0.0 or math.isinf(t):
            raise ValueError(f"t must be finite and >= 0, got {t}")
        if t < self._last_t:
            raise ValueError(
                f"JoypadReference.sample needs non-decreasing t: got t={t} after t={self._last_t}"
                " (call reset() to start over)"
            )
        self._last_t = t
        dt = self._dt
        k_target = math.floor(t / dt + 1e-9)
        while self._k < k_target:
            p, v, _ = self._propagate(dt)
            self._p, self._v, self._a = p, v, self._end_accel()
            self._k += 1
            self._a_next = None
        p, v, a = self._propagate(t - self._k * dt)
        return PayloadReference(
            position=np.array(p),
            rotation=self._rotation,
            velocity=np.array([v[0], v[1], v[2], 0.0, 0.0, 0.0]),
            acceleration=np.array([a[0], a[1], a[2], 0.0, 0.0, 0.0]),
        )


# --------------------------------------------------------------------------- #
# 5. Factory
# --------------------------------------------------------------------------- #
_SPEC_FIELDS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    # kind: (required fields, optional fields)
    "hold": (("position",), ("rotation", "rpy")),
    "trajectory6d": (
        ("center", "amplitude_pos", "amplitude_rpy", "period"),
        ("duration", "ramp_time", "phases"),
    ),
    "waypoints": (("waypoints",), ()),
    "joypad": (
        ("initial_position", "segments"),
        (
            "rate_hz",
            "delay",
            "max_speed",
            "max_accel",
            "time_constant",
            "inner_dt",
            "initial_rotation",
            "initial_rpy",
        ),
    ),
}


def _build(kind: str, f: dict[str, Any]) -> ReferenceSource:
    if kind == "hold":
        if "rotation" in f and "rpy" in f:
            raise ValueError("give only one of fields 'rotation' and 'rpy'")
        rotation = f.get("rotation")
        if "rpy" in f:
            rotation = rotation_from_rpy(_as_array(f["rpy"], "rpy", (3,)))
        return HoldReference(f["position"], rotation)
    if kind == "trajectory6d":
        return SmoothTrajectory6D(**f)
    if kind == "waypoints":
        return MinimumJerkWaypoints(f["waypoints"])
    # joypad
    if "initial_rotation" in f and "initial_rpy" in f:
        raise ValueError("give only one of fields 'initial_rotation' and 'initial_rpy'")
    f = dict(f)
    if "initial_rpy" in f:
        rpy = _as_array(f.pop("initial_rpy"), "initial_rpy", (3,))
        f["initial_rotation"] = rotation_from_rpy(rpy)
    command_fn = scripted_joypad(f.pop("segments"))
    return JoypadReference(command_fn=command_fn, **f)


def make_reference(spec: Mapping[str, Any]) -> ReferenceSource:
    """Build a reference source from a config mapping such as ``{"kind": "hold", ...}``.

    Kinds and fields (names match the constructor parameters):

    * ``hold``: ``position``; optional ``rotation`` (3x3) or ``rpy``;
    * ``trajectory6d``: ``center, amplitude_pos, amplitude_rpy, period``; optional
      ``duration, ramp_time, phases`` (see :class:`SmoothTrajectory6D`);
    * ``waypoints``: ``waypoints`` = list of ``[time, position, rpy]`` or of mappings
      ``{time, position, rpy}``;
    * ``joypad``: ``initial_position, segments`` (list of ``[t_start, t_end, vx, vy, vz]``,
      see :func:`scripted_joypad`); optional ``rate_hz, delay, max_speed, max_accel,
      time_constant, inner_dt`` and ``initial_rotation`` or ``initial_rpy``.

    A missing ``kind``, an unknown kind, a missing/unknown field or an invalid value
    raises ``ValueError`` naming the field and the allowed values.
    """
    if not isinstance(spec, Mapping):
        raise ValueError(f"reference spec must be a mapping with a 'kind' field, got {spec!r}")
    kinds = sorted(_SPEC_FIELDS)
    if "kind" not in spec:
        raise ValueError(f"reference spec is missing field 'kind'; allowed kinds: {kinds}")
    kind = spec["kind"]
    if kind not in _SPEC_FIELDS:
        raise ValueError(
            f"reference spec field 'kind' = {kind!r} is unknown; allowed kinds: {kinds}"
        )
    required, optional = _SPEC_FIELDS[kind]
    fields = {k: v for k, v in spec.items() if k != "kind"}
    allowed = list(required) + list(optional)
    for name in fields:
        if name not in allowed:
            raise ValueError(
                f"reference spec (kind={kind!r}) has unknown field {name!r}; "
                f"allowed fields: {allowed}"
            )
    for name in required:
        if name not in fields:
            raise ValueError(
                f"reference spec (kind={kind!r}) is missing required field {name!r}; "
                f"required: {list(required)}, optional: {list(optional)}"
            )
    try:
        return _build(kind, fields)
    except ValueError as exc:
        raise ValueError(f"reference spec (kind={kind!r}): invalid field: {exc}") from exc
