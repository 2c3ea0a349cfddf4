"""Tests for rcdpr_env.sim.references.

Oracles are independent of the code under test: scipy's Euler-angle rotations,
the documented closed-form formulas, and central finite differences (FD).

FD tolerances: with step h the central difference of a smooth f has truncation
error h^2/6 * |f'''| and round-off ~ eps * |f| / h. For h = 1e-5 and the O(1)
signals used here that is ~1e-11 (round-off dominates), so ``atol = 1e-8`` and
``rtol = 1e-5`` leave three orders of magnitude of margin while still catching
any wrong factor or sign (errors of order 1e-2 or more).

The trajectories are C^2 but their jerk jumps at junctions (t = 0, ends of the
ramps, waypoint times). There the central FD of the *position* is still O(h^2)
accurate, but the FD of the *velocity* has an O(h) error h * |jump| / 4, so the
acceleration FD check is done away from junctions, and continuity of the
acceleration at junctions is tested separately from left/right limits.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from rcdpr_env.sim.references import (
    HoldReference,
    JoypadReference,
    MinimumJerkWaypoints,
    PayloadReference,
    ReferenceSource,
    SmoothTrajectory6D,
    make_reference,
    rotation_from_rpy,
    rpy_rates_to_world,
    sample_stacked,
    scripted_joypad,
)

H = 1e-5
RTOL = 1e-5
ATOL = 1e-8


def scipy_rpy(rpy) -> np.ndarray:
    """Oracle for R = Rz(yaw) Ry(pitch) Rx(roll): intrinsic 'ZYX' with angles (yaw, pitch, roll)."""
    r, p, y = rpy
    return Rotation.from_euler("ZYX", [y, p, r]).as_matrix()


def fd_omega(R_minus: np.ndarray, R: np.ndarray, R_plus: np.ndarray, h: float) -> np.ndarray:
    """World angular velocity from R_dot ~ (R(t+h) - R(t-h)) / 2h, via [omega]x = R_dot R^T."""
    W = (R_plus - R_minus) / (2.0 * h) @ R.T
    S = 0.5 * (W - W.T)
    return np.array([S[2, 1], S[0, 2], S[1, 0]])


def check_fd_consistency(src, times, h=H, rtol=RTOL, atol=ATOL, check_accel=True):
    for t in times:
        rm, r0, rp = src.sample(t - h), src.sample(t), src.sample(t + h)
        np.testing.assert_allclose(
            (rp.position - rm.position) / (2 * h), r0.velocity[:3], rtol=rtol, atol=atol
        )
        np.testing.assert_allclose(
            fd_omega(rm.rotation, r0.rotation, rp.rotation, h),
            r0.velocity[3:],
            rtol=rtol,
            atol=atol,
        )
        if check_accel:
            np.testing.assert_allclose(
                (rp.velocity - rm.velocity) / (2 * h), r0.acceleration, rtol=rtol, atol=atol
            )


def check_c2_at(src, t, eps=1e-9):
    """Left/right limits of pose, twist and acceleration agree at a junction instant."""
    a, b = src.sample(t - eps), src.sample(t + eps)
    np.testing.assert_allclose(a.position, b.position, atol=1e-8)
    np.testing.assert_allclose(a.rotation, b.rotation, atol=1e-8)
    np.testing.assert_allclose(a.velocity, b.velocity, atol=1e-7)
    np.testing.assert_allclose(a.acceleration, b.acceleration, atol=1e-6)


def make_traj(**kw) -> SmoothTrajectory6D:
    args = dict(
        center=[0.5, -0.2, 1.5],
        amplitude_pos=[0.3, 0.2, 0.1],
        amplitude_rpy=[0.2, 0.25, 0.6],
        period=[8.0, 6.0, 5.0, 7.0, 9.0, 4.0],
        duration=30.0,
        ramp_time=3.0,
    )
    args.update(kw)
    return SmoothTrajectory6D(**args)


# --------------------------------------------------------------------------- #
# rotation helpers
# --------------------------------------------------------------------------- #
angles = st.floats(-3.0, 3.0, allow_nan=False)
rates = st.floats(-2.0, 2.0, allow_nan=False)


@settings(max_examples=50, deadline=None)
@given(st.tuples(angles, angles, angles))
def test_rotation_from_rpy_matches_scipy(rpy):
    np.testing.assert_allclose(rotation_from_rpy(np.array(rpy)), scipy_rpy(rpy), atol=1e-12)


@settings(max_examples=50, deadline=None)
@given(
    st.tuples(angles, st.floats(-1.4, 1.4), angles),
    st.tuples(rates, rates, rates),
    st.tuples(rates, rates, rates),
)
def test_rpy_rates_to_world_matches_fd(rpy, rpy_dot, rpy_ddot):
    rpy, rd, rdd = np.array(rpy), np.array(rpy_dot), np.array(rpy_ddot)

    def rpy_at(t):  # quadratic rpy path with the given rate and acceleration at t = 0
        return rpy + rd * t + 0.5 * rdd * t * t

    R, omega, omega_dot = rpy_rates_to_world(rpy, rd, rdd)
    np.testing.assert_allclose(R, scipy_rpy(rpy), atol=1e-12)
    Rm, Rp = scipy_rpy(rpy_at(-H)), scipy_rpy(rpy_at(H))
    np.testing.assert_allclose(fd_omega(Rm, R, Rp, H), omega, rtol=RTOL, atol=1e-7)
    # omega_dot from FD of omega evaluated with the rates along the path
    _, om_m, _ = rpy_rates_to_world(rpy_at(-H), rd - rdd * H, rdd)
    _, om_p, _ = rpy_rates_to_world(rpy_at(H), rd + rdd * H, rdd)
    np.testing.assert_allclose((om_p - om_m) / (2 * H), omega_dot, rtol=RTOL, atol=1e-7)


# --------------------------------------------------------------------------- #
# PayloadReference / Hold
# --------------------------------------------------------------------------- #
def test_hold_reference_constant_and_fresh():
    R0 = scipy_rpy([0.1, -0.2, 0.3])
    src = HoldReference([1.0, 2.0, 3.0], R0)
    assert isinstance(src, ReferenceSource)
    ref = src.sample(0.0)
    ref.position[:] = 99.0
    ref.rotation[:] = 0.0
    for t in (0.0, 1.0, 100.0):
        r = src.sample(t)
        np.testing.assert_array_equal(r.position, [1.0, 2.0, 3.0])
        np.testing.assert_allclose(r.rotation, R0, atol=1e-15)
        np.testing.assert_array_equal(r.velocity, np.zeros(6))
        np.testing.assert_array_equal(r.acceleration, np.zeros(6))
        for arr in (r.position, r.rotation, r.velocity, r.acceleration):
            assert arr.dtype == np.float64
    np.testing.assert_array_equal(HoldReference(np.zeros(3)).sample(0).rotation, np.eye(3))


def test_hold_rejects_non_rotation():
    with pytest.raises(ValueError, match="rotation"):
        HoldReference(np.zeros(3), 2.0 * np.eye(3))


def test_payload_reference_shape_check_and_copy():
    p = np.zeros(3)
    ref = PayloadReference(p, np.eye(3), np.zeros(6), np.zeros(6))
    p[0] = 5.0
    assert ref.position[0] == 0.0
    with pytest.raises(ValueError, match="velocity"):
        PayloadReference(np.zeros(3), np.eye(3), np.zeros(3), np.zeros(6))


# --------------------------------------------------------------------------- #
# SmoothTrajectory6D
# --------------------------------------------------------------------------- #
def test_trajectory_starts_at_center_at_rest():
    src = make_traj()
    r = src.sample(0.0)
    np.testing.assert_array_equal(r.position, [0.5, -0.2, 1.5])
    np.testing.assert_allclose(r.rotation, np.eye(3), atol=1e-15)
    np.testing.assert_array_equal(r.velocity, np.zeros(6))
    np.testing.assert_array_equal(r.acceleration, np.zeros(6))


@pytest.mark.equivalence  # the compiled sampler against numpy's sin and cos
def test_trajectory_matches_documented_formula_after_ramp():
    center = np.array([0.5, -0.2, 1.5])
    A = np.array([0.3, 0.2, 0.1, 0.2, 0.25, 0.6])
    T = np.array([8.0, 6.0, 5.0, 7.0, 9.0, 4.0])
    phases = np.array([0.0, 1.0, 2.0, 0.5, -0.3, 1.2])
    src = make_traj(phases=phases)
    for t in (3.0, 7.3, 15.0, 26.9):  # inside [ramp_time, duration - ramp_time]: s(t) = 1
        q = A * np.sin(2 * np.pi * t / T + phases)
        qd = A * (2 * np.pi / T) * np.cos(2 * np.pi * t / T + phases)
        r = src.sample(t)
        np.testing.assert_allclose(r.position, center + q[:3], atol=1e-12)
        np.testing.assert_allclose(r.rotation, scipy_rpy(q[3:]), atol=1e-12)
        np.testing.assert_allclose(r.velocity[:3], qd[:3], atol=1e-12)


def test_trajectory_default_phases_not_all_equal():
    src = make_traj(period=5.0, duration=math.inf, ramp_time=1.0)
    r = src.sample(10.0)  # s = 1, all periods equal: q_k / A_k = sin(2 pi + phase_k)
    ratios = (r.position - np.array([0.5, -0.2, 1.5])) / np.array([0.3, 0.2, 0.1])
    assert np.ptp(ratios) > 0.1


@pytest.mark.parametrize("infinite", [False, True])
def test_stacked_samples_are_the_samples(infinite: bool) -> None:
    """The compiled stacked sampler (the envs' ticks) gives each instant's ``sample``
    exactly, in the ramps and between them; a source without one is sampled in turn."""
    times = [0.0, 0.01, 1.234, 3.0, 15.0, 28.5, 30.0, 31.0]
    sources = [make_traj(duration=math.inf if infinite else 30.0), HoldReference([1.0, 2.0, 3.0])]
    for source in sources:
        stacked = sample_stacked(source, times)
        for k, t in enumerate(times):
            ref = source.sample(t)
            for field, values in zip(
                ("position", "rotation", "velocity", "acceleration"), stacked, strict=True
            ):
                np.testing.assert_array_equal(values[k], getattr(ref, field), err_msg=field)


def test_trajectory_ramp_is_quintic():
    # pure x motion, huge period so sin(...) ~ phase-only; check the envelope value mid-ramp
    src = SmoothTrajectory6D(
        np.zeros(3), [1.0, 0, 0], [0, 0, 0], 1e9, ramp_time=2.0, phases=[np.pi / 2, 0, 0, 0, 0, 0]
    )
    u = 0.3
    expected = 10 * u**3 - 15 * u**4 + 6 * u**5
    assert src.sample(u * 2.0).position[0] == pytest.approx(expected, rel=1e-9)


def test_trajectory_fd_consistency():
    src = make_traj()
    check_fd_consistency(src, [0.7, 1.5, 2.9, 4.2, 11.1, 20.0, 27.5, 29.99])
    junctions = [0.0, 3.0, 27.0, 30.0]  # start, ramp-up end, ramp-down start, end
    check_fd_consistency(src, junctions, check_accel=False)
    for t in junctions:
        check_c2_at(src, t)


def test_trajectory_fd_consistency_large_angles():
    src = make_traj(amplitude_rpy=[1.0, 1.2, 2.5], duration=math.inf, ramp_time=1.0)
    check_fd_consistency(src, np.linspace(0.05, 12.05, 25))


def test_trajectory_ends_at_center_and_holds():
    src = make_traj()
    for t in (30.0, 31.0, 100.0):
        r = src.sample(t)
        np.testing.assert_array_equal(r.position, [0.5, -0.2, 1.5])
        np.testing.assert_array_equal(r.velocity, np.zeros(6))
        np.testing.assert_array_equal(r.acceleration, np.zeros(6))


def test_trajectory_rejects_bad_parameters():
    with pytest.raises(ValueError, match="amplitude_pos"):
        make_traj(amplitude_pos=[1.0, 2.0])
    with pytest.raises(ValueError, match="period"):
        make_traj(period=[1.0, 2.0, 3.0, 4.0, 5.0, 0.0])
    with pytest.raises(ValueError, match="ramp_time"):
        make_traj(ramp_time=20.0, duration=30.0)
    with pytest.raises(ValueError, match="phases"):
        make_traj(phases=[0.0])


# --------------------------------------------------------------------------- #
# MinimumJerkWaypoints
# --------------------------------------------------------------------------- #
WAYPOINTS = [
    (1.0, [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]),
    (3.0, [1.0, 0.5, 1.2], [0.1, -0.2, 0.8]),
    (4.5, [1.5, -0.5, 1.0], [-0.3, 0.4, 2.0]),
    (7.0, [0.0, 0.0, 1.5], [0.0, 0.0, -1.0]),
]


def test_waypoints_pass_through_exactly_at_rest():
    src = MinimumJerkWaypoints(WAYPOINTS)
    for t, p, rpy in WAYPOINTS:
        r = src.sample(t)
        np.testing.assert_array_equal(r.position, p)
        np.testing.assert_allclose(r.rotation, scipy_rpy(rpy), atol=1e-12)
        np.testing.assert_array_equal(r.velocity, np.zeros(6))
        np.testing.assert_array_equal(r.acceleration, np.zeros(6))


def test_waypoints_hold_before_first_and_after_last():
    src = MinimumJerkWaypoints(WAYPOINTS)
    np.testing.assert_array_equal(src.sample(0.0).position, WAYPOINTS[0][1])
    r = src.sample(50.0)
    np.testing.assert_array_equal(r.position, WAYPOINTS[-1][1])
    np.testing.assert_allclose(r.rotation, scipy_rpy(WAYPOINTS[-1][2]), atol=1e-12)
    np.testing.assert_array_equal(r.velocity, np.zeros(6))


def test_waypoints_minimum_jerk_profile():
    src = MinimumJerkWaypoints(WAYPOINTS)
    # midpoint in time is the midpoint in space (sigma(1/2) = 1/2); peak speed 15/8 * d / T
    r = src.sample(2.0)
    np.testing.assert_allclose(r.position, [0.5, 0.25, 1.1], atol=1e-15)
    np.testing.assert_allclose(r.velocity[:3], 1.875 * np.array([1.0, 0.5, 0.2]) / 2.0, atol=1e-12)
    u = 0.2
    s = 10 * u**3 - 15 * u**4 + 6 * u**5
    np.testing.assert_allclose(
        src.sample(1.0 + 2.0 * u).position,
        s * np.array([1.0, 0.5, 1.2 - 1.0]) + [0, 0, 1.0],
        atol=1e-14,
    )


def test_waypoints_fd_consistency():
    src = MinimumJerkWaypoints(WAYPOINTS)
    check_fd_consistency(src, [1.3, 2.0, 2.99, 3.01, 3.7, 4.49, 5.1, 6.8, 6.9999])
    junctions = [t for t, _, _ in WAYPOINTS]
    check_fd_consistency(src, junctions, check_accel=False)
    for t in junctions:
        check_c2_at(src, t)


def test_waypoints_accept_mappings_and_single_waypoint():
    src = MinimumJerkWaypoints(
        [{"time": 0.0, "position": [0, 0, 1]}, {"t": 2.0, "position": [1, 0, 1], "rpy": [0, 0, 1]}]
    )
    np.testing.assert_allclose(src.sample(2.0).rotation, scipy_rpy([0, 0, 1]), atol=1e-12)
    one = MinimumJerkWaypoints([(0.0, [1, 2, 3], [0, 0, 0])])
    np.testing.assert_array_equal(one.sample(5.0).position, [1, 2, 3])


def test_waypoints_reject_bad_input():
    with pytest.raises(ValueError, match="increasing"):
        MinimumJerkWaypoints([(1.0, [0, 0, 0], [0, 0, 0]), (1.0, [1, 0, 0], [0, 0, 0])])
    with pytest.raises(ValueError, match=r"waypoints\[1\]\.position"):
        MinimumJerkWaypoints([(0.0, [0, 0, 0], [0, 0, 0]), (1.0, [1, 0], [0, 0, 0])])
    with pytest.raises(ValueError, match="at least one"):
        MinimumJerkWaypoints([])


# --------------------------------------------------------------------------- #
# JoypadReference
# --------------------------------------------------------------------------- #
JOY_KW = dict(rate_hz=20.0, max_speed=0.5, max_accel=0.5, time_constant=0.3)
SEGMENTS = [(0.5, 2.0, 0.4, 0.0, 0.0), (2.0, 3.5, 0.0, -0.3, 0.0), (4.0, 5.0, 1.0, 1.0, 0.0)]


def sample_grid(src, t_end, h):
    ts = np.arange(0.0, t_end, h)
    refs = [src.sample(t) for t in ts]
    P = np.array([r.position for r in refs])
    V = np.array([r.velocity for r in refs])
    A = np.array([r.acceleration for r in refs])
    return ts, P, V, A


def test_joypad_fd_consistency_and_continuity():
    src = JoypadReference([0.0, 0.0, 1.0], scripted_joypad(SEGMENTS), **JOY_KW)
    h = 2e-4  # finer than the 1 ms inner step, so both inside-step and across-step FDs occur
    _, P, V, A = sample_grid(src, 6.0, h)
    wn = 1.0 / JOY_KW["time_constant"]
    vmax, amax = JOY_KW["max_speed"], JOY_KW["max_accel"]
    # |jerk| <= wn^2 (|u| + |v|) + 2 wn |a|  (v cannot exceed vmax by much; x1.1 margin)
    jmax = wn**2 * 2.2 * vmax + 2 * wn * amax
    # position: cubic within steps -> central FD error <= h^2/6 * jmax (+ round-off)
    np.testing.assert_allclose(
        (P[2:] - P[:-2]) / (2 * h), V[1:-1, :3], rtol=0, atol=h**2 * jmax + 1e-9
    )
    # velocity: quadratic within steps, exact FD; a jerk jump |dj| <= 2 jmax at one step
    # boundary inside [t-h, t+h] gives an error <= |dj| h / 4
    np.testing.assert_allclose(
        (V[2:, :3] - V[:-2, :3]) / (2 * h), A[1:-1, :3], rtol=0, atol=jmax * h / 2 + 1e-9
    )
    # continuity: increments bounded by max rate times h
    assert np.max(np.abs(np.diff(P, axis=0))) <= 1.1 * vmax * h
    assert np.max(np.abs(np.diff(V[:, :3], axis=0))) <= amax * h * (1 + 1e-9)
    assert np.max(np.abs(np.diff(A[:, :3], axis=0))) <= jmax * h
    # acceleration bounded by max_accel (norm), and actually saturating in this scenario
    a_norm = np.linalg.norm(A[:, :3], axis=1)
    assert np.max(a_norm) <= amax * (1 + 1e-12)
    assert np.max(a_norm) > 0.99 * amax
    # orientation held, zero angular rates
    np.testing.assert_array_equal(V[:, 3:], 0.0)
    np.testing.assert_array_equal(A[:, 3:], 0.0)
    np.testing.assert_array_equal(src.sample(6.0).rotation, np.eye(3))


@pytest.mark.parametrize(
    "command, max_speed, expected",
    [
        ((0.3, -0.2, 0.1), 1.0, (0.3, -0.2, 0.1)),
        ((3.0, 4.0, 0.0), 1.0, (0.6, 0.8, 0.0)),  # norm-clipped, direction kept
        ((2.0, 0.0, 0.0), 0.5, (0.5, 0.0, 0.0)),
    ],
)
def test_joypad_constant_command_converges(command, max_speed, expected):
    src = JoypadReference(
        np.zeros(3),
        lambda t: np.array(command),
        rate_hz=20.0,
        max_speed=max_speed,
        max_accel=2.0,
        time_constant=0.2,
    )
    r = src.sample(8.0)  # 40 time constants
    np.testing.assert_allclose(r.velocity[:3], expected, atol=1e-9)
    np.testing.assert_allclose(r.acceleration[:3], 0.0, atol=1e-9)


def test_joypad_starts_at_rest_and_zero_command_holds():
    src = JoypadReference([1.0, 2.0, 3.0], lambda t: np.zeros(3), **JOY_KW)
    for t in (0.0, 0.5, 3.0):
        r = src.sample(t)
        np.testing.assert_array_equal(r.position, [1.0, 2.0, 3.0])
        np.testing.assert_array_equal(r.velocity, np.zeros(6))


def test_joypad_delay_shifts_response():
    delay = 0.25
    cmd = scripted_joypad(SEGMENTS)
    src0 = JoypadReference(np.zeros(3), cmd, delay=0.0, **JOY_KW)
    src1 = JoypadReference(np.zeros(3), cmd, delay=delay, **JOY_KW)
    for t in np.arange(0.0, delay, 0.01):
        np.testing.assert_array_equal(src1.sample(t).position, np.zeros(3))
    moved = False
    for t in np.arange(0.0, 5.5, 0.01):
        a, b = src0.sample(t), src1.sample(t + delay)
        np.testing.assert_allclose(b.position, a.position, atol=1e-12)
        np.testing.assert_allclose(b.velocity, a.velocity, atol=1e-12)
        np.testing.assert_allclose(b.acceleration, a.acceleration, atol=1e-12)
        moved |= bool(np.any(a.position != 0.0))
    assert moved


def test_joypad_zero_order_hold_sampling():
    calls: list[float] = []

    def cmd(t):
        calls.append(t)
        return np.array([0.1 * t, 0.0, 0.0])

    src = JoypadReference(np.zeros(3), cmd, rate_hz=20.0, time_constant=0.3, max_speed=10.0)
    src.sample(1.0)
    np.testing.assert_allclose(calls, np.arange(21) * 0.05, atol=1e-12)


def test_joypad_decreasing_time_raises_and_equal_time_ok():
    src = JoypadReference(np.zeros(3), scripted_joypad(SEGMENTS), **JOY_KW)
    r1 = src.sample(1.0)
    r2 = src.sample(1.0)
    np.testing.assert_array_equal(r1.position, r2.position)
    with pytest.raises(ValueError, match="non-decreasing"):
        src.sample(0.999)
    with pytest.raises(ValueError):
        JoypadReference(np.zeros(3), scripted_joypad([]), **JOY_KW).sample(-0.1)


def test_joypad_reset_reproduces_bit_for_bit():
    src = JoypadReference([0.2, 0.1, 1.0], scripted_joypad(SEGMENTS), delay=0.1, **JOY_KW)
    times = [0.0, 0.3337, 0.9, 1.0001, 2.5, 2.5, 4.44, 6.0]
    first = [src.sample(t) for t in times]
    src.reset()
    second = [src.sample(t) for t in times]
    for a, b in zip(first, second, strict=True):
        for f in ("position", "rotation", "velocity", "acceleration"):
            assert np.array_equal(getattr(a, f), getattr(b, f))


def test_joypad_result_independent_of_sampling_pattern():
    a = JoypadReference(np.zeros(3), scripted_joypad(SEGMENTS), **JOY_KW)
    b = JoypadReference(np.zeros(3), scripted_joypad(SEGMENTS), **JOY_KW)
    for t in np.arange(0.0, 3.0, 0.0137):
        b.sample(t)
    assert np.array_equal(a.sample(3.0).position, b.sample(3.0).position)


def test_joypad_returns_fresh_arrays():
    src = JoypadReference(np.zeros(3), scripted_joypad(SEGMENTS), **JOY_KW)
    r = src.sample(1.0)
    r.position[:] = 100.0
    r.rotation[:] = 0.0
    r2 = src.sample(1.0)
    assert np.all(r2.position < 1.0)
    np.testing.assert_array_equal(r2.rotation, np.eye(3))


def test_scripted_joypad():
    fn = scripted_joypad([(1.0, 2.0, 0.1, 0.2, 0.0), (3.0, 4.0, -0.1, 0.0, 0.0)])
    np.testing.assert_array_equal(fn(0.5), np.zeros(3))
    np.testing.assert_array_equal(fn(1.0), [0.1, 0.2, 0.0])
    np.testing.assert_array_equal(fn(2.0), np.zeros(3))
    np.testing.assert_array_equal(fn(3.5), [-0.1, 0.0, 0.0])
    with pytest.raises(ValueError, match="overlap"):
        scripted_joypad([(0.0, 2.0, 1, 0, 0), (1.0, 3.0, 1, 0, 0)])
    with pytest.raises(ValueError, match=r"segments\[0\]"):
        scripted_joypad([(2.0, 1.0, 1, 0, 0)])


def test_joypad_rejects_bad_parameters():
    with pytest.raises(ValueError, match="time_constant"):
        JoypadReference(np.zeros(3), lambda t: np.zeros(3), time_constant=0.001)
    with pytest.raises(ValueError, match="rate_hz"):
        JoypadReference(np.zeros(3), lambda t: np.zeros(3), rate_hz=0.0)
    with pytest.raises(ValueError, match="delay"):
        JoypadReference(np.zeros(3), lambda t: np.zeros(3), delay=-1.0)
    src = JoypadReference(np.zeros(3), lambda t: np.zeros(2))
    with pytest.raises(ValueError, match="command_fn"):
        src.sample(0.1)


# --------------------------------------------------------------------------- #
# factory
# --------------------------------------------------------------------------- #
def test_factory_builds_every_kind():
    specs = [
        {"kind": "hold", "position": [0, 0, 1], "rpy": [0, 0, 0.5]},
        {
            "kind": "trajectory6d",
            "center": [0, 0, 1],
            "amplitude_pos": [0.1, 0.1, 0.0],
            "amplitude_rpy": [0.0, 0.0, 0.3],
            "period": 5.0,
            "duration": 20.0,
            "ramp_time": 2.0,
        },
        {
            "kind": "waypoints",
            "waypoints": [[0.0, [0, 0, 1], [0, 0, 0]], [2.0, [1, 0, 1], [0, 0, 0]]],
        },
        {
            "kind": "joypad",
            "initial_position": [0, 0, 1],
            "segments": [[1.0, 3.0, 0.3, 0.0, 0.0]],
            "delay": 0.2,
            "max_speed": 0.4,
        },
    ]
    types = [HoldReference, SmoothTrajectory6D, MinimumJerkWaypoints, JoypadReference]
    for spec, typ in zip(specs, types, strict=True):
        src = make_reference(spec)
        assert isinstance(src, typ)
        src.reset()
        assert isinstance(src.sample(1.5), PayloadReference)
    np.testing.assert_allclose(make_reference(specs[0]).sample(0).rotation, scipy_rpy([0, 0, 0.5]))


@pytest.mark.parametrize(
    "spec, pattern",
    [
        ({}, "kind"),
        ({"kind": "spiral"}, r"kind.*hold.*joypad.*trajectory6d.*waypoints"),
        ({"kind": "hold"}, "position"),
        ({"kind": "hold", "position": [0, 0, 1], "speed": 1.0}, r"speed.*allowed.*position"),
        ({"kind": "hold", "position": [0, 1]}, "position"),
        ({"kind": "hold", "position": [0, 0, 1], "rpy": [0, 0, 0], "rotation": np.eye(3)}, "rpy"),
        (
            {
                "kind": "trajectory6d",
                "center": [0, 0, 1],
                "amplitude_pos": [0, 0],
                "amplitude_rpy": [0, 0, 0],
                "period": 3.0,
            },
            "amplitude_pos",
        ),
        (
            {
                "kind": "trajectory6d",
                "center": [0, 0, 1],
                "amplitude_pos": [0, 0, 0],
                "amplitude_rpy": [0, 0, 0],
                "period": "fast",
            },
            "period",
        ),
        ({"kind": "waypoints", "waypoints": 3}, "waypoints"),
        ({"kind": "joypad", "initial_position": [0, 0, 1]}, "segments"),
        ({"kind": "joypad", "initial_position": [0, 0, 1], "segments": [], "delay": -1}, "delay"),
        (
            {"kind": "joypad", "initial_position": [0, 0, 1], "segments": [[0, 1, 2]]},
            r"segments\[0\]",
        ),
        ("hold", "mapping"),
    ],
)
def test_factory_errors_name_the_field(spec, pattern):
    with pytest.raises(ValueError, match=pattern):
        make_reference(spec)
