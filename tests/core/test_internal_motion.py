"""Tests for rcdpr_env.core.internal_motion (paper eqs. 29–30, dots per docs/model.md §6).

Oracles: the payload rotation exp(t[ω]x) R0 from scipy (cables fixed in L), the
closed-form shrink/bloom trajectory tan(θ(t)/2) = tan(θ0/2) e^{−∫α} at fixed azimuth
(from dθ/dt = −α sin θ, which follows from ṅ = α(e3 − (n·e3)n)), finite differences
along that trajectory, and the spherical-coordinate tangent basis.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from rcdpr_env.core.internal_motion import fixed_in_payload_frame, rates_to_omega, shrink_bloom
from rcdpr_env.core.kinematics import cable_direction_rates, integrate_directions
from tests.core.core_testlib import HYP, fd5, finite, rotations, rotvec_matrix, spherical, vectors

E3 = np.array([0.0, 0.0, 1.0])

polars = st.integers(1, 12).flatmap(
    lambda m: st.tuples(
        hnp.arrays(np.float64, m, elements=finite(0.05, 1.5)),
        hnp.arrays(np.float64, m, elements=finite(-np.pi, np.pi)),
    )
)


# ------------------------------------------------------------------ fixed in the payload frame
@HYP
@given(nl=polars, omega=vectors(3, 2.0), omega_dot=vectors(3, 2.0))
def test_fixed_in_payload_frame_rates(nl, omega, omega_dot):
    """ω_ni = ω, ω̇_ni = ω̇ for every cable, so ṅ_i = ω × n_i and n̈_i = ω̇ × n_i + ω × ṅ_i
    (eq. 29, by np.cross)."""
    n = spherical(*nl)
    m = n.shape[0]
    w, wd = fixed_in_payload_frame(omega, omega_dot, m)
    assert w.shape == wd.shape == (m, 3)
    np.testing.assert_array_equal(w, np.tile(omega, (m, 1)))
    np.testing.assert_array_equal(wd, np.tile(omega_dot, (m, 1)))
    n_dot, n_ddot = cable_direction_rates(n, w, wd)
    nd_ref = np.cross(omega, n)
    np.testing.assert_allclose(n_dot, nd_ref, atol=1e-14)
    np.testing.assert_allclose(n_ddot, np.cross(omega_dot, n) + np.cross(omega, nd_ref), atol=1e-13)


@HYP
@given(
    R0=rotations(),
    omega=vectors(3, 2.0),
    nl=polars,
    dt=finite(1e-3, 0.02),
    steps=st.integers(1, 150),
)
def test_fixed_in_payload_frame_keeps_cables_fixed_in_L(R0, omega, nl, dt, steps):
    """Integrating n with integrate_directions and the fixed-in-L rates under a constant
    payload ω gives n(t) = R(t) n^L with R(t) = exp(t[ω]x) R0 (scipy): the cable
    directions in the payload frame, R(t)ᵀ n(t), stay n^L."""
    n_local = spherical(*nl)
    m = n_local.shape[0]
    n = n_local @ R0.T
    w, _ = fixed_in_payload_frame(omega, np.zeros(3), m)
    for _ in range(steps):
        n = integrate_directions(n, w, dt)
    R = rotvec_matrix(steps * dt * omega) @ R0
    # Exact for constant ω: only round-off, growing ~linearly with the step count.
    np.testing.assert_allclose(n, n_local @ R.T, atol=1e-13 * steps + 1e-13)
    np.testing.assert_allclose(n @ R, n_local, atol=1e-13 * steps + 1e-13)


# ------------------------------------------------------------------ shrink / bloom
@HYP
@given(nl=polars, alpha=finite(-2.0, 2.0), alpha_dot=finite(-2.0, 2.0), data=st.data())
def test_shrink_bloom_velocity_formula(nl, alpha, alpha_dot, data):
    """ω_ni = α(n_i × e3) gives ṅ_i = α(e3 − (n_i·e3) n_i) (docs/model.md §6), ω_ni ⊥ n_i, and
    ω̇_ni = α̇(n_i × e3) + α(ṅ_i × e3)."""
    n = spherical(*nl)
    n_dot_prev = data.draw(vectors(n.shape, 1.0))
    w, wd = shrink_bloom(n, n_dot_prev, alpha, alpha_dot)
    np.testing.assert_allclose(np.sum(w * n, axis=1), 0.0, atol=1e-14)
    n_dot, _ = cable_direction_rates(n, w, wd)
    np.testing.assert_allclose(n_dot, alpha * (E3 - (n @ E3)[:, None] * n), atol=1e-14)
    np.testing.assert_allclose(
        wd, alpha_dot * np.cross(n, E3) + alpha * np.cross(n_dot_prev, E3), atol=1e-14
    )


def _analytic(theta0, phi0, a0, a1, t):
    """Shrink/bloom trajectory with α(t) = a0 + a1 t: θ(t) = 2 atan(tan(θ0/2) e^{−A(t)}),
    A = a0 t + a1 t²/2, azimuth fixed; and ṅ(t) by the chain rule."""
    A = a0 * t + a1 * t**2 / 2
    theta = 2 * np.arctan(np.tan(theta0 / 2) * np.exp(-A))
    n = spherical(theta, phi0)
    theta_dot = -(a0 + a1 * t) * np.sin(theta)
    e_theta = np.stack(
        [np.cos(theta) * np.cos(phi0), np.cos(theta) * np.sin(phi0), -np.sin(theta)], axis=-1
    )
    return n, theta_dot[..., None] * e_theta


@HYP
@given(nl=polars, a0=finite(-1.5, 1.5), a1=finite(-1.5, 1.5), t=finite(-0.5, 0.5))
def test_shrink_bloom_along_analytic_trajectory(nl, a0, a1, t):
    """Along the closed-form trajectory: the ṅ from shrink_bloom's ω_n equals the FD of
    n(t); its ω̇_n equals the FD of ω_n(t) = α(t)(n(t) × e3); and n̈ from
    cable_direction_rates equals the FD of ṅ(t). Fourth-order FD, h = 1e-3: truncation
    ≲ 1e-12, round-off ≲ 1e-12, hence atol 1e-8."""
    theta0, phi0 = nl
    h = 1e-3

    def n_of(s):
        return _analytic(theta0, phi0, a0, a1, s)[0]

    def n_dot_of(s):
        return _analytic(theta0, phi0, a0, a1, s)[1]

    def omega_of(s):
        return shrink_bloom(n_of(s), n_dot_of(s), a0 + a1 * s, a1)[0]

    n, n_dot_ref = _analytic(theta0, phi0, a0, a1, t)
    w, wd = shrink_bloom(n, n_dot_ref, a0 + a1 * t, a1)
    n_dot, n_ddot = cable_direction_rates(n, w, wd)
    np.testing.assert_allclose(fd5(n_of, t, h), n_dot_ref, atol=1e-8)  # oracle self-check
    np.testing.assert_allclose(n_dot, n_dot_ref, atol=1e-12)
    np.testing.assert_allclose(wd, fd5(omega_of, t, h), atol=1e-8)
    np.testing.assert_allclose(n_ddot, fd5(n_dot_of, t, h), atol=1e-8)


@HYP
@given(nl=polars, alpha=finite(0.05, 2.0), dt=finite(1e-3, 0.05))
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_shrink_decreases_and_bloom_increases_polar_angle(sign, nl, alpha, dt):
    """One integrate_directions step with α > 0 lowers every polar angle (shrink), with
    α < 0 raises it (bloom); |n| stays 1 and the azimuth does not change."""
    polar, azimuth = nl
    n = spherical(polar, azimuth)
    w, _ = shrink_bloom(n, np.zeros_like(n), sign * alpha, 0.0)
    n1 = integrate_directions(n, w, dt)
    np.testing.assert_allclose(np.linalg.norm(n1, axis=1), 1.0, atol=1e-14)
    polar1 = np.arccos(np.clip(n1[:, 2], -1.0, 1.0))
    if sign > 0:
        assert np.all(polar1 < polar)
    else:
        assert np.all(polar1 > polar)
    az1 = np.arctan2(n1[:, 1], n1[:, 0])
    np.testing.assert_allclose(np.angle(np.exp(1j * (az1 - azimuth))), 0.0, atol=1e-12)


@pytest.mark.parametrize("alpha", [1.0, -0.5])
def test_shrink_bloom_integration_converges_to_closed_form(alpha):
    """Stepping n with integrate_directions (ω_n frozen over each step) converges to the
    closed-form θ(T) at first order: halving dt halves the error (ratio within 1.8–2.2),
    and the error at dt = 1e-3 is below 1e-3 rad."""
    polar, azimuth = np.array([0.2, 0.7, 1.2]), np.array([0.3, -2.0, 2.9])
    T = 1.0
    theta_T = _analytic(polar, azimuth, alpha, 0.0, T)[0]

    def error(dt):
        n = spherical(polar, azimuth)
        for _ in range(round(T / dt)):
            w, _ = shrink_bloom(n, np.zeros_like(n), alpha, 0.0)
            n = integrate_directions(n, w, dt)
        return np.abs(n - theta_T).max()

    e1, e2 = error(2e-3), error(1e-3)
    assert e2 < 1e-3
    assert 1.8 < e1 / e2 < 2.2


# ------------------------------------------------------------------ tangent rates
@HYP
@given(nl=polars, data=st.data())
def test_rates_to_omega(nl, data):
    """ω = rates_to_omega(n, r) is ⊥ n, |ω| = |ṅ|, and ω × n == r_u e_φ + r_v e_θ (the
    azimuth/elevation unit vectors of spherical coordinates)."""
    polar, azimuth = nl
    n = spherical(polar, azimuth)
    rates = data.draw(vectors((n.shape[0], 2), 3.0))
    e_phi = np.stack([-np.sin(azimuth), np.cos(azimuth), 0 * azimuth], axis=1)
    e_theta = np.stack(
        [np.cos(polar) * np.cos(azimuth), np.cos(polar) * np.sin(azimuth), -np.sin(polar)], axis=1
    )
    requested = rates[:, :1] * e_phi + rates[:, 1:] * e_theta
    w = rates_to_omega(n, rates)
    np.testing.assert_allclose(np.sum(w * n, axis=1), 0.0, atol=1e-13)
    np.testing.assert_allclose(np.cross(w, n), requested, atol=1e-12)
    np.testing.assert_allclose(
        np.linalg.norm(w, axis=1), np.linalg.norm(requested, axis=1), atol=1e-12
    )
