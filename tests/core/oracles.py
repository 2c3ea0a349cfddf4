"""Independent routes to what the maths core computes, used only as test oracles.

Each is written the way the paper (or Newton) states it, not the way the core computes
it: Proposition 1 with the paper's block matrices, forward dynamics of the payload and
the quadrotors, and the unbounded tension distribution through an explicit null-space
basis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rcdpr_env.core.dynamics import RigidBodyParams, payload_terms
from rcdpr_env.core.geometry import E3, Array, cross
from rcdpr_env.core.kinematics import attachment_jacobian, block_diagonal, null_space_jacobian
from rcdpr_env.core.tension import RANK_TOL, pseudo_inverse_tensions


@dataclass(frozen=True)
class AnchorDecomposition:
    """Anchor velocity and acceleration split on R(N) and K(N) (Proposition 1)."""

    velocity_range: Array
    velocity_null: Array
    acceleration_range: Array
    acceleration_null: Array


def proposition1(
    n: Array,
    n_dot: Array,
    n_ddot: Array,
    b: Array,
    lengths: Array,
    twist: Array,
    accel: Array,
    xi_dot: Array,
    chi_dot: Array,
) -> AnchorDecomposition:
    """Eqs. (8)–(11) with the centripetal term ``c_i = ω × (ω × b_i)`` restored.

    Returns stacked 3m-vectors. Written with the paper's matrices on purpose: it is
    an independent route to the anchor motion, used as a test oracle.
    """
    N = block_diagonal(n)
    N_dot = block_diagonal(n_dot)
    N_ddot = block_diagonal(n_ddot)
    J_xi = attachment_jacobian(b)
    J_R = N.T @ J_xi
    J_K = null_space_jacobian(n, b)
    omega = twist[3:]
    c = cross(np.broadcast_to(omega, b.shape), cross(np.broadcast_to(omega, b.shape), b))
    c = c.reshape(-1)
    apparent = N @ N_dot.T @ (xi_dot.reshape(-1) - chi_dot.reshape(-1))
    P_range = N @ N.T
    return AnchorDecomposition(
        velocity_range=N @ J_R @ twist,
        velocity_null=N_dot @ lengths + J_K @ twist,
        acceleration_range=N @ J_R @ accel + apparent + P_range @ c,
        acceleration_null=N_ddot @ lengths
        + J_K @ accel
        - apparent
        + (np.eye(len(c)) - P_range) @ c,
    )


def payload_acceleration(
    body: RigidBodyParams, rotation: Array, omega: Array, wrench: Array, gravity: float
) -> Array:
    """Forward dynamics: ``ẍ = B_L⁻¹ (w − C_L ẋ + g_L)`` for a wrench ``w`` about O_L."""
    B, bias, g_L = payload_terms(body, rotation, omega, gravity)
    return np.asarray(np.linalg.solve(B, wrench - bias + g_L), dtype=np.float64)


def quadrotor_acceleration(
    mass: Array, thrust: Array, drone_rotation: Array, tension: Array, n: Array, gravity: float
) -> Array:
    """``ä_i = −g e3 + (τ_i R_Qi e3 − t_i n_i) / m_i`` (eq. 20 with z up), batched over drones."""
    thrust_dir = drone_rotation[:, :, 2]
    force = thrust[:, None] * thrust_dir - tension[:, None] * n
    return np.asarray(-gravity * E3 + force / np.asarray(mass)[..., None], dtype=np.float64)


def null_space_basis(A: Array) -> Array:
    """Orthonormal Q (m×(m−rank)) whose columns span the null space of A (eq. 26)."""
    _, s, Vt = np.linalg.svd(A)
    rank = int(np.sum(s > RANK_TOL * max(s.max(initial=0.0), 1e-300)))
    return Vt[rank:].T


def unbounded_tensions(A: Array, f: Array, t_mid: Array) -> Array:
    """Eq. (26) with the λ that minimises ½‖t − t_m‖², ignoring the bounds."""
    t0 = pseudo_inverse_tensions(A, f)
    Q = null_space_basis(A)
    return t0 + Q @ (Q.T @ (t_mid - t0))
