"""PPO training throughput on this env against Gymnasium's HalfCheetah-v5, same settings.

Both run SB3 PPO (MlpPolicy [64, 64], n_steps 256 per env, batch 256, 4 epochs) for the
same number of env steps, in one process, one after the other: with one env
(DummyVecEnv), and with 8 envs (HalfCheetah in a DummyVecEnv, ours in the batched
vector env through :class:`rcdpr_train.vec.BatchedVecEnv`). Prints env steps per second,
the ratios, and each env's bare step time (random actions, no learning): HalfCheetah
steps 5 ``mj_step`` of a 9-DoF model, ours 50 of a 62-DoF model, so the physics
alone bounds the ratio far below 1.
"""

from __future__ import annotations

import time

import gymnasium as gym
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecEnv

import rcdpr_env
from rcdpr_env.envs.vector_env import CableTransportVectorEnv
from rcdpr_train.vec import BatchedVecEnv

STEPS = 2048
SETTINGS = {
    "n_steps": 256,
    "batch_size": 256,
    "n_epochs": 4,
    "policy_kwargs": {"net_arch": [64, 64]},
    "device": "cpu",
    "seed": 0,
}


def steps_per_second(venv: VecEnv) -> float:
    model = PPO("MlpPolicy", venv, **SETTINGS)
    start = time.perf_counter()
    model.learn(total_timesteps=STEPS)
    elapsed = time.perf_counter() - start
    venv.close()
    return STEPS / elapsed


def bare_step_seconds(env: gym.Env) -> float:
    env.reset(seed=0)
    env.action_space.seed(0)
    start = time.perf_counter()
    for _ in range(200):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample() * 0.2)
        if terminated or truncated:
            env.reset()
    env.close()
    return (time.perf_counter() - start) / 200


def main() -> None:
    def ours() -> gym.Env:
        return gym.make(rcdpr_env.ENV_ID, task="balance")

    def cheetah() -> gym.Env:
        return gym.make("HalfCheetah-v5")

    batched = CableTransportVectorEnv(8, "balance", max_episode_steps=rcdpr_env.MAX_EPISODE_STEPS)
    rates = {
        ("rcdpr CableTransport (m=8)", 1): steps_per_second(make_vec_env(ours, 1, seed=0)),
        ("HalfCheetah-v5", 1): steps_per_second(make_vec_env(cheetah, 1, seed=0)),
        ("rcdpr CableTransport (m=8)", 8): steps_per_second(BatchedVecEnv(batched)),
        ("HalfCheetah-v5", 8): steps_per_second(make_vec_env(cheetah, 8, seed=0)),
    }
    print(f"{'env':<28} {'n_envs':>6} {'steps/s':>9}")
    for (name, n), rate in rates.items():
        print(f"{name:<28} {n:>6} {rate:>9.0f}")
    for n in (1, 8):
        ratio = rates["rcdpr CableTransport (m=8)", n] / rates["HalfCheetah-v5", n]
        print(f"ratio ours / HalfCheetah, {n} env(s): {ratio:.3f}")
    ours_step, cheetah_step = bare_step_seconds(ours()), bare_step_seconds(cheetah())
    print(
        f"bare env step: ours {1e3 * ours_step:.2f} ms, HalfCheetah {1e3 * cheetah_step:.3f} ms "
        f"({ours_step / cheetah_step:.0f}x)"
    )


if __name__ == "__main__":
    main()
