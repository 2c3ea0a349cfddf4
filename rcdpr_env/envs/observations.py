"""Per-agent observations (float32), the same layout for every task.

Agent i observes, in this order (scaled so that typical values are O(1)):

===========  ====  ============================================================
slice        size  content
===========  ====  ============================================================
0:3          3     payload position error ``p_d − p`` / 0.1 m (world)
3:6          3     payload rotation error ``log(R_d Rᵀ)`` / 0.2 rad (world)
6:12         6     payload twist ``(ṗ, ω)`` (m/s, rad/s, world)
12:15        3     own cable direction in the payload frame
15:18        3     own attachment point ``b_i^L`` / 0.2 m (which drone it is)
18:22        4     own tension: commanded, measured (both ``(t − t_m)/h``), lower and
                   upper margins ``/h``, with ``h = (t_max − t_min)/2`` and ``t_m`` the
                   middle of the drone's own bounds (those the distribution keeps to:
                   a drone that lost thrust has a lower ``t_max``)
22:25        3     task goal (see :mod:`rcdpr_env.envs.scenes`)
25:28        3     own smoothed internal-motion rate (action frame) / max_rate
28:30        2     own last action (the command the rate filter is following)
30:30+3k     3k    positions of the k nearest drones relative to this one, payload
                   frame, / 1 m, nearest first
===========  ====  ============================================================

Every entry is clipped to ``[−OBS_LIMIT, OBS_LIMIT]`` so observations always lie
inside their declared Box.

The states are those the controller measured at the start of the step's last control
tick, i.e. one control period (10 ms) before the step ends: a sensing latency of one
tick, as for a real team whose state estimate arrives with the control loop.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rcdpr_env.core.geometry import Array

OBS_LIMIT = 10.0

OBSERVATION_FIELDS = (
    ("payload_pos_err", 3),
    ("payload_rot_err", 3),
    ("payload_twist", 6),
    ("cable_dir", 3),
    ("attach_point", 3),
    ("tension", 4),
    ("goal", 3),
    ("rate", 3),
    ("last_action", 2),
)
"""The fixed part of an agent's observation, in order: (name, size); the k nearest
neighbours' relative positions (``neighbours``, 3k) follow."""

OBSERVATION_DOCS = {
    "payload_pos_err": "payload position error ``p_d − p`` / 0.1 m (world)",
    "payload_rot_err": "payload rotation error ``log(R_d Rᵀ)`` / 0.2 rad (world)",
    "payload_twist": "payload twist ``(ṗ, ω)`` (m/s, rad/s, world)",
    "cable_dir": "own cable direction in the payload frame",
    "attach_point": "own attachment point ``b_i^L`` / 0.2 m (which drone it is)",
    "tension": "own tension: commanded, measured (both ``(t − t_m)/h``), lower and upper "
    "margins ``/h``; ``t_m``, ``h`` = middle, half range",
    "goal": "task goal (below)",
    "rate": "own smoothed internal-motion rate (action frame) / max_rate",
    "last_action": "own last action (the command the rate filter follows)",
    "neighbours": "positions of the k nearest drones relative to this one, payload frame, "
    "/ 1 m, nearest first",
}
"""What each part of :data:`OBSERVATION_FIELDS` (and ``neighbours``) holds: the env card's
observation table is built from these (:mod:`rcdpr_env.envs.card`)."""

BASE_SIZE = sum(size for _, size in OBSERVATION_FIELDS)


def observation_size(neighbours: int) -> int:
    """Length of one agent's observation."""
    return BASE_SIZE + 3 * neighbours


def observation_slices(neighbours: int = 0) -> dict[str, slice]:
    """Name -> where that part lies in one agent's observation row."""
    slices, start = {}, 0
    for name, size in observation_structure(neighbours).items():
        slices[name] = slice(start, start + size)
        start += size
    return slices


def observation_structure(neighbours: int) -> dict[str, int]:
    """Name -> size of each part of one agent's observation, in order (Gymnasium v5's
    ``observation_structure``); the sizes add up to :func:`observation_size`."""
    return {**dict(OBSERVATION_FIELDS), "neighbours": 3 * neighbours}


@dataclass(frozen=True)
class ObservationInputs:
    """What the observation is built from at the end of an env step."""

    payload_pos_err: Array  # (3,)
    payload_rot: Array  # (3, 3)
    payload_rot_err: Array  # (3,) log(R_d Rᵀ)
    payload_twist: Array  # (6,)
    cable_dirs: Array  # (m, 3) world
    attach_local: Array  # (m, 3)
    tension_cmd: Array  # (m,)
    tension_meas: Array  # (m,)
    t_min: Array  # (m,) each cable's bounds now
    t_max: Array  # (m,)
    goal: Array  # (3,)
    rates: Array  # (m, 3) action frame
    max_rate: float
    drone_pos: Array  # (m, 3) world
    drone_distances: Array  # (m, m), inf on the diagonal
    last_action: Array  # (m, 2) in [-1, 1]


def build_observations(x: ObservationInputs, neighbours: int) -> NDArray[np.float32]:
    """Observation matrix ``(m, observation_size(neighbours))``, one row per agent."""
    m = x.cable_dirs.shape[0]
    R = x.payload_rot
    t_mid = 0.5 * (x.t_min + x.t_max)
    h = 0.5 * (x.t_max - x.t_min)
    shared = np.concatenate(
        [
            x.payload_pos_err / 0.1,
            x.payload_rot_err / 0.2,
            x.payload_twist,
        ]
    )
    rel = x.drone_pos[None, :, :] - x.drone_pos[:, None, :]  # rel[i, j] = a_j − a_i
    order = np.argsort(x.drone_distances, axis=1, kind="stable")[:, :neighbours]
    nearest = np.take_along_axis(rel, order[:, :, None], axis=1) @ R  # payload frame
    obs = np.concatenate(
        [
            np.broadcast_to(shared, (m, shared.size)),
            x.cable_dirs @ R,
            x.attach_local / 0.2,
            ((x.tension_cmd - t_mid) / h)[:, None],
            ((x.tension_meas - t_mid) / h)[:, None],
            ((x.tension_cmd - x.t_min) / h)[:, None],
            ((x.t_max - x.tension_cmd) / h)[:, None],
            np.broadcast_to(x.goal, (m, 3)),
            x.rates / x.max_rate,
            x.last_action,
            nearest.reshape(m, -1),
        ],
        axis=1,
    )
    return np.clip(obs, -OBS_LIMIT, OBS_LIMIT).astype(np.float32)
