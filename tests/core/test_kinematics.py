"""Tests for rcdpr_env.core.kinematics (paper Sec. III, with the erratum of docs/model.md §8).

Oracles: explicit loops with np.cross and the paper's block matrices built here,
Lemma 1 and Proposition 1 as identities, and central finite differences of anchor
positions defined directly as χ(t) = p(t) + R(t) b^L + ρ n(t) along analytic motions.

Tolerances: algebraic identities on O(1) data (|b| ≤ 0.9, ρ ≤ 2, rates ≤ 3.5) hold to
round-off, ~1e-14; ``ATOL = 1e-11`` leaves margin for sums over 3m entries.
"""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from rcdpr_env.core.kinematics import (
    anchor_kinematics,
    attachment_jacobian,
    attachment_kinematics,
    block_diagonal,
    cable_direction_rates,
    cable_directions,
    integrate_directions,
    null_space_jacobian,
    wrench_matrix,
)
from tests.core.core_testlib import (
    HYP,
    J_xi_oracle,
    block_N,
    configurations,
    fd5,
    finite,
    rotations,
    rotvec_matrix,
    up_directions,
    vectors,
)
from tests.core.oracles import proposition1

ATOL = 1e-11


def _state(cfg):
    """Core pipeline: attachments → cable rates → anchors, for a Config."""
    att = attachment_kinematics(cfg.position, cfg.rotation, cfg.twist, cfg.accel, cfg.attach_local)
    n_dot, n_ddot = cable_direction_rates(cfg.n, cfg.omega_n, cfg.omega_n_dot)
    anc = anchor_kinematics(att, cfg.n, n_dot, n_ddot, cfg.lengths)
    return att, n_dot, n_ddot, anc


# ------------------------------------------------------------------ definitions
@HYP
@given(cfg=configurations())
def test_attachment_and_anchor_kinematics_vs_loop(cfg):
    """ξ, ξ̇, ξ̈ (centripetal term included) and ṅ, n̈, χ, χ̇, χ̈ vs a per-cable
    np.cross loop; |a_i − ξ_i| == ρ_i."""
    att, n_dot, n_ddot, anc = _state(cfg)
    v, w = cfg.twist[:3], cfg.twist[3:]
    a, wd = cfg.accel[:3], cfg.accel[3:]
    for i in range(cfg.m):
        b = cfg.rotation @ cfg.attach_local[i]
        xi = cfg.position + b
        xi_d = v + np.cross(w, b)
        xi_dd = a + np.cross(wd, b) + np.cross(w, np.cross(w, b))
        nd = np.cross(cfg.omega_n[i], cfg.n[i])
        ndd = np.cross(cfg.omega_n_dot[i], cfg.n[i]) + np.cross(cfg.omega_n[i], nd)
        rho = cfg.lengths[i]
        for got, ref in [
            (att.position[i], xi),
            (att.velocity[i], xi_d),
            (att.acceleration[i], xi_dd),
            (n_dot[i], nd),
            (n_ddot[i], ndd),
            (anc.position[i], xi + rho * cfg.n[i]),
            (anc.velocity[i], xi_d + rho * nd),
            (anc.acceleration[i], xi_dd + rho * ndd),
        ]:
            np.testing.assert_allclose(got, ref, atol=ATOL)
    np.testing.assert_allclose(
        np.linalg.norm(anc.position - att.position, axis=1), cfg.lengths, atol=ATOL
    )


@HYP
@given(cfg=configurations())
def test_cable_directions_recovers_n_and_rho(cfg):
    """cable_directions(anchors, attachments) returns the unit n_i and the lengths ρ_i."""
    att, _, _, anc = _state(cfg)
    n, rho = cable_directions(anc.position, att.position)
    np.testing.assert_allclose(n, cfg.n, atol=ATOL)
    np.testing.assert_allclose(rho, cfg.lengths, atol=ATOL)


# ------------------------------------------------------------------ matrices (eqs. 3, 12, 13)
@HYP
@given(cfg=configurations())
def test_wrench_matrix_rows_and_eq12(cfg):
    """Row i of J_R is [n_iᵀ, (b_i × n_i)ᵀ]; J_R == Nᵀ J_ξ (eq. 12) with N, J_ξ built by
    loops here; block_diagonal/attachment_jacobian equal those loops."""
    b = cfg.b
    J = wrench_matrix(cfg.n, b)
    assert J.shape == (cfg.m, 6)
    for i in range(cfg.m):
        np.testing.assert_allclose(J[i, :3], cfg.n[i], atol=ATOL)
        np.testing.assert_allclose(J[i, 3:], np.cross(b[i], cfg.n[i]), atol=ATOL)
    N, Jxi = block_N(cfg.n), J_xi_oracle(b)
    np.testing.assert_array_equal(block_diagonal(cfg.n), N)
    np.testing.assert_allclose(attachment_jacobian(b), Jxi, atol=ATOL)
    np.testing.assert_allclose(J, N.T @ Jxi, atol=ATOL)


