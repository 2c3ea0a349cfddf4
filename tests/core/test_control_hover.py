"""Quadrotor laws at hover and the task-space law at the reference (eqs. 23, 27–28).

Oracles: Newton's second law through ``quadrotor_acceleration`` and the payload forward
dynamics ``payload_acceleration`` (both independent of the controllers' formulas).
"""

from __future__ import annotations

import numpy as np
import pytest

from rcdpr_env.core.control import (
    DroneStates,
    PayloadState,
    drone_force,
    geometric_attitude,
    near_hover_attitude,
    task_space_wrench,
)
from rcdpr_env.core.dynamics import RigidBodyParams
from rcdpr_env.core.geometry import normalize, quat_to_rotation, rotation_from_rpy
from rcdpr_env.sim.loop import drone_attitude_for_force
from tests.core.oracles import payload_acceleration, quadrotor_acceleration

G = 9.81


def _hover_drones(rng: np.random.Generator, m: int = 5, zyx_yaw_zero: bool = False):
    """Drones whose body z axis is along the hover force ``m g e3 + t n``.

    With ``zyx_yaw_zero`` the attitude is ``Rz(0) Ry(θ) Rx(φ)`` (the near-hover law's yaw
    convention); otherwise it is the geometric law's (heading along world x).
    """
    mass = rng.uniform(0.5, 2.0, m)
    n = normalize(rng.normal(size=(m, 3)) + np.array([0, 0, 2.0]))
    tension = rng.uniform(0.5, 5.0, m)
    pos = rng.normal(size=(m, 3))
    F = mass[:, None] * G * np.array([0, 0, 1.0]) + tension[:, None] * n
    if zyx_yaw_zero:
        pitch = np.arctan2(F[:, 0], F[:, 2])
        roll = np.arctan2(-F[:, 1], np.hypot(F[:, 0], F[:, 2]))
        R = np.array([rotation_from_rpy([r, p, 0.0]) for r, p in zip(roll, pitch, strict=True)])
    else:
        R = np.array([quat_to_rotation(q) for q in drone_attitude_for_force(F)])
    drones = DroneStates(pos, np.zeros((m, 3)), R, np.zeros((m, 3)))
    return mass, n, tension, drones


@pytest.mark.parametrize("law", ["geometric", "near_hover"])
def test_hover_is_an_exact_equilibrium(law: str) -> None:
    """At the reference with R e3 ∥ F, thrust balances gravity and the cable: ä = 0, ζ = 0."""
    rng = np.random.default_rng(1)
    mass, n, tension, drones = _hover_drones(rng, zyx_yaw_zero=law == "near_hover")
    zeros = np.zeros_like(drones.position)
    F = drone_force(mass, drones.position, zeros, zeros, drones, tension, n, 25.0, 10.0, G)
    inertia = np.array([0.01, 0.01, 0.02])
    limits = (100.0, np.array([5.0, 5.0, 5.0]))
    if law == "geometric":
        cmd = geometric_attitude(F, drones, np.zeros(len(mass)), inertia, 2.0, 0.25, *limits)
    else:
        cmd = near_hover_attitude(F, drones, np.zeros(len(mass)), inertia, 100.0, 20.0, *limits)
    acc = quadrotor_acceleration(mass, cmd.thrust, drones.rotation, tension, n, G)
    np.testing.assert_allclose(acc, 0.0, atol=1e-12)
    np.testing.assert_allclose(cmd.torque, 0.0, atol=1e-12)


def test_position_error_pushes_towards_the_reference() -> None:
    """A drone below its reference asks for more upward force (k2 > 0 sign check)."""
    rng = np.random.default_rng(2)
    mass, n, tension, drones = _hover_drones(rng)
    zeros = np.zeros_like(drones.position)
    above = drones.position + np.array([0, 0, 0.1])
    F0 = drone_force(mass, drones.position, zeros, zeros, drones, tension, n, 25.0, 10.0, G)
    F1 = drone_force(mass, above, zeros, zeros, drones, tension, n, 25.0, 10.0, G)
    np.testing.assert_allclose(F1[:, 2] - F0[:, 2], mass * 25.0 * 0.1, rtol=1e-12)


def test_task_space_wrench_at_reference_reproduces_the_reference_acceleration() -> None:
    """With zero error, f_d fed to the forward dynamics gives ẍ = ẍ_d (eq. 23 is exact)."""
    rng = np.random.default_rng(3)
    body = RigidBodyParams(1.3, np.array([0.02, -0.01, -0.03]), np.diag([0.02, 0.03, 0.04]))
    R = rotation_from_rpy(rng.uniform(-0.5, 0.5, 3))
    twist = rng.normal(size=6)
    accel = rng.normal(size=6)
    state = PayloadState(rng.normal(size=3), R, twist)
    f = task_space_wrench(
        body, state, state.position, R, twist, accel, np.full(6, 16.0), np.full(6, 8.0), G
    )
    np.testing.assert_allclose(payload_acceleration(body, R, twist[3:], f, G), accel, atol=1e-10)


def test_task_space_wrench_at_rest_compensates_gravity() -> None:
    """At rest on the reference: force (0, 0, m g), torque c × (0, 0, m g) about O_L."""
    c = np.array([0.05, -0.02, -0.04])
    body = RigidBodyParams(2.0, c, np.diag([0.02, 0.03, 0.04]))
    state = PayloadState(np.zeros(3), np.eye(3), np.zeros(6))
    f = task_space_wrench(
        body,
        state,
        np.zeros(3),
        np.eye(3),
        np.zeros(6),
        np.zeros(6),
        np.full(6, 16.0),
        np.full(6, 8.0),
        G,
    )
    weight = np.array([0, 0, 2.0 * G])
    np.testing.assert_allclose(f, np.r_[weight, np.cross(c, weight)], atol=1e-12)
