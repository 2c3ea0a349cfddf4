"""Tests for rcdpr_env.core.control (paper Sec. V, eqs. 23, 27–28, signs per docs/model.md §8).

Oracles: Newton–Euler inverse dynamics written here (core_testlib), force balance of
each drone summed by hand, the desired attitude built independently from F and the
heading, the closed form of the SO(3) error of exp(φ), the Euler-rate matrix E(ν)
as printed in the brief, scipy rotations, and finite differences.

Tolerances: everything is a few dozen flops on O(10) numbers: ``1e-10`` (scaled by
the magnitudes involved) is ~1e4 ulps, far below any modelling error.
"""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from scipy.spatial.transform import Rotation

from rcdpr_env.core.control import (
    DroneStates,
    PayloadState,
    drone_force,
    euler_rate_inverse,
    geometric_attitude,
    near_hover_attitude,
    pose_error,
    task_space_wrench,
)
from rcdpr_env.core.dynamics import RigidBodyParams
from rcdpr_env.core.geometry import rotation_from_rpy
from tests.core.core_testlib import (
    GRAVITY,
    HYP,
    Body,
    bodies,
    finite,
    inverse_dynamics_wrench,
    rotations,
    rotvec_matrix,
    up_directions,
    vectors,
)
from tests.core.oracles import payload_acceleration, quadrotor_acceleration

E3 = np.array([0.0, 0.0, 1.0])
BIG = 1e9  # "no saturation" limits


def _params(body: Body) -> RigidBodyParams:
    return RigidBodyParams(body.mass, body.com_local, body.inertia_com)


def _close(a, b, rel=1e-10):
    np.testing.assert_allclose(a, b, atol=rel * max(1.0, np.abs(b).max()), rtol=0)


gains = hnp.arrays(np.float64, 6, elements=finite(0.5, 30.0))


# ------------------------------------------------------------------ task space (eq. 23)
@HYP
@given(
    body=bodies(),
    R=rotations(),
    p=vectors(3, 2.0),
    twist=vectors(6, 2.0),
    accel_d=vectors(6, 5.0),
    kp=gains,
    kd=gains,
)
def test_wrench_at_reference_is_inverse_dynamics(body, R, p, twist, accel_d, kp, kd):
    """State == reference: f_d == B ẍ_d + C ẋ − g (the Newton–Euler wrench for ẍ_d),
    and feeding f_d to payload_acceleration returns ẍ_d."""
    state = PayloadState(p, R, twist)
    f_d = task_space_wrench(_params(body), state, p, R, twist, accel_d, kp, kd, GRAVITY)
    _close(f_d, inverse_dynamics_wrench(body, R, twist[3:], accel_d))
    acc = payload_acceleration(_params(body), R, twist[3:], f_d, GRAVITY)
    _close(acc, accel_d, rel=1e-9)


@HYP
@given(
    body=bodies(),
    R=rotations(),
    Rd=rotations(),
    p=vectors(3, 2.0),
    pd=vectors(3, 2.0),
    twist=vectors(6, 2.0),
    twist_d=vectors(6, 2.0),
    accel_d=vectors(6, 5.0),
    kp=gains,
    kd=gains,
)
def test_wrench_with_errors_is_inverse_dynamics_of_pd_command(
    body, R, Rd, p, pd, twist, twist_d, accel_d, kp, kd
):
    """General state: f_d is the Newton–Euler wrench of ẍ_cmd = ẍ_d + K1(ẋ_d − ẋ) + K2 e,
    e = (p_d − p, rotvec(R_d Rᵀ)) with the rotation vector from scipy."""
    rel = Rotation.from_matrix(Rd @ R.T).as_rotvec()
    if np.linalg.norm(rel) > np.pi - 1e-2:  # log near π is covered in test_geometry
        return
    err = np.r_[pd - p, rel]
    np.testing.assert_allclose(pose_error(pd, Rd, p, R), err, atol=1e-10)
    cmd = accel_d + kd * (twist_d - twist) + kp * err
    f_d = task_space_wrench(
        _params(body), PayloadState(p, R, twist), pd, Rd, twist_d, accel_d, kp, kd, GRAVITY
    )
    _close(f_d, inverse_dynamics_wrench(body, R, twist[3:], cmd))


