"""Internal-motion strategies for the closed loop: who chooses ω_n at each control tick.

Each strategy maps the reference cable directions and the payload reference to
``(ω_n, ω̇_n)`` (both ``(m, 3)``, world frame) using the pure laws of
:mod:`rcdpr_env.core.internal_motion`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, Protocol

import numba
import numpy as np

from rcdpr_env.core.geometry import Array
from rcdpr_env.core.internal_motion import fixed_in_payload_frame, shrink_bloom
from rcdpr_env.sim.references import PayloadReference, quintic_smoothstep


class InternalMotionStrategy(Protocol):
    """Chooses the cable angular velocities at each tick."""

    def reset(self) -> None: ...

    def rates(
        self, t: float, n: Array, n_dot: Array, ref: PayloadReference
    ) -> tuple[Array, Array]: ...


class FixedInPayloadFrame:
    """Eq. (29): cables rotate rigidly with the payload *reference*, ω_ni = ω_d."""

    def reset(self) -> None:
        """Stateless."""

    def rates(self, t: float, n: Array, n_dot: Array, ref: PayloadReference) -> tuple[Array, Array]:
        """ω_n = ω_d and ω̇_n = ω̇_d for every cable."""
        return fixed_in_payload_frame(ref.velocity[3:], ref.acceleration[3:], n.shape[0])


class ShrinkBloom:
    """Eq. (30) with a smooth schedule α(t): α > 0 shrinks the team, α < 0 blooms it.

    ``schedule`` is a list of ``(t_start, t_end, alpha)`` windows; within each, α
    rises from 0 to ``alpha`` and back over ``ramp`` seconds with the quintic
    smoothstep, so α is C² and ω̇_n is exact.
    """

    def __init__(self, schedule: Sequence[Sequence[float]], ramp: float = 1.0) -> None:
        self.schedule = [(float(a), float(b), float(c)) for a, b, c in schedule]
        for k, (start, end, _) in enumerate(self.schedule):
            if end - start < 2 * ramp:
                raise ValueError(
                    f"internal_motion.schedule[{k}]: window must last >= 2 * ramp = {2 * ramp} s"
                )
        self.ramp = float(ramp)

    def reset(self) -> None:
        """Stateless."""

    def alpha(self, t: float) -> tuple[float, float]:
        """α(t) and α̇(t)."""
        value, rate = 0.0, 0.0
        for start, end, amp in self.schedule:
            up, dup, _ = quintic_smoothstep(np.clip((t - start) / self.ramp, 0.0, 1.0))
            down, ddown, _ = quintic_smoothstep(np.clip((end - t) / self.ramp, 0.0, 1.0))
            # The smoothstep's slope vanishes at 0 and 1, so clipping keeps α̇ exact.
            value += amp * float(up) * float(down)
            rate += amp * (float(dup) * float(down) - float(up) * float(ddown)) / self.ramp
        return value, rate

    def rates(self, t: float, n: Array, n_dot: Array, ref: PayloadReference) -> tuple[Array, Array]:
        """ω_ni = α (n_i × e3) and its exact derivative."""
        a, a_dot = self.alpha(t)
        return shrink_bloom(n, n_dot, a, a_dot)


class GivenRates:
    """ω_n set from outside (the learning environment); held until changed."""

    def __init__(self, num_cables: int) -> None:
        self._omega = np.zeros((num_cables, 3))
        self._omega_dot = np.zeros((num_cables, 3))

    def reset(self) -> None:
        """Back to no internal motion."""
        self._omega[:] = 0.0
        self._omega_dot[:] = 0.0

    def set(self, omega: Array, omega_dot: Array) -> None:
        """Rates to use from the next tick on."""
        self._omega[:] = omega
        self._omega_dot[:] = omega_dot

    def rates(self, t: float, n: Array, n_dot: Array, ref: PayloadReference) -> tuple[Array, Array]:
        """The rates last given."""
        return self._omega.copy(), self._omega_dot.copy()


class FilteredRates:
    """Commanded cable rates, smoothed by a critically damped 2nd-order filter per cable.

    The learning environment sets a target angular velocity per cable (``set_target``)
    once per env step; every control tick advances the filter by ``dt``, so the rate
    ω_rel is C¹ and its derivative continuous: the reference anchors stay twice
    differentiable and the feed-forward ``ω̇_n`` is the filter's own derivative (exact).

    ``frame = "payload"``: ω_rel is expressed in the payload reference frame and added
    to the reference rotation, ``ω_n = ω_d + R_d ω_rel`` (zero command is eq. 29);
    ``frame = "world"``: ``ω_n = ω_rel`` (zero command holds the cables still in W).
    """

    def __init__(self, num_cables: int, frame: str, time_constant: float, dt: float) -> None:
        if frame not in ("payload", "world"):
            raise ValueError(f"action_frame must be one of {{'payload', 'world'}}, got {frame!r}")
        self.frame = frame
        self.natural_freq = 1.0 / time_constant
        self.dt = dt
        self.target = np.zeros((num_cables, 3))
        self.rate = np.zeros((num_cables, 3))
        self.rate_dot = np.zeros((num_cables, 3))

    def reset(self) -> None:
        """At rest, no command."""
        self.target[:] = 0.0
        self.rate = np.zeros_like(self.target)
        self.rate_dot = np.zeros_like(self.target)

    def set_target(self, target: Array) -> None:
        """Target ω_rel ``(m, 3)`` in the action frame, held until the next call."""
        self.target[:] = target

    def rates(self, t: float, n: Array, n_dot: Array, ref: PayloadReference) -> tuple[Array, Array]:
        """World ``(ω_n, ω̇_n)`` from the current filter state, then advance the filter."""
        omega_n, omega_n_dot, self.rate, self.rate_dot = _filtered_rates(
            self.rate,
            self.rate_dot,
            self.target,
            self.natural_freq,
            self.dt,
            self.frame == "payload",
            ref.rotation,
            ref.velocity[3:],
            ref.acceleration[3:],
        )
        return omega_n, omega_n_dot


@numba.njit(cache=True)
def _filtered_rates(
    rate: Array,
    rate_dot: Array,
    target: Array,
    w: float,
    dt: float,
    payload_frame: bool,
    R: Array,
    omega: Array,
    omega_dot: Array,
):
    """:meth:`FilteredRates.rates`: ``(ω_n, ω̇_n, next rate, next rate_dot)``.

    The filter is a semi-implicit Euler step of ``r̈ = w² (target − r) − 2 w ṙ``; in the
    payload frame ``ω_n = ω_d + R_d r`` and ``ω̇_n = ω̇_d + R_d ṙ + ω_d × (R_d r)``.
    """
    m = rate.shape[0]
    next_rate_dot = rate_dot + dt * (w * w * (target - rate) - 2.0 * w * rate_dot)
    next_rate = rate + dt * next_rate_dot
    if not payload_frame:
        return rate.copy(), rate_dot.copy(), next_rate, next_rate_dot
    omega_n = np.empty((m, 3))
    omega_n_dot = np.empty((m, 3))
    for i in range(m):
        rw = np.empty(3)
        for a in range(3):
            rw[a] = R[a, 0] * rate[i, 0] + R[a, 1] * rate[i, 1] + R[a, 2] * rate[i, 2]
            rdw = R[a, 0] * rate_dot[i, 0] + R[a, 1] * rate_dot[i, 1] + R[a, 2] * rate_dot[i, 2]
            omega_n[i, a] = omega[a] + rw[a]
            omega_n_dot[i, a] = omega_dot[a] + rdw
        omega_n_dot[i, 0] += omega[1] * rw[2] - omega[2] * rw[1]
        omega_n_dot[i, 1] += omega[2] * rw[0] - omega[0] * rw[2]
        omega_n_dot[i, 2] += omega[0] * rw[1] - omega[1] * rw[0]
    return omega_n, omega_n_dot, next_rate, next_rate_dot


def make_strategy(spec: Mapping[str, Any], num_cables: int) -> InternalMotionStrategy:
    """Build a strategy from ``{"kind": "fixed_in_payload" | "shrink_bloom" | "given"}``."""
    kind = spec.get("kind")
    if kind == "fixed_in_payload":
        return FixedInPayloadFrame()
    if kind == "shrink_bloom":
        return ShrinkBloom(spec["schedule"], float(spec.get("ramp", 1.0)))
    if kind == "given":
        return GivenRates(num_cables)
    raise ValueError(
        "internal_motion.kind must be one of {'fixed_in_payload', 'shrink_bloom', 'given'}, "
        f"got {kind!r}"
    )
