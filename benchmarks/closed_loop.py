"""Cost of one closed-loop control tick against the raw physics of the same model.

For m = 4 and 8 (paper_sim geometry, hold reference, cables fixed in the payload frame),
measures in one run: the raw ``mj_step`` time, the full tick (controller + ``substeps``
physics steps) and the controller alone (tick minus its physics), and prints the ratio
tick / (substeps × mj_step) for both tension solvers.
"""

from __future__ import annotations

import time

import mujoco
import numpy as np

from rcdpr_env.config import load_system_config
from rcdpr_env.sim.loop import ClosedLoop
from rcdpr_env.sim.references import HoldReference
from rcdpr_env.sim.strategies import FixedInPayloadFrame

TICKS = 500


def raw_step_seconds(model: mujoco.MjModel, data: mujoco.MjData, steps: int) -> float:
    start = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(model, data)
    return (time.perf_counter() - start) / steps


def main() -> None:
    print(
        f"{'m':>3} {'solver':>12} {'mj_step us':>11} {'substeps':>9} {'tick us':>9} "
        f"{'control us':>11} {'tick/physics':>13}"
    )
    for m in (4, 8):
        dofs = "[x, y, z]" if m < 6 else "[x, y, z, roll, pitch, yaw]"
        for solver in ("osqp", "dual_newton"):
            cfg = load_system_config(
                "paper_sim",
                [f"team.num_drones={m}", f"task_dofs={dofs}", f"tension.solver={solver}"],
            )
            loop = ClosedLoop(
                cfg, HoldReference(np.asarray(cfg.initial_position)), FixedInPayloadFrame()
            )
            substeps = cfg.timing.substeps
            for _ in range(50):
                loop.tick()
            data_copy = mujoco.MjData(loop.sim.model)
            mujoco.mj_copyData(data_copy, loop.sim.model, loop.sim.data)
            step = raw_step_seconds(loop.sim.model, data_copy, TICKS * substeps)
            start = time.perf_counter()
            for _ in range(TICKS):
                loop.tick()
            tick = (time.perf_counter() - start) / TICKS
            control = tick - substeps * step
            print(
                f"{m:>3} {solver:>12} {1e6 * step:>11.1f} {substeps:>9d} {1e6 * tick:>9.1f} "
                f"{1e6 * control:>11.1f} {tick / (substeps * step):>13.2f}"
            )


if __name__ == "__main__":
    main()
