"""Tests for rcdpr_env.core.geometry against numpy/scipy oracles.

Tolerances: the functions are a handful of flops on O(1) numbers, so a correct
implementation is accurate to a few ulps (~1e-15). ``1e-12`` leaves three orders of
margin for round-off while any wrong sign, index or factor shows up at O(1e-2) or more.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from scipy.spatial.transform import Rotation

from rcdpr_env.core.geometry import (
    cross,
    exp_so3,
    log_so3,
    normalize,
    quat_to_rotation,
    rotation_error,
    rotation_from_rpy,
    rotation_to_quat,
    segment_distances,
    skew,
    tangent_basis,
    vee,
)
from tests.core.core_testlib import HYP, finite, rotations, spherical, vectors

TOL = 1e-12


def _scipy_quat_wxyz(R: np.ndarray) -> np.ndarray:
    x, y, z, w = Rotation.from_matrix(R).as_quat()
    return np.array([w, x, y, z])


def _axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    return axis / np.linalg.norm(axis) * angle


# ------------------------------------------------------------------ skew / vee / cross
@HYP
@given(a=vectors(3, 10.0), b=vectors(3, 10.0))
def test_skew_times_vector_is_numpy_cross(a, b):
    """skew(a) @ b == np.cross(a, b); skew(a) is antisymmetric; vee inverts skew."""
    np.testing.assert_allclose(skew(a) @ b, np.cross(a, b), atol=TOL * 100)
    np.testing.assert_array_equal(skew(a), -skew(a).T)
    np.testing.assert_allclose(vee(skew(a)), a, atol=0, rtol=0)  # exact: (x + x)/2


@HYP
@given(S=vectors((3, 3), 5.0))
def test_vee_takes_skew_part_and_skew_inverts_it(S):
    """vee(S) == vee of the antisymmetric part of S; skew(vee(K)) == K for K skew."""
    K = 0.5 * (S - S.T)
    np.testing.assert_allclose(vee(S), np.array([K[2, 1], K[0, 2], K[1, 0]]), atol=TOL)
    np.testing.assert_allclose(skew(vee(K)), K, atol=TOL)


@HYP
@given(m=st.integers(1, 8), data=st.data())
def test_batched_skew_and_cross_match_numpy(m, data):
    """Batched skew/cross over (m, 3) rows agree with np.cross row by row."""
    a = data.draw(vectors((m, 3), 3.0))
    b = data.draw(vectors((m, 3), 3.0))
    np.testing.assert_allclose(cross(a, b), np.cross(a, b), atol=TOL * 10)
    np.testing.assert_allclose(np.einsum("mij,mj->mi", skew(a), b), np.cross(a, b), atol=TOL * 10)


@HYP
@given(v=vectors((5, 3), 10.0).filter(lambda v: np.all(np.linalg.norm(v, axis=1) > 1e-3)))
def test_normalize_gives_parallel_unit_rows(v):
    """normalize: unit rows, parallel (zero cross product) and same sense as the input."""
    u = normalize(v)
    np.testing.assert_allclose(np.linalg.norm(u, axis=1), 1.0, atol=TOL)
    np.testing.assert_allclose(np.cross(u, v), 0.0, atol=TOL * 100)
    assert np.all(np.sum(u * v, axis=1) > 0)


# ------------------------------------------------------------------ exp / log
@HYP
@given(phi=vectors(3, 1.8).filter(lambda p: np.linalg.norm(p) < np.pi - 1e-2))
def test_exp_so3_matches_scipy_expm(phi):
    """exp_so3(φ) == scipy.linalg.expm(skew(φ)) and is a proper rotation."""
    R = exp_so3(phi)
    np.testing.assert_allclose(R, scipy.linalg.expm(skew(phi)), atol=TOL)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=TOL)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=TOL)


@pytest.mark.parametrize("scale", [0.0, 1e-14, 1e-10, 1e-9, 1e-8, 2e-8, 1e-6, 1e-4])
def test_exp_so3_near_zero_matches_scipy(scale, rng):
    """Small angles on both sides of the 1e-8 series switch: exp_so3 vs scipy from_rotvec."""
    for _ in range(10):
        phi = scale * normalize(rng.normal(size=3))
        np.testing.assert_allclose(exp_so3(phi), Rotation.from_rotvec(phi).as_matrix(), atol=TOL)


def test_exp_so3_batched_equals_individual(rng):
    """A (m, 3) batch gives the same matrices as m single calls (scipy as oracle)."""
    phi = rng.normal(size=(7, 3))
    phi[0] = 0.0
    phi[1] *= 1e-9
    np.testing.assert_allclose(exp_so3(phi), Rotation.from_rotvec(phi).as_matrix(), atol=TOL)


@HYP
@given(axis=vectors(3).filter(lambda a: np.linalg.norm(a) > 0.1), angle=finite(0.0, np.pi - 1e-9))
def test_log_so3_inverts_exp(axis, angle):
    """log(exp(φ)) == φ for 0 ≤ |φ| ≤ π − 1e-9, and log agrees with scipy as_rotvec.

    Tolerance 1e-10: an accurate log is good to ~eps/(π − |φ|) where it divides by
    sin θ (≤ 2e-13 just outside its near-π branch) and to ~1e-15 elsewhere.
    """
    phi = _axis_angle(axis, angle)
    R = Rotation.from_rotvec(phi).as_matrix()
    np.testing.assert_allclose(log_so3(R), phi, atol=1e-10)
    np.testing.assert_allclose(log_so3(R), Rotation.from_matrix(R).as_rotvec(), atol=1e-10)


@pytest.mark.parametrize("angle", [0.0, 1e-12, 5e-9, 1e-8, 3e-8, 1e-6, 1e-4, 1e-2])
def test_log_so3_near_zero(angle, rng):
    """Near the identity (on both sides of the 1e-8 switch to the series) log(exp(φ)) == φ
    to relative 1e-8."""
    for _ in range(10):
        phi = _axis_angle(rng.normal(size=3), angle)
        R = Rotation.from_rotvec(phi).as_matrix()
        np.testing.assert_allclose(log_so3(R), phi, atol=1e-8 * angle + 1e-15)


@pytest.mark.parametrize(
    "axis", [(1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 1, 0), (0, -1, 1), (1, 0, -1)]
)
def test_log_so3_exact_half_turns(axis):
    """Exactly representable half turns R = 2aaᵀ − I: |log R| = π, exp(log R) == R,
    and log R = ±π a (the sign of a half turn is arbitrary)."""
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    R = np.round(2.0 * np.outer(a, a) - np.eye(3))  # entries are exactly 0, ±1
    phi = log_so3(R)
    assert np.linalg.norm(phi) == pytest.approx(np.pi, abs=TOL)
    np.testing.assert_allclose(exp_so3(phi), R, atol=TOL)
    assert min(np.abs(phi - np.pi * a).max(), np.abs(phi + np.pi * a).max()) < TOL


def test_log_so3_round_trip_near_pi():
    """exp(log R) == R to 1e-12 for generic rotations within 1e-3 of a half turn, and
    log R == φ (up to the arbitrary sign of an exact half turn, δ = 0).

    The round trip is well conditioned (any φ with exp φ = R passes), so an accurate
    log (θ = atan2(|vee R|, (tr R − 1)/2), axis from the symmetric part) meets 1e-12.
    Regression: the arccos-based log was off by 1e-8 … 7e-4 here.
    """
    rng = np.random.default_rng(7)
    worst = 0.0
    for delta in [0.0, 1e-9, 1e-7, 9e-7, 1.1e-6, 1e-5, 1e-4, 1e-3]:
        for _ in range(20):
            phi = _axis_angle(rng.normal(size=3), np.pi - delta)
            R = Rotation.from_rotvec(phi).as_matrix()
            out = log_so3(R)
            assert np.linalg.norm(out) <= np.pi + 1e-12
            worst = max(worst, np.abs(exp_so3(out) - R).max())
            gap = np.abs(out - phi).max()
            if delta == 0.0:
                gap = min(gap, np.abs(out + phi).max())
            assert gap < 1e-10, (delta, gap)
    assert worst < 1e-12, worst


@HYP
@given(Rd=rotations(), R=rotations())
def test_rotation_error_rotates_R_onto_Rd(Rd, R):
    """rotation_error(R_d, R) = e with exp([e]x) R == R_d, and e == scipy rotvec(R_d Rᵀ)."""
    rel = Rd @ R.T
    angle = np.linalg.norm(Rotation.from_matrix(rel).as_rotvec())
    e = rotation_error(Rd, R)
    np.testing.assert_allclose(scipy.linalg.expm(skew(e)) @ R, Rd, atol=1e-10)
    if angle < np.pi - 1e-6:  # at a half turn the sign of the rotation vector is arbitrary
        np.testing.assert_allclose(e, Rotation.from_matrix(rel).as_rotvec(), atol=1e-9)


# ------------------------------------------------------------------ quaternions
@HYP
@given(q=vectors(4).filter(lambda q: np.linalg.norm(q) > 0.2))
def test_quat_to_rotation_matches_scipy(q):
    """quat_to_rotation((w,x,y,z)) == scipy from_quat((x,y,z,w)), for unnormalised q too."""
    w, x, y, z = q
    np.testing.assert_allclose(
        quat_to_rotation(q), Rotation.from_quat([x, y, z, w]).as_matrix(), atol=TOL
    )


@HYP
@given(R=rotations())
def test_rotation_to_quat_matches_scipy_and_round_trips(R):
    """rotation_to_quat(R) is a unit (w,x,y,z) with w ≥ 0 equal (up to the sign
    ambiguity at w = 0) to scipy's, and quat_to_rotation inverts it."""
    q = rotation_to_quat(R)
    ref = _scipy_quat_wxyz(R)
    assert np.linalg.norm(q) == pytest.approx(1.0, abs=TOL)
    assert q[0] >= 0.0
    assert min(np.abs(q - ref).max(), np.abs(q + ref).max()) < 1e-10
    np.testing.assert_allclose(quat_to_rotation(q), R, atol=1e-10)


