"""The PettingZoo env as an RLlib multi-agent env, registered so that any worker can make it.

:func:`register` registers :data:`ENV_NAME` with Ray Tune's registry. The creator is a
function of this module, which Ray sends to its workers by reference: a fresh worker
process on any node imports ``rcdpr_env`` when it unpickles it, with no user code. The
``env_config`` are the env's keywords (``rcdpr_env.parallel_env(task=..., **config)``);
``with_state: true`` gives every drone ``[own obs | state]`` (the global state after its
own observation) for a centralised critic, as :mod:`rcdpr_agents.mappo` does for SB3.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo.utils.wrappers import BaseParallelWrapper
from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv
from ray.tune.registry import register_env

import rcdpr_env
from rcdpr_env.envs.scenes import DEFAULT_TASK

ENV_NAME = "rcdpr_env/CableTransport-multiagent"


class WithState(BaseParallelWrapper):
    """Each agent observes its own observation followed by the env's ``state()``."""

    def __init__(self, env: Any) -> None:
        super().__init__(env)
        state = env.state_space
        self._spaces = {
            agent: spaces.Box(
                np.concatenate([env.observation_space(agent).low, state.low]),
                np.concatenate([env.observation_space(agent).high, state.high]),
                dtype=np.float32,
            )
            for agent in env.possible_agents
        }

    def observation_space(self, agent: str) -> spaces.Box:
        return self._spaces[agent]

    def _with_state(self, observations: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        state = np.asarray(self.env.state(), dtype=np.float32)
        return {
            a: np.concatenate([np.asarray(o, np.float32), state]) for a, o in observations.items()
        }

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        observations, infos = self.env.reset(seed=seed, options=options)
        return self._with_state(observations), infos

    def step(self, actions: dict) -> tuple[dict, dict, dict, dict, dict]:
        observations, rewards, terminations, truncations, infos = self.env.step(actions)
        return self._with_state(observations), rewards, terminations, truncations, infos


def make_env(config: dict[str, Any]) -> ParallelPettingZooEnv:
    """The creator :func:`register` registers: ``config`` holds ``task``, optionally
    ``with_state``, and the env's keywords."""
    settings = dict(config)
    task = settings.pop("task", DEFAULT_TASK)
    with_state = bool(settings.pop("with_state", False))
    env = rcdpr_env.parallel_env(task, **settings)
    return ParallelPettingZooEnv(WithState(env) if with_state else env)


def register() -> str:
    """Register :data:`ENV_NAME` (idempotent) and return it."""
    register_env(ENV_NAME, make_env)
    return ENV_NAME
