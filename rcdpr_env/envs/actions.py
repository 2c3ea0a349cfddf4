"""The action interface: how each drone's 2-D action becomes its cable's target rate.

Action basis: for cable i with reference direction n_i expressed in the action frame
(payload frame by default, world frame with ``action_frame: world``),
``(u_i, v_i) = tangent_basis(n_i)``: u_i turns the cable counter-clockwise about the
frame's z axis (azimuth), v_i tilts it away from that axis (elevation); near the
axis u falls back to the frame's y axis projected on the tangent plane. In the ``rate``
mode the target is ``ω_i = max_rate · n_i × (a_i0 u_i + a_i1 v_i)`` in the action frame;
``offset`` and ``polar_rate`` read the action as a target deviation from the rest
direction (:meth:`ActionInterface.offset_rates`, :meth:`ActionInterface._polar_rate_rates`).
Every target is ⊥ n_i: an internal motion, in K(N).

With the compiled readout the modes run as one call
(:func:`rcdpr_env.envs.step_kernels.target_rates`), tested against the numpy ones here.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from rcdpr_env.core.geometry import Array, cross, tangent_basis
from rcdpr_env.core.internal_motion import rates_to_omega
from rcdpr_env.envs.spaces import ACTION_DIM, agent_name, real_actions
from rcdpr_env.envs.tasks import ACTION_MODES, TaskConfig


class ActionInterface:
    """Validation, the action delay and the three action modes of one task."""

    def __init__(self, task: TaskConfig, rest_dirs: Array, compiled: bool) -> None:
        self.task = task
        self.num_agents = rest_dirs.shape[0]
        self.rest_polar = np.arccos(np.clip(rest_dirs[:, 2], -1.0, 1.0))
        """Rest polar angles from the action frame's z axis (rad); every episode starts
        level, so the payload and the world frame agree on them."""
        self.rest_azimuth = np.arctan2(rest_dirs[:, 1], rest_dirs[:, 0])
        """Rest azimuths about the action frame's z axis (rad)."""
        self.compiled = compiled
        """Whether :meth:`target_rates` runs compiled (False: the numpy reference)."""
        self.reset()

    def reset(self) -> None:
        """An empty delay line: the first ``action_delay_steps`` steps act with zeros."""
        zeros = np.zeros((self.num_agents, ACTION_DIM))
        self.pending: deque[Array] = deque([zeros] * self.task.action_delay_steps)

    def validate(self, actions: object) -> Array:
        """``(m, 2)`` float actions clipped to [−1, 1]; NaN, inf or a wrong shape raise."""
        a = real_actions(actions)
        if a.shape != (self.num_agents, ACTION_DIM):
            raise ValueError(
                f"actions must have shape {(self.num_agents, ACTION_DIM)}, got {a.shape}"
            )
        bad = ~np.isfinite(a).all(axis=1)
        if bad.any():
            i = int(np.argmax(bad))
            raise ValueError(f"action for {agent_name(i)} is not finite: {a[i].tolist()}")
        return np.clip(a, -1.0, 1.0)

    def frame_directions(self, n_ref: Array, reference_rotation: Array) -> Array:
        """The reference cable directions ``n_ref`` (world) in the action frame."""
        if self.task.action_frame == "payload":
            return n_ref @ reference_rotation
        return n_ref

    def command(self, actions: Array, n: Array) -> Array:
        """Queue validated ``actions``; the target rates of the ones that act now, for the
        cable directions ``n`` in the action frame."""
        self.pending.append(actions)
        return self.target_rates(n, self.pending.popleft())

    def target_rates(self, n: Array, actions: Array) -> Array:
        """Target ω (m, 3) in the action frame for validated actions (module doc)."""
        task = self.task
        if self.compiled:
            from rcdpr_env.envs.step_kernels import target_rates

            return target_rates(
                np.ascontiguousarray(n),
                actions,
                ACTION_MODES.index(task.action_mode),
                self.rest_polar,
                self.rest_azimuth,
                task.max_offset,
                task.offset_gain,
                task.max_rate,
            )
        if task.action_mode == "offset":
            return self.offset_rates(n, actions)
        if task.action_mode == "polar_rate":
            return self._polar_rate_rates(n, actions)
        return task.max_rate * rates_to_omega(n, actions)

    def offset_rates(self, n: Array, actions: Array) -> Array:
        """Offset mode: ω turning each cable towards its target direction (action frame).

        The target is the rest direction with its polar angle from the frame's z axis
        moved by ``max_offset · a_i1`` and its azimuth by ``max_offset · a_i0`` of arc;
        ``ω = offset_gain · n × n*`` (norm capped at ``max_rate``) is ⊥ n, an internal
        motion, and zero once the cable is on target: the zero action holds the rest
        direction, i.e. eq. (29) from the rest formation of every reset.
        """
        polar, azimuth = self.rest_polar, self.rest_azimuth
        reach = self.task.max_offset
        polar_t = np.clip(polar + reach * actions[:, 1], 0.0, np.pi)
        azimuth_t = azimuth + reach * actions[:, 0] / np.maximum(np.sin(polar), 0.1)
        target = np.stack(
            [
                np.sin(polar_t) * np.cos(azimuth_t),
                np.sin(polar_t) * np.sin(azimuth_t),
                np.cos(polar_t),
            ],
            axis=1,
        )
        omega = self.task.offset_gain * cross(n, target)
        norm = np.linalg.norm(omega, axis=1, keepdims=True)
        return omega * np.minimum(1.0, self.task.max_rate / np.maximum(norm, 1e-12))

    def _polar_rate_rates(self, n: Array, actions: Array) -> Array:
        """Polar-rate mode: ω tilting each cable at ``max_rate · a_i1`` rad/s of polar
        angle (along v, as the rate mode does) while steering its azimuth towards the
        rest azimuth moved by ``max_offset · a_i0`` of arc (at the rest polar angle).

        The azimuth part turns the cable about the frame's z axis at ``offset_gain`` ×
        the wrapped azimuth error (its speed along u capped at ``max_rate``), so both
        parts are internal motions ⊥ n. The zero action holds the current polar angle
        and the rest azimuth: eq. (29) from the rest formation of every reset.
        """
        task = self.task
        u, v = tangent_basis(n)
        sin_polar = np.sqrt(n[:, 0] * n[:, 0] + n[:, 1] * n[:, 1])
        target = self.rest_azimuth + task.max_offset * actions[:, 0] / np.maximum(
            np.sin(self.rest_polar), 0.1
        )
        error = target - np.arctan2(n[:, 1], n[:, 0])
        error = error - 2.0 * np.pi * np.floor((error + np.pi) / (2.0 * np.pi))
        speed = np.clip(task.offset_gain * error * sin_polar, -task.max_rate, task.max_rate)
        tangent = speed[:, None] * u + (task.max_rate * actions[:, 1])[:, None] * v
        return cross(n, tangent)
