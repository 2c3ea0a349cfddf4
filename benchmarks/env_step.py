"""Env step cost against the raw physics of the same model and substeps, both APIs.

For m = 4, 8 and 16 on the balance task, one run measures: raw ``mj_step`` of the env's own
model (``control_ticks_per_step × substeps`` steps make one env step), the Gymnasium
``env.step`` with random actions, and the PettingZoo ``step``, for both control-tick
backends; prints each per-step time and the ratio env step / physics, then the cost
at m = 16 over the cost at m = 4 per backend.
"""

from __future__ import annotations

import time

import gymnasium as gym
import mujoco
import numpy as np

import rcdpr_env

STEPS = 300


def physics_seconds_per_env_step(env: gym.Env) -> float:
    core = env.unwrapped.core
    model, data = core.model, mujoco.MjData(core.model)
    mujoco.mj_copyData(data, model, core.data)
    n = core.task.control_ticks_per_step * core.system.timing.substeps
    start = time.perf_counter()
    for _ in range(STEPS * n):
        mujoco.mj_step(model, data)
    return (time.perf_counter() - start) / STEPS


def gym_seconds(env: gym.Env) -> float:
    env.action_space.seed(0)
    env.reset(seed=0)
    start = time.perf_counter()
    for _ in range(STEPS):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample() * 0.2)
        if terminated or truncated:
            env.reset()
    return (time.perf_counter() - start) / STEPS


def parallel_seconds(m: int, backend: str) -> float:
    penv = rcdpr_env.parallel_env(
        task="balance", num_drones=m, system_overrides=[f"backend={backend}"]
    )
    penv.reset(seed=0)
    rng = np.random.default_rng(0)
    start = time.perf_counter()
    for _ in range(STEPS):
        actions = {a: rng.uniform(-0.2, 0.2, 2).astype(np.float32) for a in penv.agents}
        penv.step(actions)
        if not penv.agents:
            penv.reset()
    elapsed = (time.perf_counter() - start) / STEPS
    penv.close()
    return elapsed


def main() -> None:
    print(
        f"{'m':>3} {'backend':>8} {'physics ms':>11} {'gym ms':>8} {'gym/phys':>9} "
        f"{'pz ms':>7} {'pz/phys':>8}"
    )
    gym_cost: dict[tuple[int, str], float] = {}
    for m in (4, 8, 16):
        for backend in ("numpy", "numba"):
            env = gym.make(
                rcdpr_env.ENV_ID,
                task="balance",
                num_drones=m,
                system_overrides=[f"backend={backend}"],
            )
            env.reset(seed=0)
            phys = physics_seconds_per_env_step(env)
            g = gym_seconds(env)
            env.close()
            p = parallel_seconds(m, backend)
            gym_cost[m, backend] = g
            print(
                f"{m:>3} {backend:>8} {1e3 * phys:>11.2f} {1e3 * g:>8.2f} {g / phys:>9.2f} "
                f"{1e3 * p:>7.2f} {p / phys:>8.2f}"
            )
    for backend in ("numpy", "numba"):
        ratio = gym_cost[16, backend] / gym_cost[4, backend]
        print(f"{backend}: env step at m = 16 / at m = 4 = {ratio:.2f}")


if __name__ == "__main__":
    main()
