"""The compiled tick (rcdpr_env.core.*_kernels, rcdpr_env.sim.compiled_tick) against the
numpy core: recorded ticks of paper_sim1 to 1e-9 relative, and its tension distribution
against OSQP."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("numba")

from rcdpr_env.core.kinematics import integrate_directions
from rcdpr_env.core.tension import OsqpTensionSolver
from rcdpr_env.core.tension_kernels import solve_tensions
from rcdpr_env.sim.loop import ClosedLoop, TickOutput
from rcdpr_env.sim.scenario import load_scenario

pytestmark = pytest.mark.equivalence

RTOL = 1e-9


def _outputs(out: TickOutput) -> dict[str, np.ndarray]:
    return {
        "anchor_pos": out.anchors_ref.position,
        "anchor_vel": out.anchors_ref.velocity,
        "anchor_acc": out.anchors_ref.acceleration,
        "cable_dirs": out.cable_dirs,
        "cable_dists": out.cable_dists,
        "wrench_d": out.wrench_d,
        "tensions": out.tension.tensions,
        "tension_no_td": out.tension_no_td,
        "thrust": out.command.thrust,
        "torque": out.command.torque,
    }


def _compare_tick(loop: ClosedLoop) -> None:
    """Feed the loop's current state to both paths, from the same warm start."""
    plan = loop.begin_tick()
    controller = loop.controller
    assert controller is not None
    controller.lam, controller.t_relaxed = loop.solver.warm_start  # type: ignore[attr-defined]
    compiled = controller.call(controller.inputs(loop.sim, loop.addresses, plan, loop.n_ref))
    fast, (n_next, _) = loop.compiled_output(plan, compiled)
    slow, _ = loop._control_numpy(plan)
    scales = {"torque": float(np.max(loop.max_torque)), "thrust": loop.cfg.drone.max_thrust}
    for key, expected in _outputs(slow).items():
        got = _outputs(fast)[key]
        scale = max(float(np.abs(expected).max()), scales.get(key, 1e-300))
        np.testing.assert_allclose(got, expected, rtol=RTOL, atol=RTOL * scale, err_msg=key)
    a, b = fast.tension, slow.tension
    assert (a.feasible, a.rank_deficient, a.method, a.iterations) == (
        b.feasible,
        b.rank_deficient,
        b.method,
        b.iterations,
    )
    np.testing.assert_array_equal(a.active_lower, b.active_lower)
    np.testing.assert_array_equal(a.active_upper, b.active_upper)
    assert a.wrench_residual == pytest.approx(b.wrench_residual, abs=1e-9)
    lam, _ = loop.solver.warm_start  # type: ignore[attr-defined]
    np.testing.assert_allclose(controller.lam, lam, rtol=RTOL, atol=1e-12)
    # The compiled state readout and the N_d integration against the simulator / kinematics.
    for got, expected in (
        (fast.payload.rotation, slow.payload.rotation),
        (fast.payload.twist, slow.payload.twist),
        (fast.drones.rotation, slow.drones.rotation),
        (fast.drones.body_rate, slow.drones.body_rate),
        (n_next, integrate_directions(loop.n_ref, plan.omega_n, loop.cfg.timing.control_dt)),
    ):
        np.testing.assert_allclose(got, expected, rtol=RTOL, atol=1e-12)


def test_compiled_tick_matches_numpy_on_recorded_ticks() -> None:
    # The compiled path on either pass of make test (RCDPR_BACKEND=numpy would leave the
    # loop without a compiled controller to compare).
    overrides = ["tension.solver=dual_newton", "backend=numba"]
    scenario = load_scenario("paper_sim1", overrides, duration=3.0)
    loop = scenario.build_loop()
    for k in range(300):
        if k % 20 == 0 or k == 299:
            _compare_tick(loop)
        assert loop.tick().stable


