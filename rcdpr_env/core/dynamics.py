"""Payload and quadrotor dynamics (paper Sec. IV, eqs. 15–22, signs per docs/model.md §8).

The payload equation is written about the frame origin O_L (not the centre of
mass): ``B_L ẍ + C_L ẋ − g_L = J_Rᵀ t`` with ``ẍ = (p̈, ω̇)`` in the world frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rcdpr_env.core.geometry import Array, cross, skew


@dataclass(frozen=True)
class RigidBodyParams:
    """Mass, centre of mass in the body frame, and inertia about the centre of mass (body axes)."""

    mass: float
    com_local: Array
    inertia_com: Array


def payload_terms(
    body: RigidBodyParams, rotation: Array, omega: Array, gravity: float
) -> tuple[Array, Array, Array]:
    """``(B_L, C_L ẋ, g_L)`` of eqs. (16)–(19) for the current pose and angular velocity."""
    m = body.mass
    c = rotation @ body.com_local
    c_x = skew(c)
    H = rotation @ body.inertia_com @ rotation.T + m * c_x @ c_x.T
    B = np.empty((6, 6))
    B[:3, :3] = m * np.eye(3)
    B[:3, 3:] = m * c_x.T
    B[3:, :3] = m * c_x
    B[3:, 3:] = H
    bias = np.concatenate([m * cross(omega, cross(omega, c)), cross(omega, H @ omega)])
    g_L = np.array([0.0, 0.0, -m * gravity, -m * c[1] * gravity, m * c[0] * gravity, 0.0])
    return B, bias, g_L
