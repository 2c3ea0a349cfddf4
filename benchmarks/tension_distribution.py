"""Tension-distribution cost per call: OSQP (warm ``update``) vs the dual Newton solver.

Problems come from the paper_sim geometry (ring, 60° cables, ±10° twist) with the wrench
of a payload under random accelerations, so some bounds are active as in the closed loop.
Prints time per call for m = 4, 8, 16, their ratio, and the solution agreement.
"""

from __future__ import annotations

import time

import numpy as np

from rcdpr_env.config import load_system_config
from rcdpr_env.core.kinematics import wrench_matrix
from rcdpr_env.core.tension import DualNewtonTensionSolver, OsqpTensionSolver

CALLS = 2000


def problems(m: int, rng: np.random.Generator) -> list[tuple[np.ndarray, np.ndarray]]:
    """A slowly varying sequence of (A, f), as successive control ticks produce."""
    dofs = "[x, y, z]" if m < 6 else "[x, y, z, roll, pitch, yaw]"
    cfg = load_system_config("paper_sim", [f"team.num_drones={m}", f"task_dofs={dofs}"])
    S = np.asarray(cfg.selection)
    J = wrench_matrix(np.asarray(cfg.cable_dirs), np.asarray(cfg.attach_points))
    weight = np.array([0, 0, cfg.payload.mass * cfg.gravity, 0, 0, 0])
    out = []
    phase = rng.uniform(0, 2 * np.pi, 6)
    for k in range(CALLS):
        wobble = np.sin(0.01 * k + phase) * np.array([3, 3, 4, 0.06, 0.06, 0.04])
        out.append((S @ J.T, S @ (weight + wobble)))
    return out


def time_solver(solver, seq) -> tuple[float, np.ndarray, np.ndarray]:
    """Mean seconds per call, the solutions and their feasibility flags."""
    solver.solve(*seq[0])
    start = time.perf_counter()
    results = [solver.solve(A, f) for A, f in seq]
    elapsed = (time.perf_counter() - start) / len(seq)
    return elapsed, np.array([r.tensions for r in results]), np.array([r.feasible for r in results])


def main() -> None:
    rng = np.random.default_rng(0)
    print(
        f"{'m':>3} {'OSQP us':>9} {'dual Newton us':>15} {'ratio':>6} {'max |dt| N':>11} "
        f"{'active %':>9} {'infeasible %':>13} {'flag mismatch':>14}"
    )
    for m in (4, 8, 16):
        seq = problems(m, rng)
        n = seq[0][0].shape[0]
        t_osqp, s_osqp, f_osqp = time_solver(OsqpTensionSolver(m, n, 0.1, 10.0), seq)
        t_dn, s_dn, f_dn = time_solver(DualNewtonTensionSolver(m, n, 0.1, 10.0), seq)
        active = np.mean(np.any((s_osqp < 0.1 + 1e-6) | (s_osqp > 10 - 1e-6), axis=1))
        same = f_osqp == f_dn
        print(
            f"{m:>3} {1e6 * t_osqp:>9.1f} {1e6 * t_dn:>15.1f} {t_dn / t_osqp:>6.2f} "
            f"{np.abs(s_osqp - s_dn)[same].max():>11.2e} {100 * active:>9.1f} "
            f"{100 * np.mean(~f_osqp):>13.1f} {np.count_nonzero(~same):>14d}"
        )


if __name__ == "__main__":
    main()
