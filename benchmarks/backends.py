"""numpy vs numba control tick, and the compiled tension distribution vs OSQP.

For m = 4, 8, 16 (paper_sim geometry, with a 4° twist and 1.5 m cables for m = 16;
hold reference, cables fixed in the payload frame) one run measures: raw ``mj_step``,
the full tick with ``system.backend`` numpy (dual-Newton solver) and numba, the
controller part alone (tick minus its physics) and the ratio tick / (substeps ×
mj_step). Then, on (A, f) recorded from the numba loop, the compiled tension
distribution against OSQP warm-started. Finally the compile time of the compiled tick
(fresh numba cache) and its import + first call from the on-disk cache, each in a
fresh process.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time

import mujoco
import numpy as np

from rcdpr_env.config import load_system_config
from rcdpr_env.core.tension import OsqpTensionSolver
from rcdpr_env.core.tension_kernels import solve_tensions
from rcdpr_env.sim.loop import ClosedLoop, TickPlan
from rcdpr_env.sim.references import HoldReference
from rcdpr_env.sim.strategies import FixedInPayloadFrame

TICKS = 500

_FIRST_CALL = """
import time
t0 = time.perf_counter()
from rcdpr_env.sim.scenario import load_scenario
loop = load_scenario("paper_sim1", ["backend=numba"], duration=1.0).build_loop()
t1 = time.perf_counter()
loop.tick()
print(t1 - t0, time.perf_counter() - t1)
"""


def _loop(m: int, backend: str) -> ClosedLoop:
    dofs = "[x, y, z]" if m < 6 else "[x, y, z, roll, pitch, yaw]"
    cfg = load_system_config(
        "paper_sim",
        [
            f"team.num_drones={m}",
            f"task_dofs={dofs}",
            "tension.solver=dual_newton",
            f"backend={backend}",
            # m = 16 on the ring: a 10° cable twist puts neighbouring drones on each other.
            *(["team.cable_twist_deg=4", "team.cable_length=1.5"] if m > 8 else []),
        ],
    )
    return ClosedLoop(cfg, HoldReference(np.asarray(cfg.initial_position)), FixedInPayloadFrame())


def _raw_step_seconds(loop: ClosedLoop, steps: int) -> float:
    data = mujoco.MjData(loop.sim.model)
    mujoco.mj_copyData(data, loop.sim.model, loop.sim.data)
    start = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(loop.sim.model, data)
    return (time.perf_counter() - start) / steps


def _tick_seconds(loop: ClosedLoop) -> float:
    for _ in range(50):
        loop.tick()
    start = time.perf_counter()
    for _ in range(TICKS):
        loop.tick()
    return (time.perf_counter() - start) / TICKS


def ticks() -> None:
    print(
        f"{'m':>3} {'backend':>8} {'mj_step us':>11} {'substeps':>9} {'tick us':>9} "
        f"{'control us':>11} {'tick/physics':>13}"
    )
    for m in (4, 8, 16):
        for backend in ("numpy", "numba"):
            loop = _loop(m, backend)
            substeps = loop.cfg.timing.substeps
            tick = _tick_seconds(loop)
            step = _raw_step_seconds(loop, TICKS * substeps)
            print(
                f"{m:>3} {backend:>8} {1e6 * step:>11.1f} {substeps:>9d} {1e6 * tick:>9.1f} "
                f"{1e6 * (tick - substeps * step):>11.1f} {tick / (substeps * step):>13.2f}"
            )


def tension_distribution() -> None:
    print(f"\n{'m':>3} {'n':>3} {'numba TD us':>12} {'OSQP warm us':>13} {'OSQP/numba':>11}")
    for m in (4, 8, 16):
        loop = _loop(m, "numba")
        cfg = loop.cfg
        n = cfg.num_task_dofs
        t_min, t_max, w = cfg.tension.t_min, cfg.tension.t_max, cfg.td_relax_weight
        # Recorded (A, f): rebuild from the loop's own compiled outputs.
        rec = []
        loop.reset()
        for _ in range(200):
            loop.tick()
            rec.append(_problem(loop))
        lam, t_rel = np.zeros(n), np.full(m, cfg.tension.t_mid)
        solve_tensions(*rec[0], t_min, t_max, w, lam, t_rel)  # load this entry point first
        start = time.perf_counter()
        for A, f in rec:
            _, _, _, _, lam, t_rel, _ = solve_tensions(A, f, t_min, t_max, w, lam, t_rel)
        fast_s = (time.perf_counter() - start) / len(rec)
        osqp = OsqpTensionSolver(m, n, t_min, t_max, w)
        osqp.solve(*rec[0])
        start = time.perf_counter()
        for A, f in rec:
            osqp.solve(A, f)
        osqp_s = (time.perf_counter() - start) / len(rec)
        print(f"{m:>3} {n:>3} {1e6 * fast_s:>12.1f} {1e6 * osqp_s:>13.1f} {osqp_s / fast_s:>11.1f}")


def _problem(loop: ClosedLoop) -> tuple[np.ndarray, np.ndarray]:
    """The tension-distribution problem ``(A, f)`` of the loop's current state."""
    t = loop.sim.time
    zeros = np.zeros_like(loop.n_ref)
    out = loop._fast_call(TickPlan(t, loop.reference.sample(t), zeros, zeros))
    return out.wrench_map, out.wrench_target


def compile_times() -> None:
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        runs = []
        for _ in range(2):
            res = subprocess.run(
                [sys.executable, "-c", _FIRST_CALL], env=env, capture_output=True, text=True
            )
            runs.append([float(x) for x in res.stdout.split()])
    print(
        f"\ncompiled tick, fresh process: empty numba cache: build {runs[0][0]:.2f} s + first "
        f"tick (compile) {runs[0][1]:.2f} s; from disk cache: build {runs[1][0]:.2f} s + "
        f"first tick {runs[1][1]:.2f} s"
    )


def main() -> None:
    ticks()
    tension_distribution()
    compile_times()


if __name__ == "__main__":
    main()