@HYP
@given(body=bodies(), R=rotations(), p=vectors(3, 2.0), kp=gains, kd=gains)
def test_hover_wrench_is_gravity_compensation(body, R, p, kp, kd):
    """At rest on the reference: f_d = (0, 0, m g, c × (0, 0, m g)) with c = R c^L."""
    f_d = task_space_wrench(
        _params(body),
        PayloadState(p, R, np.zeros(6)),
        p,
        R,
        np.zeros(6),
        np.zeros(6),
        kp,
        kd,
        GRAVITY,
    )
    weight = np.array([0.0, 0.0, body.mass * GRAVITY])
    c = R @ body.com_local
    np.testing.assert_allclose(f_d, np.r_[weight, np.cross(c, weight)], atol=1e-12)


@HYP
@given(body=bodies(), R=rotations(), p=vectors(3, 2.0), depth=finite(1e-3, 1.0), kp=gains, kd=gains)
def test_error_feedback_signs(body, R, p, depth, kp, kd):
    """Below the reference, or sinking, gives more upward force than m g (by exactly
    m K2 δ and m K1 v); a payload rolled by −ε about x (COM at O_L) gets a +x torque."""
    params, zero = _params(body), np.zeros(6)
    mg = body.mass * GRAVITY
    below = task_space_wrench(
        params, PayloadState(p - depth * E3, R, zero), p, R, zero, zero, kp, kd, GRAVITY
    )
    assert below[2] > mg
    np.testing.assert_allclose(below[2], mg + body.mass * kp[2] * depth, rtol=1e-12)
    sinking = task_space_wrench(
        params, PayloadState(p, R, np.r_[-depth * E3, 0, 0, 0]), p, R, zero, zero, kp, kd, GRAVITY
    )
    np.testing.assert_allclose(sinking[2], mg + body.mass * kd[2] * depth, rtol=1e-12)
    centred = RigidBodyParams(body.mass, np.zeros(3), body.inertia_com)
    rolled = rotvec_matrix(-depth * np.array([1.0, 0, 0])) @ R
    w = task_space_wrench(centred, PayloadState(p, rolled, zero), p, R, zero, zero, kp, kd, GRAVITY)
    assert w[3] > 0.0  # torque about +x pushes the roll back
    np.testing.assert_allclose(w[:3], [0, 0, mg], atol=1e-10)


# ------------------------------------------------------------------ drone outer loop (eq. 27)
def _desired_attitude(F: np.ndarray, yaw: float) -> np.ndarray:
    """R_d with body z along F and body x the heading (cos ψ, sin ψ, 0) projected on the
    plane ⊥ F (Lee et al. 2010), built by Gram–Schmidt."""
    b3 = F / np.linalg.norm(F)
    h = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    b1 = h - (h @ b3) * b3
    b1 /= np.linalg.norm(b1)
    return np.column_stack([b1, np.cross(b3, b1), b3])


def _rpy_for_force(F: np.ndarray, yaw: float) -> np.ndarray:
    """(φ, θ, ψ) with Rz(ψ)Ry(θ)Rx(φ) e3 = F/|F|: in the heading frame the direction is
    w = (sin θ cos φ, −sin φ, cos θ cos φ), so φ = −asin w_y, θ = atan2(w_x, w_z)."""
    w = Rotation.from_euler("z", -yaw).as_matrix() @ (F / np.linalg.norm(F))
    return np.array([-np.arcsin(w[1]), np.arctan2(w[0], w[2]), yaw])


@st.composite
def hover_scenarios(draw):
    """m drones at their references, at rest, each holding a cable with tension t_i
    along a random upward direction n_i."""
    m = draw(st.integers(1, 6))
    return dict(
        m=m,
        mass=draw(hnp.arrays(np.float64, m, elements=finite(0.3, 3.0))),
        pos=draw(vectors((m, 3), 3.0)),
        n=draw(up_directions(m, max_polar=1.2)),
        t=draw(hnp.arrays(np.float64, m, elements=finite(0.1, 10.0))),
        yaw=draw(hnp.arrays(np.float64, m, elements=finite(-3.0, 3.0))),
    )


