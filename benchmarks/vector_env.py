"""Batched vector env: per-env step cost against one single env, K = 1, 8, 64, same run.

For the balance task (m = 8, compiled backend) one run measures the single Gymnasium
env's step, then ``gymnasium.make_vec(..., vectorization_mode="vector_entry_point")``
with K envs, with one physics thread and with the default (every CPU); prints the
per-env step time (batched step time / K) and its ratio to the single env, and
physics alone (K models stepped by the same pool) for reference.
"""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np

import rcdpr_env
from rcdpr_env.sim.batch import PhysicsPool, default_threads

STEPS = 200  # single-env steps per measurement; the batched runs use as many env steps


def single_env_seconds() -> float:
    env = gym.make(rcdpr_env.ENV_ID, task="balance")
    env.reset(seed=0)
    env.action_space.seed(0)
    for _ in range(10):
        env.step(env.action_space.sample() * 0.2)
    start = time.perf_counter()
    for _ in range(STEPS):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample() * 0.2)
        if terminated or truncated:
            env.reset()
    elapsed = (time.perf_counter() - start) / STEPS
    env.close()
    return elapsed


def batched_seconds(num_envs: int, threads: int) -> tuple[float, float]:
    """Per-env step time of the batched env, and of its physics alone."""
    env = gym.make_vec(
        rcdpr_env.ENV_ID,
        num_envs=num_envs,
        vectorization_mode="vector_entry_point",
        task="balance",
        num_threads=threads,
    )
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(3):
        env.step(rng.uniform(-0.2, 0.2, env.action_space.shape))
    rounds = max(3, STEPS // num_envs)
    start = time.perf_counter()
    for _ in range(rounds):
        env.step(rng.uniform(-0.2, 0.2, env.action_space.shape))
    step = (time.perf_counter() - start) / (rounds * num_envs)
    cores = env.unwrapped.cores
    sims = [core.loop.sim for core in cores]
    substeps = cores[0].system.timing.substeps * cores[0].task.control_ticks_per_step
    pool = PhysicsPool(threads)
    start = time.perf_counter()
    for _ in range(rounds):
        pool.step(sims, substeps)
    physics = (time.perf_counter() - start) / (rounds * num_envs)
    pool.close()
    env.close()
    return step, physics


def main() -> None:
    single = single_env_seconds()
    print(f"single env step (m = 8, numba): {1e3 * single:.2f} ms")
    print(
        f"{'K':>3} {'threads':>8} {'per-env step ms':>16} {'per-env / single':>17} "
        f"{'physics ms':>11}"
    )
    for num_envs in (1, 8, 64):
        for threads in sorted({1, default_threads()}):
            step, physics = batched_seconds(num_envs, threads)
            print(
                f"{num_envs:>3} {threads:>8} {1e3 * step:>16.2f} {step / single:>17.2f} "
                f"{1e3 * physics:>11.2f}"
            )


if __name__ == "__main__":
    main()