@HYP
@given(cfg=configurations(), t=st.data())
def test_wrench_is_sum_of_cable_forces_and_moments(cfg, t):
    """J_Rᵀ t == (Σ t_i n_i, Σ b_i × (t_i n_i)): forces and moments about O_L by a loop."""
    tensions = t.draw(hnp.arrays(np.float64, cfg.m, elements=finite(0.0, 10.0)))
    b = cfg.b
    force = np.zeros(3)
    moment = np.zeros(3)
    for i in range(cfg.m):
        f_i = tensions[i] * cfg.n[i]
        force += f_i
        moment += np.cross(b[i], f_i)
    np.testing.assert_allclose(
        wrench_matrix(cfg.n, b).T @ tensions, np.r_[force, moment], atol=1e-10
    )


@HYP
@given(cfg=configurations())
def test_attachment_jacobian_and_JK(cfg):
    """J_ξ ẋ == stacked ξ̇_i = ṗ + ω × b_i; J_K ẋ == (I − NNᵀ) ξ̇ (eq. 13), and
    J_K == (I − NNᵀ) J_ξ with the matrices built here."""
    b = cfg.b
    xi_dot = np.concatenate([cfg.twist[:3] + np.cross(cfg.omega, bi) for bi in b])
    N = block_N(cfg.n)
    P_null = np.eye(3 * cfg.m) - N @ N.T
    np.testing.assert_allclose(attachment_jacobian(b) @ cfg.twist, xi_dot, atol=ATOL)
    np.testing.assert_allclose(
        null_space_jacobian(cfg.n, b) @ cfg.twist, P_null @ xi_dot, atol=ATOL
    )
    np.testing.assert_allclose(null_space_jacobian(cfg.n, b), P_null @ J_xi_oracle(b), atol=ATOL)


# ------------------------------------------------------------------ Lemma 1, Proposition 1
@HYP
@given(cfg=configurations())
def test_lemma1(cfg):
    """Eq. (6): Nᵀ Ṅ ρ = 0;  eq. (7): Nᵀ N̈ ρ = Ṅᵀ (ξ̇ − χ̇), with the core's rates and anchors."""
    att, n_dot, n_ddot, anc = _state(cfg)
    N, Nd, Ndd = block_N(cfg.n), block_N(n_dot), block_N(n_ddot)
    xi_d, chi_d = att.velocity.reshape(-1), anc.velocity.reshape(-1)
    np.testing.assert_allclose(N.T @ Nd @ cfg.lengths, 0.0, atol=ATOL)
    np.testing.assert_allclose(N.T @ Ndd @ cfg.lengths, Nd.T @ (xi_d - chi_d), atol=ATOL)
    # N Ṅᵀ(ξ̇ − χ̇) is the centripetal pull −ρ_i |ṅ_i|² n_i (docs/model.md §3).
    pull = -(cfg.lengths * np.sum(n_dot**2, axis=1))[:, None] * cfg.n
    np.testing.assert_allclose(N @ Nd.T @ (xi_d - chi_d), pull.reshape(-1), atol=ATOL)


@HYP
@given(cfg=configurations())
def test_proposition1_decomposition(cfg):
    """Eqs. (8)–(11) with the restored term: range + null parts sum to χ̇, χ̈ of
    anchor_kinematics; range parts lie in R(N) ((I − NNᵀ)·x = 0), null parts in K(N)
    (Nᵀ·x = 0)."""
    att, n_dot, n_ddot, anc = _state(cfg)
    d = proposition1(
        cfg.n, n_dot, n_ddot, cfg.b, cfg.lengths, cfg.twist, cfg.accel, att.velocity, anc.velocity
    )
    N = block_N(cfg.n)
    P_null = np.eye(3 * cfg.m) - N @ N.T
    np.testing.assert_allclose(
        d.velocity_range + d.velocity_null, anc.velocity.reshape(-1), atol=ATOL
    )
    np.testing.assert_allclose(
        d.acceleration_range + d.acceleration_null, anc.acceleration.reshape(-1), atol=ATOL
    )
    for x in (d.velocity_range, d.acceleration_range):
        np.testing.assert_allclose(P_null @ x, 0.0, atol=ATOL)
    for x in (d.velocity_null, d.acceleration_null):
        np.testing.assert_allclose(N.T @ x, 0.0, atol=ATOL)


