"""Tests for rcdpr_env.core.dynamics (paper Sec. IV, eqs. 15–22, signs per docs/model.md §8).

Oracles: Newton–Euler about the centre of mass written here, a MuJoCo free body with
an offset centre of mass and a full inertia, the kinetic energy ½ẋᵀB ẋ of a rigid body,
and a direct sum of the forces on each quadrotor.

Tolerance: accelerations are O(10) and come from solving a 6×6 system whose condition
number is at most ~1e4 here (mass 0.2–5 kg, box sides ≥ 5 cm, COM offset ≤ 0.52 m), so
round-off is ≲ 1e-11; ``RTOL = 1e-9`` (relative to the largest entry) as in the brief.
"""

from __future__ import annotations

import mujoco
import numpy as np
from hypothesis import assume, given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from scipy.spatial.transform import Rotation

from rcdpr_env.core.dynamics import (
    RigidBodyParams,
    payload_terms,
)
from tests.core.core_testlib import (
    GRAVITY,
    HYP,
    HYP_FEW,
    Body,
    bodies,
    finite,
    inverse_dynamics_wrench,
    newton_euler_acceleration,
    rotations,
    skew_oracle,
    up_directions,
    vectors,
)
from tests.core.oracles import payload_acceleration, quadrotor_acceleration

RTOL = 1e-9


def _params(body: Body) -> RigidBodyParams:
    return RigidBodyParams(body.mass, body.com_local, body.inertia_com)


def _close(a, b, rtol=RTOL):
    scale = max(1.0, np.abs(b).max())
    np.testing.assert_allclose(a, b, atol=rtol * scale, rtol=0)


@HYP
@given(body=bodies(), R=rotations(), omega=vectors(3, 3.0), wrench=vectors(6, 20.0))
def test_payload_acceleration_vs_newton_euler(body, R, omega, wrench):
    """payload_acceleration (eqs. 15–19, about O_L) == Newton–Euler about the COM,
    with the COM off the origin: m a_c = F + m g; J_w ω̇ + ω × J_w ω = τ_O − c × F;
    p̈_O = a_c − ω̇ × c − ω × (ω × c)."""
    got = payload_acceleration(_params(body), R, omega, wrench, GRAVITY)
    _close(got, newton_euler_acceleration(body, R, omega, wrench))


@HYP
@given(body=bodies(), R=rotations(), omega=vectors(3, 3.0), accel=vectors(6, 5.0))
def test_payload_terms_reproduce_inverse_dynamics(body, R, omega, accel):
    """B_L ẍ + C_L ẋ − g_L (eq. 15) equals the Newton–Euler wrench that produces ẍ."""
    B, bias, g_L = payload_terms(_params(body), R, omega, GRAVITY)
    _close(B @ accel + bias - g_L, inverse_dynamics_wrench(body, R, omega, accel))


def _mujoco_free_body(body: Body) -> mujoco.MjModel:
    c, J = body.com_local, body.inertia_com
    xml = f"""
    <mujoco>
      <option gravity="0 0 {-GRAVITY}"/>
      <worldbody>
        <body name="payload">
          <freejoint/>
          <inertial pos="{c[0]:.17g} {c[1]:.17g} {c[2]:.17g}" mass="{body.mass:.17g}"
            fullinertia="{J[0, 0]:.17g} {J[1, 1]:.17g} {J[2, 2]:.17g}
                         {J[0, 1]:.17g} {J[0, 2]:.17g} {J[1, 2]:.17g}"/>
        </body>
      </worldbody>
    </mujoco>"""
    return mujoco.MjModel.from_xml_string(xml)


def _inertial_frame_snapped(model: mujoco.MjModel, body: Body) -> bool:
    """Whether MuJoCo runs this body's inertial frame as the body frame although the
    given one differs from it (an offset COM, or principal axes off the body axes)."""
    same = mujoco.mjtSameFrame(int(model.body_sameframe[1]))
    rotated = bool(np.any(body.inertia_com != np.diag(np.diag(body.inertia_com))))
    offset = bool(np.any(body.com_local != 0.0))
    if same == mujoco.mjtSameFrame.mjSAMEFRAME_BODY:
        return rotated or offset
    return same == mujoco.mjtSameFrame.mjSAMEFRAME_BODYROT and rotated