@pytest.mark.parametrize(
    "rotvec",
    [
        (0.3, -0.2, 0.1),  # trace > 0 branch
        (3.0, 0.1, -0.2),  # largest diagonal entry x
        (0.1, 3.0, 0.2),  # largest diagonal entry y
        (-0.2, 0.1, 3.0),  # largest diagonal entry z
        (np.pi, 0.0, 0.0),  # w = 0 exactly
        (0.0, 0.0, np.pi),
    ],
)
def test_rotation_to_quat_all_shepperd_branches(rotvec):
    """Every branch of Shepperd's method reproduces the rotation (quat -> R -> quat)."""
    R = Rotation.from_rotvec(rotvec).as_matrix()
    q = rotation_to_quat(R)
    np.testing.assert_allclose(quat_to_rotation(q), R, atol=TOL)
    ref = _scipy_quat_wxyz(R)
    assert min(np.abs(q - ref).max(), np.abs(q + ref).max()) < TOL


# ------------------------------------------------------------------ roll-pitch-yaw
rpy_angles = st.tuples(finite(-np.pi, np.pi), finite(-1.5, 1.5), finite(-np.pi, np.pi))


@HYP
@given(rpy=rpy_angles)
def test_rotation_from_rpy_matches_scipy_zyx(rpy):
    """rotation_from_rpy((φ, θ, ψ)) == scipy from_euler('ZYX', [ψ, θ, φ]) = Rz Ry Rx."""
    r, p, y = rpy
    ref = Rotation.from_euler("ZYX", [y, p, r]).as_matrix()
    np.testing.assert_allclose(rotation_from_rpy(np.array(rpy)), ref, atol=TOL)


