"""PPO training throughput on this env against Gymnasium's HalfCheetah-v5, same settings.

Both run SB3 PPO (MlpPolicy [64, 64], n_steps 256, batch 256, 4 epochs) on one
DummyVecEnv environment for the same number of env steps, in one process, one after
the other; prints env steps per second and the ratio. The cable-transport env is the
single-policy Gymnasium face on the balance task (m = 8).
"""

from __future__ import annotations

import time

import gymnasium as gym
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env

import rcdpr_env

STEPS = 2048
SETTINGS = {
    "n_steps": 256,
    "batch_size": 256,
    "n_epochs": 4,
    "policy_kwargs": {"net_arch": [64, 64]},
    "device": "cpu",
    "seed": 0,
}


def steps_per_second(make: object) -> float:
    venv = make_vec_env(make, n_envs=1, seed=0)
    model = PPO("MlpPolicy", venv, **SETTINGS)
    start = time.perf_counter()
    model.learn(total_timesteps=STEPS)
    elapsed = time.perf_counter() - start
    venv.close()
    return STEPS / elapsed


def main() -> None:
    ours = steps_per_second(lambda: gym.make(rcdpr_env.ENV_ID, task="balance"))
    cheetah = steps_per_second(lambda: gym.make("HalfCheetah-v5"))
    print(f"{'env':<28} {'steps/s':>9}")
    print(f"{'rcdpr CableTransport (m=8)':<28} {ours:>9.0f}")
    print(f"{'HalfCheetah-v5':<28} {cheetah:>9.0f}")
    print(f"ratio ours / HalfCheetah: {ours / cheetah:.3f}")


if __name__ == "__main__":
    main()