def _hover_force(s):
    zero = np.zeros((s["m"], 3))
    states = DroneStates(s["pos"], zero, np.tile(np.eye(3), (s["m"], 1, 1)), zero)
    return drone_force(s["mass"], s["pos"], zero, zero, states, s["t"], s["n"], 10.0, 25.0, GRAVITY)


@HYP
@given(m=st.integers(1, 6), data=st.data())
def test_drone_force_formula(m, data):
    """F_i = m_i (ä_di + k1(ȧ_di − ȧ_i) + k2(a_di − a_i) + g e3) + t_di n_i, per drone."""
    mass = data.draw(hnp.arrays(np.float64, m, elements=finite(0.3, 3.0)))
    pos_d, vel_d, acc_d, pos, vel = (data.draw(vectors((m, 3), 3.0)) for _ in range(5))
    n = data.draw(up_directions(m))
    t = data.draw(hnp.arrays(np.float64, m, elements=finite(0.0, 10.0)))
    k1, k2 = 10.0, 25.0
    states = DroneStates(pos, vel, np.tile(np.eye(3), (m, 1, 1)), np.zeros((m, 3)))
    F = drone_force(mass, pos_d, vel_d, acc_d, states, t, n, k2, k1, GRAVITY)
    for i in range(m):
        y = acc_d[i] + k1 * (vel_d[i] - vel[i]) + k2 * (pos_d[i] - pos[i])
        np.testing.assert_allclose(F[i], mass[i] * (y + GRAVITY * E3) + t[i] * n[i], atol=1e-10)


@HYP
@given(s=hover_scenarios())
def test_geometric_hover_equilibrium(s):
    """Hover: F = m g e3 + t n; with R e3 ∥ F (R = R_d) the thrust balances exactly,
    τ R e3 − t n − m g e3 = 0 (and quadrotor_acceleration = 0), and the torque is zero."""
    F = _hover_force(s)
    np.testing.assert_allclose(
        F, s["mass"][:, None] * GRAVITY * E3 + s["t"][:, None] * s["n"], atol=1e-12
    )
    R = np.array([_desired_attitude(Fi, y) for Fi, y in zip(F, s["yaw"], strict=True)])
    zero = np.zeros((s["m"], 3))
    cmd = geometric_attitude(
        F,
        DroneStates(s["pos"], zero, R, zero),
        s["yaw"],
        np.array([0.01, 0.01, 0.02]),
        2.0,
        0.25,
        BIG,
        np.full(3, BIG),
    )
    residual = (
        cmd.thrust[:, None] * R[:, :, 2]
        - s["t"][:, None] * s["n"]
        - s["mass"][:, None] * GRAVITY * E3
    )
    np.testing.assert_allclose(residual, 0.0, atol=1e-12 * np.abs(F).max())
    np.testing.assert_allclose(
        quadrotor_acceleration(s["mass"], cmd.thrust, R, s["t"], s["n"], GRAVITY),
        0.0,
        atol=1e-12 * np.abs(F).max(),
    )
    np.testing.assert_allclose(cmd.torque, 0.0, atol=1e-12)


@HYP
@given(s=hover_scenarios())
def test_near_hover_desired_angles_and_equilibrium(s):
    """Near-hover law: with the drone level, k_p = 1, k_d = 0, J = 1 the torque equals
    ν_d − 0 (E⁻¹(0) = I), which reveals ν_d: R(φ_d, θ_d, ψ_d) e3 ∥ F with ψ_d the
    requested yaw, matching the angles solved here. At that attitude (zero rates) the
    thrust balances exactly and the torque vanishes."""
    F = _hover_force(s)
    m, zero = s["m"], np.zeros((s["m"], 3))
    level = DroneStates(s["pos"], zero, np.tile(np.eye(3), (m, 1, 1)), zero)
    probe = near_hover_attitude(F, level, s["yaw"], np.ones(3), 1.0, 0.0, BIG, np.full(3, BIG))
    nu_d = probe.torque
    for i in range(m):
        np.testing.assert_allclose(nu_d[i], _rpy_for_force(F[i], s["yaw"][i]), atol=1e-10)
        z = rotation_from_rpy(nu_d[i]) @ E3
        np.testing.assert_allclose(z, F[i] / np.linalg.norm(F[i]), atol=1e-10)
    R = np.array([Rotation.from_euler("ZYX", nu[::-1]).as_matrix() for nu in nu_d])
    cmd = near_hover_attitude(
        F,
        DroneStates(s["pos"], zero, R, zero),
        s["yaw"],
        np.array([0.01, 0.01, 0.02]),
        20.0,
        4.0,
        BIG,
        np.full(3, BIG),
    )
    np.testing.assert_allclose(
        quadrotor_acceleration(s["mass"], cmd.thrust, R, s["t"], s["n"], GRAVITY), 0.0, atol=1e-10
    )
    np.testing.assert_allclose(cmd.torque, 0.0, atol=1e-12)