# ------------------------------------------------------------------ tangent basis
@HYP
@given(
    polar=hnp.arrays(np.float64, 6, elements=finite(1e-3, np.pi - 1e-3)),
    azimuth=hnp.arrays(np.float64, 6, elements=finite(-np.pi, np.pi)),
)
def test_tangent_basis_is_azimuth_elevation_frame(polar, azimuth):
    """(u, v) orthonormal and ⊥ n; u == e_φ = (−sin φ, cos φ, 0) (horizontal) and
    v == e_θ = (cos θ cos φ, cos θ sin φ, −sin θ) (spherical-coordinate oracle)."""
    n = spherical(polar, azimuth)
    u, v = tangent_basis(n)
    for a, b in [(u, u), (v, v)]:
        np.testing.assert_allclose(np.sum(a * b, axis=1), 1.0, atol=TOL)
    for a, b in [(u, v), (u, n), (v, n)]:
        np.testing.assert_allclose(np.sum(a * b, axis=1), 0.0, atol=TOL)
    np.testing.assert_allclose(u[:, 2], 0.0, atol=TOL)
    e_phi = np.stack([-np.sin(azimuth), np.cos(azimuth), 0 * azimuth], axis=1)
    e_theta = np.stack(
        [np.cos(polar) * np.cos(azimuth), np.cos(polar) * np.sin(azimuth), -np.sin(polar)], axis=1
    )
    np.testing.assert_allclose(u, e_phi, atol=1e-9)
    np.testing.assert_allclose(v, e_theta, atol=1e-9)


