"""Internal motions: cable angular velocities ω_n in K(N) (paper Sec. VI, eqs. 29–30).

Each strategy returns ``(ω_n, ω̇_n)``, both ``(m, 3)`` in the world frame, from which
:func:`rcdpr_env.core.kinematics.cable_direction_rates` gives ṅ and n̈. Only the part
of ω_ni orthogonal to n_i moves the cable; the rest spins it about itself.
"""

from __future__ import annotations

import numpy as np

from rcdpr_env.core.geometry import E3, Array, cross, tangent_basis


def fixed_in_payload_frame(omega: Array, omega_dot: Array, num_cables: int) -> tuple[Array, Array]:
    """Eq. (29): every cable rotates rigidly with the payload, ω_ni = ω, ω̇_ni = ω̇."""
    return np.tile(omega, (num_cables, 1)), np.tile(omega_dot, (num_cables, 1))


def shrink_bloom(n: Array, n_dot: Array, alpha: float, alpha_dot: float) -> tuple[Array, Array]:
    """Eq. (30): ω_ni = α (n_i × e3); α > 0 turns cables towards vertical (shrink).

    ``n_dot`` is the current ṅ (from the previous tick) so that
    ``ω̇_ni = α̇ (n_i × e3) + α (ṅ_i × e3)`` is exact.
    """
    e3 = np.broadcast_to(E3, n.shape)
    return alpha * cross(n, e3), alpha_dot * cross(n, e3) + alpha * cross(n_dot, e3)


def rates_to_omega(n: Array, rates: Array) -> Array:
    """ω_n ⊥ n realising the tangent rates ``rates[:, 0]·u + rates[:, 1]·v`` of ṅ.

    ``(u, v)`` is :func:`rcdpr_env.core.geometry.tangent_basis` (azimuth, elevation);
    the minimal ω_n with ``ω_n × n = ṅ`` is ``n × ṅ``.
    """
    u, v = tangent_basis(n)
    n_dot = rates[:, :1] * u + rates[:, 1:2] * v
    return cross(n, n_dot)
