"""Env step cost against the raw physics of the same model and substeps, both APIs.

For m = 4, 8 and 16 on the balance task, one run measures: raw ``mj_step`` of the env's own
model (``control_ticks_per_step × substeps`` steps make one env step), then the Gymnasium
``env.step`` with random actions (drawn before the clock starts) and the PettingZoo
``step`` on three paths:

- ``numpy``: the numpy backend, every part in Python (the readable reference);
- ``numba/py``: the compiled controller, the rest of the step in Python
  (``loop.compiled_ticks`` and ``compiled_readout`` off: the env step before the compiled step);
- ``numba``: the default, one compiled call for the step's ticks (controller and
  ``mj_step``) and one each for the actions and the readout.

Prints each per-step time, the ratio env step / physics, the default over ``numba/py``,
and the cost at m = 16 over the cost at m = 4 per path.
"""

from __future__ import annotations

import time
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

import rcdpr_env
from rcdpr_env.envs.core import TransportCore

STEPS = 300
WARM_UP = 10  # untimed steps first
PATHS = ("numpy", "numba/py", "numba")


def physics_seconds_per_env_step(core: TransportCore) -> float:
    model, data = core.model, mujoco.MjData(core.model)
    mujoco.mj_copyData(data, model, core.data)
    n = core.task.control_ticks_per_step * core.system.timing.substeps
    start = time.perf_counter()
    for _ in range(STEPS * n):
        mujoco.mj_step(model, data)
    return (time.perf_counter() - start) / STEPS


def set_path(core: TransportCore, path: str) -> None:
    if path == "numba/py":
        core.loop.compiled_ticks = core.compiled_readout = False


def gym_seconds(m: int, path: str) -> tuple[float, float]:
    """Per-step seconds of the Gymnasium env and of the physics of its model."""
    backend = "numpy" if path == "numpy" else "numba"
    env: Any = gym.make(
        rcdpr_env.ENV_ID, task="balance", num_drones=m, system_overrides=[f"backend={backend}"]
    )
    set_path(env.unwrapped.core, path)
    env.reset(seed=0)
    phys = physics_seconds_per_env_step(env.unwrapped.core)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-0.2, 0.2, (STEPS, *env.action_space.shape)).astype(np.float32)
    for action in actions[:WARM_UP]:  # the first calls load the compiled code
        env.step(action)
    start = time.perf_counter()
    for action in actions:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    elapsed = (time.perf_counter() - start) / STEPS
    env.close()
    return elapsed, phys


def parallel_seconds(m: int, path: str) -> float:
    backend = "numpy" if path == "numpy" else "numba"
    penv = rcdpr_env.parallel_env(
        task="balance", num_drones=m, system_overrides=[f"backend={backend}"]
    )
    set_path(penv.core, path)
    penv.reset(seed=0)
    rng = np.random.default_rng(0)
    agents = list(penv.agents)
    sequence = [
        {a: rng.uniform(-0.2, 0.2, 2).astype(np.float32) for a in agents} for _ in range(STEPS)
    ]
    for actions in sequence[:WARM_UP]:
        penv.step(actions)
    start = time.perf_counter()
    for actions in sequence:
        penv.step(actions)
        if not penv.agents:
            penv.reset()
    elapsed = (time.perf_counter() - start) / STEPS
    penv.close()
    return elapsed


def main() -> None:
    print(
        f"{'m':>3} {'path':>9} {'physics ms':>11} {'gym ms':>8} {'gym/phys':>9} "
        f"{'pz ms':>7} {'pz/phys':>8}"
    )
    gym_cost: dict[tuple[int, str], float] = {}
    for m in (4, 8, 16):
        for path in PATHS:
            g, phys = gym_seconds(m, path)
            p = parallel_seconds(m, path)
            gym_cost[m, path] = g
            print(
                f"{m:>3} {path:>9} {1e3 * phys:>11.2f} {1e3 * g:>8.2f} {g / phys:>9.2f} "
                f"{1e3 * p:>7.2f} {p / phys:>8.2f}"
            )
    for m in (4, 8, 16):
        ratio = gym_cost[m, "numba"] / gym_cost[m, "numba/py"]
        print(f"m = {m:>2}: compiled env step / numba/py env step = {ratio:.2f}")
    for path in PATHS:
        ratio = gym_cost[16, path] / gym_cost[4, path]
        print(f"{path}: env step at m = 16 / at m = 4 = {ratio:.2f}")


if __name__ == "__main__":
    main()