# ------------------------------------------------------------------ attitude laws
@HYP
@given(
    F=vectors(3, 20.0).filter(lambda f: f[2] > 1.0),
    yaw=finite(-3.0, 3.0),
    phi=vectors(3, 1.7).filter(lambda p: 1e-6 < np.linalg.norm(p) < np.pi - 0.1),
    rate=vectors(3, 3.0),
)
def test_geometric_attitude_torque_closed_form(F, yaw, phi, rate):
    """With R = R_d exp([φ]x): e_R = ½ vee(R_dᵀR − RᵀR_d) = sin|φ| φ/|φ|, so the torque
    is −k_R sin|φ| φ̂ − k_Ω Ω + Ω × JΩ; the thrust is F · R e3 (clipped at 0)."""
    Rd = _desired_attitude(F, yaw)
    R = Rd @ rotvec_matrix(phi)
    J = np.array([0.01, 0.012, 0.02])
    k_R, k_W = 2.0, 0.25
    cmd = geometric_attitude(
        F[None],
        DroneStates(np.zeros((1, 3)), np.zeros((1, 3)), R[None], rate[None]),
        np.array([yaw]),
        J,
        k_R,
        k_W,
        BIG,
        np.full(3, BIG),
    )
    angle = np.linalg.norm(phi)
    expected = -k_R * np.sin(angle) * phi / angle - k_W * rate + np.cross(rate, J * rate)
    np.testing.assert_allclose(cmd.torque[0], expected, atol=1e-10)
    np.testing.assert_allclose(cmd.thrust[0], max(0.0, F @ R[:, 2]), atol=1e-10)


def test_geometric_attitude_error_sign_small_roll():
    """A small roll +ε about body x (drone otherwise at R_d) gives a negative x torque
    of −k_R sin ε and nothing about y, z."""
    F, eps = np.array([0.0, 0.0, 10.0]), 1e-3
    R = rotvec_matrix([eps, 0.0, 0.0])
    cmd = geometric_attitude(
        F[None],
        DroneStates(np.zeros((1, 3)), np.zeros((1, 3)), R[None], np.zeros((1, 3))),
        np.zeros(1),
        np.full(3, 0.01),
        2.0,
        0.25,
        BIG,
        np.full(3, BIG),
    )
    assert cmd.torque[0, 0] < 0
    np.testing.assert_allclose(cmd.torque[0], [-2.0 * np.sin(eps), 0, 0], atol=1e-15)


def _E(rpy):
    """ν̇ = E(ν) ω_body for ZYX angles, as printed in the brief."""
    r, p, _ = rpy
    sr, cr, tp, cp = np.sin(r), np.cos(r), np.tan(p), np.cos(p)
    return np.array([[1, sr * tp, cr * tp], [0, cr, -sr], [0, sr / cp, cr / cp]])


rpy_strategy = st.tuples(finite(-1.2, 1.2), finite(-1.2, 1.2), finite(-3.0, 3.0))


