"""Internal-motion strategies for the closed loop: who chooses ω_n at each control tick.

Each strategy maps the reference cable directions and the payload reference to
``(ω_n, ω̇_n)`` (both ``(m, 3)``, world frame) using the pure laws of
:mod:`rcdpr_env.core.internal_motion`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, Protocol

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
