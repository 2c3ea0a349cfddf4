"""Policies that choose the internal motions (baselines and learned).

A :class:`~rcdpr_agents.base.Policy` maps the per-agent observations ``(m, obs_dim)`` (and,
for model-based baselines, the privileged :class:`~rcdpr_env.envs.core.TransportCore`)
to actions ``(m, 2)``; :mod:`rcdpr_agents.base` converts to and from the Gymnasium and
PettingZoo forms and runs episodes on a core.
"""

from rcdpr_agents.base import (
    EpisodeStats,
    Policy,
    gym_action,
    observations_from_gym,
    observations_from_parallel,
    parallel_actions,
    run_episode,
    tension_balance_cost,
)
from rcdpr_agents.baselines import (
    BASELINES,
    FixedFrame,
    ShrinkBloom,
    ZeroWorld,
    baselines_for,
    default_lead,
    make_baseline,
    rates_to_actions,
)
from rcdpr_agents.feedback import FaultBloom, RadiusFeedback, TensionFeedback
from rcdpr_agents.greedy import GreedyTension

__all__ = [
    "BASELINES",
    "EpisodeStats",
    "FaultBloom",
    "FixedFrame",
    "GreedyTension",
    "Policy",
    "RadiusFeedback",
    "ShrinkBloom",
    "TensionFeedback",
    "ZeroWorld",
    "baselines_for",
    "default_lead",
    "gym_action",
    "make_baseline",
    "observations_from_gym",
    "observations_from_parallel",
    "parallel_actions",
    "rates_to_actions",
    "run_episode",
    "tension_balance_cost",
]
