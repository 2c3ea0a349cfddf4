"""Controllers of the dual-space scheme (paper Sec. V): task space and quadrotors.

* :func:`task_space_wrench` — eq. (23), closed-loop inverse dynamics of the payload
  with a rotation-error vector in place of the roll-pitch-yaw difference.
* :func:`drone_force` — the force each quadrotor must produce, eq. (27)'s outer loop
  with the sign of docs/model.md §8: ``F_i = m_i (ÿ_i + g e3) + t_di n_i``.
* :func:`geometric_attitude` — thrust and torques from F_i by the SE(3) controller of
  Lee, Leok and McClamroch (2010).
* :func:`near_hover_attitude` — the paper's near-hover law (eqs. 27–28).

All are pure functions, batched over the m drones where that applies.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rcdpr_env.core.dynamics import RigidBodyParams, payload_terms
from rcdpr_env.core.geometry import E3, Array, cross, normalize, rotation_error, vee


@dataclass(frozen=True)
class PayloadState:
    """Measured payload pose and world-frame twist ``(ṗ, ω)``."""

    position: Array
    rotation: Array
    twist: Array


@dataclass(frozen=True)
class DroneStates:
    """Measured states of the m drones: positions, velocities, rotations, body rates."""

    position: Array  # (m, 3)
    velocity: Array  # (m, 3)
    rotation: Array  # (m, 3, 3) body-to-world
    body_rate: Array  # (m, 3) angular velocity in the body frame


@dataclass(frozen=True)
class DroneCommand:
    """Actuator commands: collective thrust (N) and body torques (N m), saturated."""

    thrust: Array  # (m,)
    torque: Array  # (m, 3)


def pose_error(position_d: Array, rotation_d: Array, position: Array, rotation: Array) -> Array:
    """6-vector ``(p_d − p, log(R_d Rᵀ))``; the second part replaces ``ν_d − ν``."""
    return np.concatenate([position_d - position, rotation_error(rotation_d, rotation)])


def task_space_wrench(
    body: RigidBodyParams,
    state: PayloadState,
    position_d: Array,
    rotation_d: Array,
    twist_d: Array,
    accel_d: Array,
    kp: Array,
    kd: Array,
    gravity: float,
) -> Array:
    """Desired wrench ``f_d = B_L ẍ_cmd + C_L ẋ − g_L`` about O_L (eq. 23)."""
    error = pose_error(position_d, rotation_d, state.position, state.rotation)
    accel_cmd = accel_d + kd * (twist_d - state.twist) + kp * error
    B, bias, g_L = payload_terms(body, state.rotation, state.twist[3:], gravity)
    return B @ accel_cmd + bias - g_L


def drone_force(
    mass: Array,
    anchor_pos_d: Array,
    anchor_vel_d: Array,
    anchor_acc_d: Array,
    drones: DroneStates,
    tension_d: Array,
    cable_dir: Array,
    kp: float,
    kd: float,
    gravity: float,
) -> Array:
    """Force ``F_i = m_i (ÿ_i + g e3) + t_di n_i`` each drone's rotors must produce.

    ``ÿ_i = ä_di + k1 (ȧ_di − ȧ_i) + k2 (a_di − a_i)`` (eq. 27); ``n_i`` is the cable
    direction (from attachment to drone), along which the cable pulls the drone down.
    """
    y_ddot = (
        anchor_acc_d + kd * (anchor_vel_d - drones.velocity) + kp * (anchor_pos_d - drones.position)
    )
    return mass[:, None] * (y_ddot + gravity * E3) + tension_d[:, None] * cable_dir


def _saturate(thrust: Array, torque: Array, max_thrust: float, max_torque: Array) -> DroneCommand:
    return DroneCommand(np.clip(thrust, 0.0, max_thrust), np.clip(torque, -max_torque, max_torque))


def desired_attitude(force: Array, yaw_d: Array) -> Array:
    """Rotations ``(m, 3, 3)`` with body z along each force and heading ``yaw_d`` (Lee et al.)."""
    b3 = normalize(force)
    heading = np.stack([np.cos(yaw_d), np.sin(yaw_d), np.zeros_like(yaw_d)], axis=-1)
    b2 = normalize(cross(b3, heading))
    b1 = cross(b2, b3)
    return np.stack([b1, b2, b3], axis=-1)


def geometric_attitude(
    force: Array,
    drones: DroneStates,
    yaw_d: Array,
    inertia: Array,
    k_rot: float,
    k_rate: float,
    max_thrust: float,
    max_torque: Array,
) -> DroneCommand:
    """SE(3) attitude law: thrust ``F·R e3``; torque ``−k_R e_R − k_Ω Ω + Ω × JΩ``.

    The desired body z axis is ``F/|F|`` and the desired heading ``yaw_d``; the
    desired body rate is taken as zero (the attitude loop is much faster than the
    anchor references). ``inertia`` is the diagonal (3,) of each drone.
    """
    R = drones.rotation
    R_d = desired_attitude(force, yaw_d)
    thrust = np.einsum("mi,mi->m", force, R[:, :, 2])
    e_rot = 0.5 * vee(np.einsum("mji,mjk->mik", R_d, R) - np.einsum("mji,mjk->mik", R, R_d))
    omega = drones.body_rate
    torque = -k_rot * e_rot - k_rate * omega + cross(omega, inertia * omega)
    return _saturate(thrust, torque, max_thrust, max_torque)


def euler_rate_inverse(rpy: Array) -> Array:
    """``E(ν)⁻¹`` with ``ω_body = E⁻¹ ν̇`` for ZYX roll-pitch-yaw, batched ``(m, 3, 3)``."""
    roll, pitch = rpy[:, 0], rpy[:, 1]
    cr, sr, cp, sp = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch)
    zero, one = np.zeros_like(roll), np.ones_like(roll)
    return np.stack(
        [
            np.stack([one, zero, -sp], axis=-1),
            np.stack([zero, cr, sr * cp], axis=-1),
            np.stack([zero, -sr, cr * cp], axis=-1),
        ],
        axis=-2,
    )


def near_hover_attitude(
    force: Array,
    drones: DroneStates,
    yaw_d: Array,
    inertia: Array,
    kp: float,
    kd: float,
    max_thrust: float,
    max_torque: Array,
) -> DroneCommand:
    """The paper's near-hover law (eqs. 27–28) for the force F_i.

    Thrust ``τ = F_z / (cos φ cos θ)``. The desired roll and pitch solve
    ``R(φ_d, θ_d, ψ_d) e3 ∥ F`` exactly (the paper's matrix T, with the sign of
    its second row fixed for z up); torque ``ζ = J (−k_d ω + k_p E⁻¹ (ν_d − ν))``.
    """
    R = drones.rotation
    roll = np.arctan2(R[:, 2, 1], R[:, 2, 2])
    pitch = -np.arcsin(np.clip(R[:, 2, 0], -1.0, 1.0))
    yaw = np.arctan2(R[:, 1, 0], R[:, 0, 0])
    thrust = force[:, 2] / (np.cos(roll) * np.cos(pitch))
    c, s = np.cos(yaw_d), np.sin(yaw_d)
    # Rotate the horizontal force into the desired heading frame.
    fx = c * force[:, 0] + s * force[:, 1]
    fy = -s * force[:, 0] + c * force[:, 1]
    roll_d = np.arctan2(-fy, np.hypot(fx, force[:, 2]))
    pitch_d = np.arctan2(fx, force[:, 2])
    rpy = np.stack([roll, pitch, yaw], axis=-1)
    error = np.stack([roll_d, pitch_d, yaw_d], axis=-1) - rpy
    error[:, 2] = (error[:, 2] + np.pi) % (2 * np.pi) - np.pi
    rate_cmd = np.einsum("mij,mj->mi", euler_rate_inverse(rpy), error)
    torque = inertia * (-kd * drones.body_rate + kp * rate_cmd)
    return _saturate(thrust, torque, max_thrust, max_torque)