@HYP
@given(
    rpy=rpy_strategy,
    rate=vectors(3, 3.0),
    F=vectors(3, 20.0).filter(lambda f: f[2] > 1.0),
    yaw_d=finite(-3.0, 3.0),
)
def test_near_hover_torque_and_thrust_formula(rpy, rate, F, yaw_d):
    """ζ = J(−k_d ω + k_p E(ν)⁻¹(ν_d − ν)) with E from the brief (inverted by numpy), ν
    from scipy, ν_d solved here, yaw error wrapped to (−π, π]; τ = F_z / (R e3)_z."""
    R = Rotation.from_euler("ZYX", rpy[::-1]).as_matrix()
    J, kp, kd = np.array([0.01, 0.012, 0.02]), 20.0, 4.0
    cmd = near_hover_attitude(
        F[None],
        DroneStates(np.zeros((1, 3)), np.zeros((1, 3)), R[None], rate[None]),
        np.array([yaw_d]),
        J,
        kp,
        kd,
        BIG,
        np.full(3, BIG),
    )
    nu = Rotation.from_matrix(R).as_euler("ZYX")[::-1]
    err = _rpy_for_force(F, yaw_d) - nu
    err[2] = np.angle(np.exp(1j * err[2]))
    expected = J * (-kd * rate + kp * np.linalg.solve(_E(nu), err))
    np.testing.assert_allclose(cmd.torque[0], expected, atol=1e-9)
    np.testing.assert_allclose(cmd.thrust[0], F[2] / R[2, 2], rtol=1e-12)


def test_saturation_clips_thrust_and_torque():
    """Thrust is clipped to [0, max_thrust] and each torque component to ±max_torque:
    saturated commands equal np.clip of the unsaturated ones (both attitude laws)."""
    rng = np.random.default_rng(4)
    m = 5
    R = Rotation.random(m, random_state=5).as_matrix()
    F = rng.normal(size=(m, 3)) * 40.0
    F[:, 2] = np.abs(F[:, 2]) + 1.0
    F[0] = -30.0 * R[0, :, 2] + np.array([0, 0, 1e-3])  # opposite to body z: thrust < 0
    states = DroneStates(np.zeros((m, 3)), np.zeros((m, 3)), R, rng.normal(size=(m, 3)))
    yaw = rng.uniform(-3, 3, m)
    J = np.array([0.01, 0.012, 0.02])
    max_thrust, max_torque = 25.0, np.array([0.05, 0.08, 0.02])
    for law, gains_ in [(geometric_attitude, (2.0, 0.25)), (near_hover_attitude, (20.0, 4.0))]:
        free = law(F, states, yaw, J, *gains_, BIG, np.full(3, BIG))
        sat = law(F, states, yaw, J, *gains_, max_thrust, max_torque)
        np.testing.assert_array_equal(sat.thrust, np.clip(free.thrust, 0.0, max_thrust))
        np.testing.assert_array_equal(sat.torque, np.clip(free.torque, -max_torque, max_torque))
        assert (free.thrust > max_thrust).any() or law is near_hover_attitude
        assert (np.abs(free.torque) > max_torque).any()
    g = geometric_attitude(F, states, yaw, J, 2.0, 0.25, max_thrust, max_torque)
    assert g.thrust[0] == 0.0  # F points against body z: no negative thrust


# ------------------------------------------------------------------ Euler rates
@HYP
@given(rpy=rpy_strategy)
def test_euler_rate_inverse_inverts_E(rpy):
    """euler_rate_inverse(ν) @ E(ν) == I (E as printed in the brief), batched."""
    rpy = np.array(rpy)
    Einv = euler_rate_inverse(np.stack([rpy, 0.5 * rpy]))
    np.testing.assert_allclose(Einv[0] @ _E(rpy), np.eye(3), atol=1e-10)
    np.testing.assert_allclose(Einv[1] @ _E(0.5 * rpy), np.eye(3), atol=1e-10)


@HYP
@given(rpy=rpy_strategy, rpy_rate=vectors(3, 2.0))
def test_euler_rate_inverse_matches_finite_differences(rpy, rpy_rate):
    """ω_body = vee(Rᵀ Ṙ) along ν(t) = ν + t ν̇ (R from scipy, central FD, h = 1e-5:
    truncation ~h²|R'''| ≈ 1e-9, round-off ~1e-11) equals E(ν)⁻¹ ν̇."""
    rpy, h = np.array(rpy), 1e-5

    def R_of(s):
        return Rotation.from_euler("ZYX", (rpy + s * rpy_rate)[::-1]).as_matrix()

    W = R_of(0.0).T @ (R_of(h) - R_of(-h)) / (2 * h)
    omega_body = np.array([W[2, 1], W[0, 2], W[1, 0]])
    np.testing.assert_allclose(euler_rate_inverse(rpy[None])[0] @ rpy_rate, omega_body, atol=1e-7)
