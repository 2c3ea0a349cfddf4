"""Can the team hold a formation radius along a payload reference? A static check.

For a radius r, every cable's polar angle from the payload's z axis is moved by one shrink
``s(r)`` (the team shrinks uniformly, as eq. (30) and the radius laws shrink it), and the
team is carried rigidly by the reference rotation. At each sampled instant the desired
wrench is the reference's feed-forward part of eq. (23), ``B_L ẍ_d + C_L ẋ_d − g_L`` of the
nominal payload, and the bounded tension distribution (eq. 26, the compiled dual Newton of
:func:`rcdpr_env.core.tension_kernels.solve_tensions`, no warm start) must be feasible for
that wrench map, with every tension at least ``tension_margin`` inside its bounds. Dynamics,
tracking errors, shapes other than the uniform shrink and the time a team takes to change
its radius are left out: with no margin it is a necessary condition, and the margin is
what the feedback part of the wrench and a policy's own shape have to work with. It is
cheap enough to run at every reset (``formation``'s goal generator,
:mod:`rcdpr_env.envs.scenes.formation`).
"""

from __future__ import annotations

import numpy as np

from rcdpr_env.config import SystemConfig
from rcdpr_env.core.dynamics import RigidBodyParams, payload_terms
from rcdpr_env.core.geometry import Array
from rcdpr_env.core.kinematics import wrench_matrix
from rcdpr_env.core.tension_kernels import solve_tensions
from rcdpr_env.envs.scenes.base import formation_radius
from rcdpr_env.sim.references import ReferenceSource

_SHRINKS = np.linspace(-1.0, 0.5, 301)
"""Uniform shrinks (rad) tabulated against the formation radius they give."""


class RadiusFeasibility:
    """The static check of one team (module docstring)."""

    def __init__(self, system: SystemConfig, tension_margin: float) -> None:
        t_min, t_max = system.tension.t_min, system.tension.t_max
        if not 0.0 <= tension_margin < 0.5 * (t_max - t_min):
            raise ValueError(
                f"tension_margin must be in [0, {0.5 * (t_max - t_min):g}) N (half the "
                f"tension range), got {tension_margin:g}"
            )
        self.system = system
        rest = np.asarray(system.cable_dirs, dtype=float)
        self.polar = np.arccos(np.clip(rest[:, 2], -1.0, 1.0))
        self.azimuth = np.arctan2(rest[:, 1], rest[:, 0])
        self.attach = np.asarray(system.attach_points, dtype=float)
        lengths = np.asarray(system.cable_lengths, dtype=float)[:, None]
        self.body = RigidBodyParams(
            system.payload.mass, np.asarray(system.payload.com), np.asarray(system.payload.inertia)
        )
        self.selection = np.ascontiguousarray(system.selection, dtype=float)
        m = system.num_drones
        self._bounds = np.full(m, t_min + tension_margin), np.full(m, t_max - tension_margin)
        self._starts = np.zeros(system.num_task_dofs), 0.5 * (self._bounds[0] + self._bounds[1])
        radii = [
            formation_radius(np.zeros(3), self.attach + lengths * self.directions(s))
            for s in _SHRINKS
        ]
        order = np.argsort(radii)
        self._radii, self._shrinks = np.asarray(radii)[order], _SHRINKS[order]

    def directions(self, shrink: float) -> Array:
        """Cable directions ``(m, 3)`` in the payload frame after a uniform shrink (rad)."""
        p = self.polar + shrink
        return np.stack(
            [np.sin(p) * np.cos(self.azimuth), np.sin(p) * np.sin(self.azimuth), np.cos(p)], 1
        )

    def shrink_for(self, radius: float) -> float:
        """The uniform shrink that gives ``radius`` (m), interpolated."""
        return float(np.interp(radius, self._radii, self._shrinks))

    def holds(self, reference: ReferenceSource, radius: float, times: Array) -> bool:
        """Whether the distribution is feasible at every time of ``times`` (s) for the team
        at ``radius`` carried along ``reference``."""
        cfg = self.system
        local = self.directions(self.shrink_for(radius))
        for t in times:
            ref = reference.sample(float(t))
            R = ref.rotation
            B, bias, g_L = payload_terms(self.body, R, ref.velocity[3:], cfg.gravity)
            wrench = B @ ref.acceleration + bias - g_L
            A = self.selection @ wrench_matrix(local @ R.T, self.attach @ R.T).T
            _, feasible, *_ = solve_tensions(
                np.ascontiguousarray(A),
                self.selection @ wrench,
                *self._bounds,
                cfg.td_relax_weight,
                *self._starts,
            )
            if not feasible:
                return False
        return True
