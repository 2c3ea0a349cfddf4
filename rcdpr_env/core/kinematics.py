"""Differential kinematics of the payload, cables and anchors (paper Sec. III).

Cable directions are stored as an ``(m, 3)`` array ``n`` (row i is n_i in the world
frame) rather than the paper's block-diagonal ``N ∈ R^{3m×m}``; :func:`block_diagonal`
builds the paper's matrix for the identities of Lemma 1 and Proposition 1.
Attachment vectors ``b`` are ``(m, 3)`` world-frame rows ``b_i = R b_i^L``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rcdpr_env.core.geometry import Array, cross, exp_so3, normalize, skew


@dataclass(frozen=True)
class PointKinematics:
    """Positions, velocities and accelerations of m points, each ``(m, 3)``."""

    position: Array
    velocity: Array
    acceleration: Array


def attachment_kinematics(
    position: Array, rotation: Array, twist: Array, accel: Array, attach_local: Array
) -> PointKinematics:
    """ξ_i, ξ̇_i, ξ̈_i of the attachment points B_i from the payload motion.

    ``twist = (ṗ, ω)`` and ``accel = (p̈, ω̇)`` are world-frame 6-vectors; the
    centripetal term ``ω × (ω × b_i)`` is included (docs/model.md §8, erratum on eq. 9).
    """
    b = attach_local @ rotation.T
    omega, omega_dot = twist[3:], accel[3:]
    w_cross_b = cross(np.broadcast_to(omega, b.shape), b)
    xi = position + b
    xi_dot = twist[:3] + w_cross_b
    xi_ddot = (
        accel[:3]
        + cross(np.broadcast_to(omega_dot, b.shape), b)
        + cross(np.broadcast_to(omega, b.shape), w_cross_b)
    )
    return PointKinematics(xi, xi_dot, xi_ddot)


def cable_direction_rates(n: Array, omega_n: Array, omega_n_dot: Array) -> tuple[Array, Array]:
    """ṅ_i = ω_ni × n_i and n̈_i = ω̇_ni × n_i + ω_ni × ṅ_i for every cable."""
    n_dot = cross(omega_n, n)
    n_ddot = cross(omega_n_dot, n) + cross(omega_n, n_dot)
    return n_dot, n_ddot


def anchor_kinematics(
    attach: PointKinematics, n: Array, n_dot: Array, n_ddot: Array, lengths: Array
) -> PointKinematics:
    """χ = ξ + Nρ, χ̇ = ξ̇ + Ṅρ, χ̈ = ξ̈ + N̈ρ (eqs. 2, 4, 5): the anchors A_i."""
    rho = lengths[:, None]
    return PointKinematics(
        attach.position + rho * n,
        attach.velocity + rho * n_dot,
        attach.acceleration + rho * n_ddot,
    )


def cable_directions(anchors: Array, attach_points: Array) -> tuple[Array, Array]:
    """Unit directions from B_i to A_i and the distances ‖A_i − B_i‖ (measured cables)."""
    d = anchors - attach_points
    dist = np.linalg.norm(d, axis=-1)
    return d / dist[:, None], dist


def wrench_matrix(n: Array, b: Array) -> Array:
    """``J_R`` (m×6), row i = ``[n_iᵀ, (b_i × n_i)ᵀ]``; the cable wrench is ``J_Rᵀ t`` (eq. 12)."""
    return np.concatenate([n, cross(b, n)], axis=1)


def block_diagonal(n: Array) -> Array:
    """The paper's N ∈ R^{3m×m} (eq. 3) from the ``(m, 3)`` directions."""
    m = n.shape[0]
    N = np.zeros((3 * m, m))
    for i in range(m):
        N[3 * i : 3 * i + 3, i] = n[i]
    return N


def attachment_jacobian(b: Array) -> Array:
    """``J_ξ`` (3m×6) with blocks ``[I, −[b_i]×]`` so that ``ξ̇ = J_ξ ẋ``."""
    m = b.shape[0]
    J = np.zeros((m, 3, 6))
    J[:, :, :3] = np.eye(3)
    J[:, :, 3:] = -skew(b)
    return J.reshape(3 * m, 6)


def null_space_jacobian(n: Array, b: Array) -> Array:
    """``J_K = (I − N Nᵀ) J_ξ`` (eq. 13)."""
    N = block_diagonal(n)
    return (np.eye(N.shape[0]) - N @ N.T) @ attachment_jacobian(b)


def integrate_directions(n: Array, omega_n: Array, dt: float) -> Array:
    """Rotate each n_i by ``exp([ω_ni]× dt)``: exact for constant ω_n, stays on the sphere.

    This is Remark 5's forward kinematics: N is integrated from its reference
    value with the chosen internal motion. The result is renormalised against
    round-off accumulation over long runs.
    """
    R = exp_so3(omega_n * dt)
    return normalize(np.einsum("mij,mj->mi", R, n))