@HYP
@given(cfg=configurations())
def test_printed_eq9_misses_centripetal_term(cfg):
    """Erratum: the printed (9), N J_R ẍ + N Ṅᵀ(ξ̇ − χ̇), differs from the true
    NNᵀχ̈ by exactly NNᵀc, c_i = ω × (ω × b_i), which is bounded by |ω|²|b_i|."""
    att, n_dot, _, anc = _state(cfg)
    b = cfg.b
    N, Nd = block_N(cfg.n), block_N(n_dot)
    J_R = N.T @ J_xi_oracle(b)
    printed = N @ J_R @ cfg.accel + N @ Nd.T @ (att.velocity - anc.velocity).reshape(-1)
    true_range = N @ N.T @ anc.acceleration.reshape(-1)
    c = np.concatenate([np.cross(cfg.omega, np.cross(cfg.omega, bi)) for bi in b])
    np.testing.assert_allclose(true_range - printed, N @ N.T @ c, atol=ATOL)
    gap = np.linalg.norm((true_range - printed).reshape(-1, 3), axis=1)
    assert np.all(gap <= np.dot(cfg.omega, cfg.omega) * np.linalg.norm(b, axis=1) + ATOL)


def test_printed_eq9_is_wrong_when_omega_nonzero():
    """Concrete case: b = (0.5, 0, 0), ω = 2 e3, n = (1, 0, 1)/√2, payload otherwise at
    rest, cable fixed (ω_n = 0). c = −|ω|² b = (−2, 0, 0), so the range-space anchor
    acceleration is nᵀc = −√2 along n; the printed (9) gives 0, proposition1 gives it."""
    n = np.array([[1.0, 0.0, 1.0]]) / np.sqrt(2.0)
    b_local = np.array([[0.5, 0.0, 0.0]])
    twist, accel = np.array([0, 0, 0, 0, 0, 2.0]), np.zeros(6)
    att = attachment_kinematics(np.zeros(3), np.eye(3), twist, accel, b_local)
    zero = np.zeros((1, 3))
    n_dot, n_ddot = cable_direction_rates(n, zero, zero)
    anc = anchor_kinematics(att, n, n_dot, n_ddot, np.array([1.0]))
    d = proposition1(
        n, n_dot, n_ddot, b_local, np.array([1.0]), twist, accel, att.velocity, anc.velocity
    )
    expected = -np.sqrt(2.0) * n[0]
    np.testing.assert_allclose(d.acceleration_range, expected, atol=1e-14)
    printed = block_N(n) @ (block_N(n).T @ J_xi_oracle(b_local)) @ accel  # Ṅ = 0 here
    assert np.linalg.norm(printed - expected) > 1.0  # the printed (9) is off by √2


# ------------------------------------------------------------------ finite differences
@st.composite
def motions(draw):
    """An analytic payload + cable motion with known derivatives at every t:
    p(t) cubic; R(t) = exp(t w1) exp(t w2) R0, so ω = w1 + exp(t w1) w2 and
    ω̇ = w1 × exp(t w1) w2 (world frame); likewise n_i(t) = exp(t u_i) exp(t v_i) n_i0
    with ω_ni = u_i + exp(t u_i) v_i, ω̇_ni = u_i × exp(t u_i) v_i."""
    m = draw(st.integers(3, 16))
    return dict(
        m=m,
        p=[draw(vectors(3, 1.0)) for _ in range(4)],
        w1=draw(vectors(3, 1.5)),
        w2=draw(vectors(3, 1.5)),
        R0=draw(rotations()),
        u=draw(vectors((m, 3), 1.5)),
        v=draw(vectors((m, 3), 1.5)),
        n0=draw(up_directions(m)),
        b_local=draw(vectors((m, 3), 0.5)),
        rho=draw(hnp.arrays(np.float64, m, elements=finite(0.3, 2.0))),
        t=draw(finite(-0.5, 0.5)),
    )


def _payload(mo, t):
    p0, v0, a0, j0 = mo["p"]
    p = p0 + v0 * t + a0 * t**2 / 2 + j0 * t**3 / 6
    pd = v0 + a0 * t + j0 * t**2 / 2
    pdd = a0 + j0 * t
    E1 = rotvec_matrix(t * mo["w1"])
    R = E1 @ rotvec_matrix(t * mo["w2"]) @ mo["R0"]
    omega = mo["w1"] + E1 @ mo["w2"]
    omega_dot = np.cross(mo["w1"], E1 @ mo["w2"])
    return p, R, np.r_[pd, omega], np.r_[pdd, omega_dot]