@HYP
@given(polar=finite(0.05, 3.0), azimuth=finite(-np.pi, np.pi))
def test_tangent_basis_moving_along_v_increases_polar_angle(polar, azimuth):
    """Central FD of the polar angle along v is +1 and of the azimuth along u is
    +1/sin θ (counter-clockwise about z): the directions have the documented sense.
    FD with ε = 1e-6 has O(ε²) truncation, well inside 1e-6."""
    n = spherical(np.array([polar]), np.array([azimuth]))[0]
    u, v = (x[0] for x in tangent_basis(n[None]))
    eps = 1e-6

    def polar_of(x):
        return np.arccos(np.clip(x[2] / np.linalg.norm(x), -1, 1))

    def az_of(x):
        return np.arctan2(x[1], x[0])

    d_polar_v = (polar_of(n + eps * v) - polar_of(n - eps * v)) / (2 * eps)
    d_polar_u = (polar_of(n + eps * u) - polar_of(n - eps * u)) / (2 * eps)
    d_az_u = np.angle(np.exp(1j * (az_of(n + eps * u) - az_of(n - eps * u)))) / (2 * eps)
    assert d_polar_v == pytest.approx(1.0, abs=1e-6)
    assert d_polar_u == pytest.approx(0.0, abs=1e-6)
    assert d_az_u == pytest.approx(1.0 / np.sin(polar), rel=1e-5)


@pytest.mark.parametrize(
    "n",
    [(0, 0, 1), (0, 0, -1), (1e-9, 2e-9, 1.0), (-3e-7, 5e-7, 1.0), (1e-8, 0.0, -1.0)],
)
def test_tangent_basis_vertical_fallback_is_finite_orthonormal(n):
    """Within 1e-6 of vertical the azimuth is undefined: the fallback is finite,
    orthonormal, ⊥ n, and for exactly vertical n it is u = e_y, v = e_y × n."""
    n = normalize(np.asarray(n, float))[None]
    u, v = tangent_basis(n)
    M = np.vstack([u, v, n])
    assert np.all(np.isfinite(M))
    np.testing.assert_allclose(M @ M.T, np.eye(3), atol=TOL)
    if n[0, 0] == 0.0 and n[0, 1] == 0.0:
        np.testing.assert_allclose(u[0], [0, 1, 0], atol=TOL)
        np.testing.assert_allclose(v[0], np.cross([0, 1, 0], n[0]), atol=TOL)


@HYP
@given(st.integers(0, 2**32 - 1), st.integers(2, 6))
def test_segment_distances_match_a_box_constrained_minimiser(seed, k):
    """|p_i(s) − p_j(t)|² is a convex quadratic on [0, 1]²: L-BFGS-B finds its minimum."""
    from scipy.optimize import minimize

    rng = np.random.default_rng(seed)
    start = rng.uniform(-1, 1, (k, 3))
    end = start + rng.uniform(-1, 1, (k, 3))
    if k > 2:  # a parallel pair too
        end[2] = start[2] + 0.7 * (end[1] - start[1])
    dist = segment_distances(start, end)
    assert np.all(np.isinf(np.diag(dist))) and np.array_equal(dist, dist.T)
    for i in range(k):
        for j in range(i + 1, k):

            def gap2(x, i=i, j=j):
                g = start[i] + x[0] * (end[i] - start[i]) - start[j] - x[1] * (end[j] - start[j])
                return g @ g

            best = min(
                minimize(gap2, x0, bounds=[(0, 1), (0, 1)], tol=1e-14).fun
                for x0 in ([0.5, 0.5], [0, 0], [1, 1], [0, 1], [1, 0])
            )
            assert dist[i, j] == pytest.approx(np.sqrt(max(best, 0.0)), abs=1e-6)
