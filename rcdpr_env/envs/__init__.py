"""Gymnasium and PettingZoo environments over one shared :class:`TransportCore`."""

from rcdpr_env.envs.gym_env import CableTransportEnv
from rcdpr_env.envs.parallel_env import CableTransportParallelEnv

__all__ = ["CableTransportEnv", "CableTransportParallelEnv"]