def _cables(mo, t):
    n, wn, wnd = [], [], []
    for u, v, n0 in zip(mo["u"], mo["v"], mo["n0"], strict=True):
        Eu = rotvec_matrix(t * u)
        n.append(Eu @ rotvec_matrix(t * v) @ n0)
        wn.append(u + Eu @ v)
        wnd.append(np.cross(u, Eu @ v))
    return np.array(n), np.array(wn), np.array(wnd)


def _core_anchors(mo, t):
    p, R, twist, accel = _payload(mo, t)
    n, wn, wnd = _cables(mo, t)
    att = attachment_kinematics(p, R, twist, accel, mo["b_local"])
    n_dot, n_ddot = cable_direction_rates(n, wn, wnd)
    return anchor_kinematics(att, n, n_dot, n_ddot, mo["rho"]), n_dot


# Fourth-order FD with h = 1e-3: truncation h⁴/30·|f⁽⁵⁾| ≲ 3e-14 · (3.5⁵ · 2) ≈ 3e-11,
# round-off ≈ 1.5 · 2e-16 · 5 / 1e-3 ≈ 2e-12. atol 1e-8 keeps a wide margin.
H_FD, FD_ATOL = 1e-3, 1e-8


@HYP
@given(mo=motions())
def test_anchor_rates_match_finite_differences(mo):
    """χ(t) = p + R b^L + ρ n by definition; its FD equals the core's χ̇ and the FD of
    the core's χ̇ equals its χ̈ (attachment_kinematics + cable_direction_rates +
    anchor_kinematics). The motion's own ω(t) is checked against FD of R(t) first."""
    t = mo["t"]

    def R_of(s):
        return _payload(mo, s)[1]

    _, R, twist, _ = _payload(mo, t)
    omega_fd = fd5(R_of, t, H_FD) @ R.T
    np.testing.assert_allclose(omega_fd, -omega_fd.T, atol=FD_ATOL)
    np.testing.assert_allclose(
        [omega_fd[2, 1], omega_fd[0, 2], omega_fd[1, 0]], twist[3:], atol=FD_ATOL
    )

    def chi_def(s):
        p, R, _, _ = _payload(mo, s)
        n, _, _ = _cables(mo, s)
        return p + mo["b_local"] @ R.T + mo["rho"][:, None] * n

    anc, n_dot = _core_anchors(mo, t)
    np.testing.assert_allclose(anc.position, chi_def(t), atol=ATOL)
    np.testing.assert_allclose(fd5(lambda s: _cables(mo, s)[0], t, H_FD), n_dot, atol=FD_ATOL)
    np.testing.assert_allclose(fd5(chi_def, t, H_FD), anc.velocity, atol=FD_ATOL)
    np.testing.assert_allclose(
        fd5(lambda s: _core_anchors(mo, s)[0].velocity, t, H_FD), anc.acceleration, atol=FD_ATOL
    )


# ------------------------------------------------------------------ forward kinematics
@HYP
@given(
    n=up_directions(6),
    omega=vectors((6, 3), 3.0),
    dt=finite(1e-3, 0.05),
    steps=st.integers(1, 200),
)
def test_integrate_directions_constant_rate_is_exact(n, omega, dt, steps):
    """For constant ω_n, repeated steps stay unit and equal the analytic rotation
    exp(steps·dt·[ω_n]x) n (scipy); round-off grows ~linearly with the step count."""
    x = n.copy()
    for _ in range(steps):
        x = integrate_directions(x, omega, dt)
    np.testing.assert_allclose(np.linalg.norm(x, axis=1), 1.0, atol=1e-13)
    ref = np.array([rotvec_matrix(steps * dt * w) @ ni for w, ni in zip(omega, n, strict=True)])
    np.testing.assert_allclose(x, ref, atol=1e-13 * steps + 1e-13)


@HYP
@given(n=up_directions(5), omega=vectors((5, 3), 3.0))
def test_integrate_directions_first_order(n, omega):
    """One step differs from n + dt ω×n by the second-order term ½ dt² ω×(ω×n) and
    higher, so the gap is ≤ ½|ω|²dt² (+ |ω|³dt³/6 and round-off)."""
    for dt in (1e-2, 1e-3, 1e-4):
        gap = np.linalg.norm(
            integrate_directions(n, omega, dt) - (n + dt * np.cross(omega, n)), axis=1
        )
        w = np.linalg.norm(omega, axis=1)
        assert np.all(gap <= 0.5 * w**2 * dt**2 + w**3 * dt**3 / 6 + 1e-15)
        second = 0.5 * dt**2 * np.cross(omega, np.cross(omega, n))
        gap2 = integrate_directions(n, omega, dt) - (n + dt * np.cross(omega, n) + second)
        assert np.all(np.linalg.norm(gap2, axis=1) <= w**3 * dt**3 / 6 + 1e-15)