def _random_problem(
    rng: np.random.Generator, n: int, m: int, t_min: float, t_max: float, active: int
) -> tuple[np.ndarray, np.ndarray]:
    dirs = rng.normal(size=(m, 3))
    dirs[:, 2] = np.abs(dirs[:, 2]) + 0.5
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    b = rng.uniform(-0.2, 0.2, size=(m, 3))
    J = np.concatenate([dirs, np.cross(b, dirs)], axis=1)
    A = J.T[:n] if n == 3 else J.T
    t = rng.uniform(t_min + 0.5, t_max - 0.5, size=m)
    idx = rng.permutation(m)[:active]
    t[idx[: active // 2 + 1]] = t_min - rng.uniform(0.0, 3.0, size=len(idx[: active // 2 + 1]))
    t[idx[active // 2 + 1 :]] = t_max + rng.uniform(0.0, 3.0, size=len(idx[active // 2 + 1 :]))
    t = np.clip(t, t_min, t_max)
    return np.ascontiguousarray(A), A @ t


def _bounds(m: int, t_min: float, t_max: float) -> tuple[np.ndarray, np.ndarray]:
    """Every cable's bounds, the same for all."""
    return np.full(m, t_min), np.full(m, t_max)


@pytest.mark.parametrize(("n", "m"), [(3, 4), (6, 8), (6, 16)])
def test_compiled_td_matches_osqp(n: int, m: int) -> None:
    t_min, t_max, w = 0.1, 10.0, 1e4
    osqp = OsqpTensionSolver(m, n, t_min, t_max, w)
    rng = np.random.default_rng(n * 100 + m)
    lam, t_rel = np.zeros(n), np.full(m, 0.5 * (t_min + t_max))
    seen_active = 0
    for k in range(40):
        A, f = _random_problem(rng, n, m, t_min, t_max, active=(k % 4) * m // 4)
        ref = osqp.solve(A, f)
        t, feasible, rank_def, _, lam, t_rel, _ = solve_tensions(
            A, f, *_bounds(m, t_min, t_max), w, lam, t_rel
        )
        assert ref.feasible and feasible and not rank_def
        np.testing.assert_allclose(t, ref.tensions, atol=1e-6 * t_max)
        np.testing.assert_allclose(A @ t, f, atol=1e-8 * (1 + np.abs(f).max()))
        seen_active += int(ref.active_lower.any() or ref.active_upper.any())
    assert seen_active >= 10  # bounds were active in a good share of the problems


@pytest.mark.parametrize(("n", "m"), [(3, 4), (6, 8)])
def test_compiled_td_reports_infeasible_like_osqp(n: int, m: int) -> None:
    t_min, t_max, w = 0.1, 10.0, 1e4
    osqp = OsqpTensionSolver(m, n, t_min, t_max, w)
    rng = np.random.default_rng(7 + m)
    lam, t_rel = np.zeros(n), np.full(m, 0.5 * (t_min + t_max))
    for _ in range(10):
        A, _ = _random_problem(rng, n, m, t_min, t_max, active=0)
        f = A @ np.full(m, 5.0 * t_max)  # far more wrench than the bounds allow
        ref = osqp.solve(A, f)
        t, feasible, rank_def, _, lam, t_rel, _ = solve_tensions(
            A, f, *_bounds(m, t_min, t_max), w, lam, t_rel
        )
        assert not ref.feasible and not feasible and not rank_def
        assert np.all((t >= t_min) & (t <= t_max))
        np.testing.assert_allclose(t, ref.tensions, atol=1e-4 * t_max)


def test_compiled_td_rank_deficient_goes_relaxed() -> None:
    t_min, t_max, w = 0.1, 10.0, 1e4
    A = np.ones((3, 4))  # every cable along the same wrench: rank 1 < 3
    f = np.array([8.0, 8.0, 8.0])
    t, feasible, rank_def, _, _, _, t_no_td = solve_tensions(
        A, f, *_bounds(4, t_min, t_max), w, np.zeros(3), np.full(4, 5.05)
    )
    ref = OsqpTensionSolver(4, 3, t_min, t_max, w).solve(A, f)
    assert rank_def and not feasible and ref.rank_deficient
    np.testing.assert_allclose(t, ref.tensions, atol=1e-5 * t_max)
    np.testing.assert_allclose(t_no_td, np.linalg.pinv(A) @ f, rtol=1e-12)


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    shape=st.sampled_from([(3, 3), (3, 4), (3, 8), (6, 6), (6, 8), (6, 12), (6, 16)]),
    active_share=st.floats(0.0, 1.0),
    wrench_scale=st.sampled_from([1.0, 1.0, 1.0, 3.0]),  # 3x the wrench: mostly infeasible
)
def test_compiled_td_agrees_with_osqp_on_hypothesis_problems(
    seed: int, shape: tuple[int, int], active_share: float, wrench_scale: float
) -> None:
    """Same verdict as OSQP, and the same tensions to 1e-6 · t_max when feasible."""
    n, m = shape
    t_min, t_max, w = 0.1, 10.0, 1e4
    rng = np.random.default_rng(seed)
    A, f = _random_problem(rng, n, m, t_min, t_max, active=round(active_share * m))
    f = wrench_scale * f
    ref = OsqpTensionSolver(m, n, t_min, t_max, w).solve(A, f)
    t, feasible, rank_def, _, _, _, _ = solve_tensions(
        A, f, *_bounds(m, t_min, t_max), w, np.zeros(n), np.full(m, 0.5 * (t_min + t_max))
    )
    assert (feasible, rank_def) == (ref.feasible, ref.rank_deficient)
    assert np.all((t >= t_min) & (t <= t_max))
    if feasible:
        np.testing.assert_allclose(t, ref.tensions, atol=1e-6 * t_max)
        np.testing.assert_allclose(A @ t, f, atol=1e-8 * (1 + np.abs(f).max()))


@pytest.mark.parametrize(("n", "m"), [(3, 4), (6, 8)])
def test_per_cable_upper_bounds_agree_with_osqp(n: int, m: int) -> None:
    """A weakened cable (upper bound 2-4 N of 10): the compiled distribution and OSQP,
    each told the same bounds, give the same verdict and tensions, within the bounds."""
    t_min, t_max, w = 0.1, 10.0, 1e4
    rng = np.random.default_rng(3 * m)
    seen = {True: 0, False: 0}
    for k in range(30):
        upper = np.full(m, t_max)
        upper[k % m] = rng.uniform(2.0, 4.0)
        osqp = OsqpTensionSolver(m, n, t_min, t_max, w)
        osqp.set_upper_bounds(upper)
        A, f = _random_problem(rng, n, m, t_min, t_max, active=(k % 3) * m // 3)
        ref = osqp.solve(A, f)
        t, feasible, rank_def, _, _, _, _ = solve_tensions(
            A, f, np.full(m, t_min), upper, w, np.zeros(n), 0.5 * (t_min + upper)
        )
        assert (feasible, rank_def) == (ref.feasible, ref.rank_deficient)
        assert np.all(t <= upper) and np.all(ref.tensions <= upper)
        np.testing.assert_allclose(t, ref.tensions, atol=1e-5 * t_max)
        seen[feasible] += 1
    assert seen[True] >= 5 and seen[False] >= 5  # both verdicts exercised