@HYP_FEW
@given(
    body=bodies(),
    R=rotations(),
    p=vectors(3, 2.0),
    v=vectors(3, 2.0),
    omega=vectors(3, 3.0),
    wrench=vectors(6, 20.0),
)
def test_payload_acceleration_vs_mujoco_free_body(body, R, p, v, omega, wrench):
    """A MuJoCo free body with the same mass, offset COM (ipos) and full inertia, under
    the same wrench (applied at the COM via xfrc_applied: torque_c = τ_O − c × F) and
    state (qvel[3:6] is ω in the body frame) has the same qacc (linear: body origin in
    world; angular: body frame, rotated here by R). MuJoCo's compiler marks an inertial
    frame within its same-frame tolerance of the body frame (``body_sameframe``) and then
    uses the body frame itself at run time, so the oracle holds only where nothing was
    snapped: an offset of 6.6e-9 m was compiled to 0, and principal axes 2.9e-8 rad off
    the body axes were taken as the body axes."""
    model = _mujoco_free_body(body)
    assume(not _inertial_frame_snapped(model, body))
    data = mujoco.MjData(model)
    x, y, z, w = Rotation.from_matrix(R).as_quat()
    data.qpos[:3] = p
    data.qpos[3:7] = [w, x, y, z]
    data.qvel[:3] = v
    data.qvel[3:6] = R.T @ omega
    c = R @ body.com_local
    F, tau_O = wrench[:3], wrench[3:]
    data.xfrc_applied[1, :3] = F
    data.xfrc_applied[1, 3:] = tau_O - np.cross(c, F)
    mujoco.mj_forward(model, data)
    np.testing.assert_allclose(data.xipos[1], p + c, atol=1e-12)  # the COM convention
    mj_acc = np.concatenate([data.qacc[:3], R @ data.qacc[3:6]])
    got = payload_acceleration(_params(body), R, omega, wrench, GRAVITY)
    _close(got, mj_acc)


@HYP
@given(body=bodies(), R=rotations(), twist=vectors(6, 3.0))
def test_mass_matrix_is_spd_and_gives_kinetic_energy(body, R, twist):
    """B_L is symmetric positive definite and ½ẋᵀB_L ẋ == ½m|ṗ + ω × c|² + ½ωᵀJ_w ω
    (kinetic energy of a rigid body, König's theorem)."""
    B, _, _ = payload_terms(_params(body), R, twist[3:], GRAVITY)
    np.testing.assert_allclose(B, B.T, atol=1e-14)
    assert np.linalg.eigvalsh(B).min() > 0.0
    c = R @ body.com_local
    v_c = twist[:3] + np.cross(twist[3:], c)
    J_w = R @ body.inertia_com @ R.T
    energy = 0.5 * body.mass * v_c @ v_c + 0.5 * twist[3:] @ J_w @ twist[3:]
    assert np.isclose(0.5 * twist @ B @ twist, energy, rtol=1e-12, atol=1e-14)


@HYP
@given(body=bodies(), R=rotations())
def test_gravity_term_is_weight_wrench_about_origin(body, R):
    """g_L (eq. 18) == (m g_vec, c × m g_vec): the weight and its moment about O_L;
    B_L blocks follow eq. (16) with [c]x built from np.cross."""
    B, _, g_L = payload_terms(_params(body), R, np.zeros(3), GRAVITY)
    c = R @ body.com_local
    weight = body.mass * np.array([0.0, 0.0, -GRAVITY])
    np.testing.assert_allclose(g_L, np.r_[weight, np.cross(c, weight)], atol=1e-12)
    C = skew_oracle(c)
    np.testing.assert_allclose(B[:3, :3], body.mass * np.eye(3), atol=1e-14)
    np.testing.assert_allclose(B[3:, :3], body.mass * C, atol=1e-14)
    np.testing.assert_allclose(B[:3, 3:], body.mass * C.T, atol=1e-14)


@HYP
@given(
    m=st.integers(1, 8),
    data=st.data(),
)
def test_quadrotor_acceleration_force_balance(m, data):
    """ä_i == (τ_i R_i e3 − t_i n_i − m_i g e3)/m_i (eq. 20, z up) by a per-drone loop."""
    mass = data.draw(hnp.arrays(np.float64, m, elements=finite(0.3, 3.0)))
    thrust = data.draw(hnp.arrays(np.float64, m, elements=finite(0.0, 50.0)))
    tension = data.draw(hnp.arrays(np.float64, m, elements=finite(0.0, 10.0)))
    n = data.draw(up_directions(m))
    R = np.array([data.draw(rotations()) for _ in range(m)])
    got = quadrotor_acceleration(mass, thrust, R, tension, n, GRAVITY)
    for i in range(m):
        force = thrust[i] * R[i] @ np.array([0, 0, 1.0]) - tension[i] * n[i]
        force = force - mass[i] * GRAVITY * np.array([0, 0, 1.0])
        np.testing.assert_allclose(got[i], force / mass[i], atol=1e-12)
