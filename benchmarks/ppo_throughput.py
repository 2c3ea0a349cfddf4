"""PPO training throughput on this env, its learner's share, and HalfCheetah-v5 for context.

SB3 PPO (MlpPolicy [64, 64], n_steps 256 per env, batch 256, 4 epochs) runs the same number
of env steps on the balance task (m = 8, one policy for the team), one after the other in
one process:

- ``python step``: one env whose step runs in Python around the compiled controller
  (``loop.compiled_ticks`` and ``compiled_readout`` off: the env step before the compiled step);
- ``compiled``: one env, the default compiled step;
- ``batched``: 8 envs in the batched vector env (:class:`rcdpr_train.engines.vec.BatchedVecEnv`),
  whose cores step on every CPU;
- HalfCheetah-v5 with 1 and 8 envs (DummyVecEnv): a reference, not a target (it steps
  5 ``mj_step`` of a 9-DoF model, ours 50 of a 62-DoF model).

PyTorch runs on one thread, as ``rcdpr-train`` sets it (``torch_threads: 1``): its
threads would otherwise spin on the cores the batched env's threads step on (on 2 cores,
two PyTorch threads cost the batched run a third of its throughput). Prints env steps per
second, each over the ``python step`` run, and the learner's share of the wall time (what
is not spent collecting rollouts: the gradient epochs).
"""

from __future__ import annotations

import time
from typing import Any

import gymnasium as gym
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecEnv

import rcdpr_env
from rcdpr_env.envs.vector_env import CableTransportVectorEnv
from rcdpr_train.engines.vec import BatchedVecEnv

STEPS = 4096
SETTINGS: dict[str, Any] = {
    "n_steps": 256,
    "batch_size": 256,
    "n_epochs": 4,
    "policy_kwargs": {"net_arch": [64, 64]},
    "device": "cpu",
    "seed": 0,
}


class RolloutClock(BaseCallback):
    """Wall time spent collecting rollouts (from rollout start to rollout end)."""

    def __init__(self) -> None:
        super().__init__()
        self.collecting = 0.0
        self._start = 0.0

    def _on_rollout_start(self) -> None:
        self._start = time.perf_counter()

    def _on_rollout_end(self) -> None:
        self.collecting += time.perf_counter() - self._start

    def _on_step(self) -> bool:
        return True


def run(venv: VecEnv) -> tuple[float, float]:
    """Env steps per second of PPO, and the learner's share of the wall time."""
    model = PPO("MlpPolicy", venv, **SETTINGS)
    clock = RolloutClock()
    start = time.perf_counter()
    model.learn(total_timesteps=STEPS, callback=clock)
    elapsed = time.perf_counter() - start
    venv.close()
    return STEPS / elapsed, 1.0 - clock.collecting / elapsed


def ours(python_step: bool = False) -> gym.Env:
    env = gym.make(rcdpr_env.ENV_ID, task="balance")
    if python_step:
        core = env.unwrapped.core  # type: ignore[attr-defined]
        core.loop.compiled_ticks = core.compiled_readout = False
    return env


def main() -> None:
    torch.set_num_threads(1)
    batched = CableTransportVectorEnv(8, "balance", max_episode_steps=rcdpr_env.MAX_EPISODE_STEPS)
    runs = {
        ("balance, python step", 1): run(make_vec_env(lambda: ours(True), 1, seed=0)),
        ("balance, compiled", 1): run(make_vec_env(ours, 1, seed=0)),
        ("balance, batched", 8): run(BatchedVecEnv(batched)),
        ("HalfCheetah-v5", 1): run(make_vec_env(lambda: gym.make("HalfCheetah-v5"), 1, seed=0)),
        ("HalfCheetah-v5", 8): run(make_vec_env(lambda: gym.make("HalfCheetah-v5"), 8, seed=0)),
    }
    base = runs["balance, python step", 1][0]
    print(f"{'run':<24} {'n_envs':>6} {'steps/s':>9} {'/ python step':>14} {'learner share':>14}")
    for (name, n), (rate, learner) in runs.items():
        print(f"{name:<24} {n:>6} {rate:>9.0f} {rate / base:>14.2f} {learner:>14.0%}")


if __name__ == "__main__":
    main()
