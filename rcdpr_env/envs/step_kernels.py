"""The Python around an env step's ticks, compiled: actions to target rates, and the readout.

:func:`target_rates` is :meth:`ActionInterface.target_rates` (every action mode) for the
step's start. At its end, :func:`step_readout` computes from the step's last tick what
:meth:`TransportCore.finish_step` needs beyond the scene's own quantities (goal vector,
formation error, walls): the payload errors and drone distances (``StepMeasures``), the
observation matrix of :func:`rcdpr_env.envs.observations.build_observations`, and the
unweighted reward terms of :data:`rcdpr_env.envs.rewards.TERMS` and
:data:`~rcdpr_env.envs.rewards.AGENT_TERMS` that depend on the state. Those numpy
functions stay the readable reference; this kernel follows them term by term and is
tested to agree with them (bit for bit on the observations, to 1e-12 where the order of
a floating-point sum differs).
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

from rcdpr_env.core.geometry import Array
from rcdpr_env.core.tension_kernels import _log_so3
from rcdpr_env.envs.observations import BASE_SIZE, OBS_LIMIT

READ_VALUES = (
    "tension_balance",
    "tension_margin",
    "separation",
    "cable_clearance",
    "tracking",
    "smoothness",
)
"""The unweighted reward terms :func:`step_readout` returns, in order."""

OWN_VALUES = ("tension_balance", "separation", "cable_clearance", "smoothness")
"""The per-agent terms (``rewards.AGENT_TERMS``) it returns after them, in order."""

OFFSET_MODE, POLAR_RATE_MODE = 1, 2
""":func:`target_rates`'s ``mode`` for ``offset`` and ``polar_rate``: their indices in
:data:`rcdpr_env.envs.tasks.ACTION_MODES` (``rate`` is 0), checked by the tests."""


@numba.njit(cache=True)
def _cross3(a: Array, b: Array) -> Array:
    out = np.empty(3)
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]
    return out


@numba.njit(cache=True)
def _norm3(v: Array) -> float:
    return np.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])


@numba.njit(cache=True)
def target_rates(
    n: Array,
    actions: Array,
    mode: int,
    rest_polar: Array,
    rest_azimuth: Array,
    max_offset: float,
    offset_gain: float,
    max_rate: float,
) -> Array:
    """Target ω ``(m, 3)`` for cable directions ``n`` and validated actions, in the
    action frame, for ``mode`` the index of the action mode in
    :data:`rcdpr_env.envs.tasks.ACTION_MODES`: the rate interface
    (``max_rate · n × (a_0 u + a_1 v)`` with
    :func:`rcdpr_env.core.geometry.tangent_basis`), the offset interface
    (``ActionInterface.offset_rates``) or the polar-rate one
    (``ActionInterface._polar_rate_rates``)."""
    m = n.shape[0]
    out = np.empty((m, 3))
    e3 = np.array([0.0, 0.0, 1.0])
    ey = np.array([0.0, 1.0, 0.0])
    for i in range(m):
        a0, a1 = actions[i, 0], actions[i, 1]
        if mode == OFFSET_MODE:
            polar = rest_polar[i]
            polar_t = min(max(polar + max_offset * a1, 0.0), np.pi)
            azimuth_t = rest_azimuth[i] + max_offset * a0 / max(np.sin(polar), 0.1)
            target = np.array(
                [
                    np.sin(polar_t) * np.cos(azimuth_t),
                    np.sin(polar_t) * np.sin(azimuth_t),
                    np.cos(polar_t),
                ]
            )
            omega = offset_gain * _cross3(n[i], target)
            out[i] = omega * min(1.0, max_rate / max(_norm3(omega), 1e-12))
        else:
            u = _cross3(e3, n[i])
            if not _norm3(u) > 1e-6:  # near vertical: the y axis on the tangent plane
                u = ey - (ey[0] * n[i, 0] + ey[1] * n[i, 1] + ey[2] * n[i, 2]) * n[i]
            u = u / _norm3(u)
            v = _cross3(u, n[i])
            if mode == POLAR_RATE_MODE:
                sin_polar = np.sqrt(n[i, 0] * n[i, 0] + n[i, 1] * n[i, 1])
                target = rest_azimuth[i] + max_offset * a0 / max(np.sin(rest_polar[i]), 0.1)
                error = target - np.arctan2(n[i, 1], n[i, 0])
                error = error - 2.0 * np.pi * np.floor((error + np.pi) / (2.0 * np.pi))
                speed = min(max(offset_gain * error * sin_polar, -max_rate), max_rate)
                out[i] = _cross3(n[i], speed * u + (max_rate * a1) * v)
            else:
                out[i] = max_rate * _cross3(n[i], a0 * u + a1 * v)
    return out


@numba.njit(cache=True)
def _nearest(distances: Array, k: int) -> NDArray[np.int64]:
    """Per row, the indices of the k smallest distances, ties by index (a stable argsort)."""
    m = distances.shape[0]
    order = np.empty((m, k), dtype=np.int64)
    for i in range(m):
        idx = np.arange(m)
        for a in range(1, m):  # insertion sort: stable
            j = a
            while j > 0 and distances[i, idx[j - 1]] > distances[i, idx[j]]:
                idx[j - 1], idx[j] = idx[j], idx[j - 1]
                j -= 1
        order[i] = idx[:k]
    return order


@numba.njit(cache=True)
def _pair_penalties(distances: Array, scale: float) -> tuple[float, Array]:
    """``-Σ_{i<j} max(0, 1 − d_ij / scale)`` and per agent ``-(m/2) Σ_j`` of the same."""
    m = distances.shape[0]
    own = np.zeros(m)
    total = 0.0
    for i in range(m):
        for j in range(m):
            penalty = max(0.0, 1.0 - distances[i, j] / scale)  # the inf diagonal gives 0
            own[i] += penalty
            if j > i:
                total += penalty
    return -total, own * (-0.5 * m)


@numba.njit(cache=True)
def step_readout(
    ref_pos: Array,
    ref_rot: Array,
    pay_pos: Array,
    pay_rot: Array,
    pay_twist: Array,
    cable_dirs: Array,
    attach_local: Array,
    tension_cmd: Array,
    tension_meas: Array,
    t_min: Array,
    t_max: Array,
    goal: Array,
    rates: Array,
    max_rate: float,
    drone_pos: Array,
    action: Array,
    previous_action: Array,
    neighbours: int,
    safe_distance: float,
    cable_distances: Array,
):
    """``(observations (m, n) float64, position error, rotation error vector, its norm,
    drone distances (m, m) with inf diagonal, the READ_VALUES, per-agent tension
    balance, separation, cable clearance and smoothness (m,) each)``."""
    m = cable_dirs.shape[0]
    pos_err_vec = ref_pos - pay_pos
    position_error = np.sqrt(np.sum(pos_err_vec * pos_err_vec))
    rot_err = _log_so3(ref_rot @ pay_rot.T)
    rotation_error = np.sqrt(np.sum(rot_err * rot_err))
    distances = np.full((m, m), np.inf)
    for i in range(m):
        for j in range(m):
            if i != j:
                d = drone_pos[j] - drone_pos[i]
                distances[i, j] = np.sqrt(np.sum(d * d))

    obs = np.empty((m, BASE_SIZE + 3 * neighbours))
    t_mid_obs = 0.5 * (t_min + t_max)  # per cable: its own bounds
    h = 0.5 * (t_max - t_min)
    order = _nearest(distances, neighbours)
    for i in range(m):
        row = obs[i]
        row[0:3] = pos_err_vec / 0.1
        row[3:6] = rot_err / 0.2
        row[6:12] = pay_twist
        row[12:15] = cable_dirs[i] @ pay_rot
        row[15:18] = attach_local[i] / 0.2
        row[18] = (tension_cmd[i] - t_mid_obs[i]) / h[i]
        row[19] = (tension_meas[i] - t_mid_obs[i]) / h[i]
        row[20] = (tension_cmd[i] - t_min[i]) / h[i]
        row[21] = (t_max[i] - tension_cmd[i]) / h[i]
        row[22:25] = goal
        row[25:28] = rates[i] / max_rate
        row[28:30] = action[i]
        for n in range(neighbours):
            row[BASE_SIZE + 3 * n : BASE_SIZE + 3 * n + 3] = (
                drone_pos[order[i, n]] - drone_pos[i]
            ) @ pay_rot
    obs = np.minimum(np.maximum(obs, -OBS_LIMIT), OBS_LIMIT)

    t_mid = t_min + h
    own_balance = -(((tension_cmd - 0.5 * (t_min + t_max)) / (0.5 * (t_max - t_min))) ** 2)
    balance = -np.mean(((tension_cmd - t_mid) / h) ** 2)
    margin = np.minimum(tension_cmd - t_min, t_max - tension_cmd)
    tension_margin = -max(0.0, 1.0 - np.min(margin / (0.1 * (t_max - t_min))))
    separation, own_separation = _pair_penalties(distances, 1.5 * safe_distance)
    clearance, own_clearance = _pair_penalties(cable_distances, 0.1)
    step = action - previous_action
    own_smoothness = -np.sum(step * step, axis=1)
    values = np.array(
        [
            balance,
            tension_margin,
            separation,
            clearance,
            -(position_error / 0.05 + rotation_error / 0.05),
            np.mean(own_smoothness),
        ]
    )
    return (
        obs,
        position_error,
        rot_err,
        rotation_error,
        distances,
        values,
        own_balance,
        own_separation,
        own_clearance,
        own_smoothness,
    )
