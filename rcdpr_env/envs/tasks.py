"""Task configuration of the learning environments: balance, formation, gap.

Each task has a YAML file ``configs/tasks/NAME.yaml`` (its ``default_config``);
keyword overrides given to ``gymnasium.make`` / ``rcdpr_env.parallel_env`` are merged
into it (nested mappings merge key by key). Unknown keys and out-of-range values raise
:class:`rcdpr_env.config.ConfigError` naming the field (``task.reward_weights.foo``).
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any

from rcdpr_env import MAX_EPISODE_STEPS
from rcdpr_env.config import config_dir
from rcdpr_env.envs.rewards import TERMS
from rcdpr_env.envs.scenes import SCENES
from rcdpr_env.validation import (
    ConfigError,
    check_keys,
    choice,
    integer,
    load_yaml,
    number,
    positive,
    store,
)

TASKS = tuple(SCENES)
"""The task names: the scene registry's (:data:`rcdpr_env.envs.scenes.SCENES`)."""

ACTION_MODES = ("rate", "offset", "polar_rate")
"""``action_mode``: the action is the cable's rotation rate; or its target deviation from
the rest direction, turned into a rate by a proportional law; or, ``polar_rate``, a rate
of its polar angle and a target azimuth offset (see the env card)."""

ACTION_INTERFACE_KEYS = ("action_mode", "max_offset", "offset_gain")
"""Task keys that change only how an action is read, not the task (physics, reward, limits)."""

AGENT_REWARDS = ("team", "local")
"""``agent_reward``: every agent gets the team reward, or its own share of it
(:func:`rcdpr_env.envs.rewards.agent_rewards`, whose mean is the team reward)."""

RANDOMIZE_LIMITS = {
    "payload_mass": 0.9,
    "payload_com": 1.0,
    "payload_inertia": 0.9,
    "cable_length": 0.9,
}
"""Largest ``randomize`` spread admitted: relative for mass, inertia and cable length (1 or
more would draw a zero or negative value at some reset), metres for the centre of mass
(clipped into the box). Spreads that keep the nominal strategies feasible are far smaller
(``benchmarks/randomization_ranges.py``; the controller knows the nominal payload)."""

REWARD_TERMS = tuple(TERMS)
"""Named reward terms; ``info["reward_<term>"]`` is each weighted term, summing to the reward."""


def parse_reward_weights(weights: object, path: str) -> dict[str, float]:
    """Reward term -> weight: terms of :data:`REWARD_TERMS`, weights finite and >= 0;
    errors name ``path`` (the task's ``reward_weights``, an ARS search's)."""
    if not isinstance(weights, Mapping):
        raise ConfigError(path, f"must be a mapping, got {weights!r}")
    check_keys(weights, set(REWARD_TERMS), path)
    return {
        key: positive(value, f"{path}.{key}", allow_zero=True) for key, value in weights.items()
    }


@dataclass(frozen=True)
class TerminationConfig:
    """When an episode ends early (each reason is reported in ``info``)."""

    slack_tension: float = 0.02  # N: a measured tension below this counts as slack
    slack_time: float = 0.25  # s of continuous slack before the episode ends
    infeasible_time: float = 0.25  # s of continuous infeasible tension distribution
    max_position_error: float = 0.5  # m
    max_rotation_error: float = 0.8  # rad (about 45°)
    min_drone_distance: float = 0.0  # m; 0 means twice the drone radius

    def __post_init__(self) -> None:
        for f in fields(self):
            allow_zero = f.name == "min_drone_distance"
            value = positive(getattr(self, f.name), f"task.termination.{f.name}", allow_zero)
            store(self, f.name, value)


@dataclass(frozen=True)
class TaskConfig:
    """Everything that defines a learning task on top of a system config.

    ``reference`` is a spec for the payload reference (see :mod:`rcdpr_env.envs.scenes`);
    ``goal`` holds the task's goal parameters (formation radius schedule, window).
    """

    name: str
    system: str = "default"
    system_overrides: tuple[str, ...] = ()
    num_drones: int | None = None
    control_ticks_per_step: int = 5
    max_rate: float = 0.5  # rad/s at action magnitude 1
    action_frame: str = "payload"
    action_time_constant: float = 0.15  # s
    action_mode: str = "rate"  # rate | offset | polar_rate (ACTION_MODES)
    max_offset: float = 0.5  # rad, offset deviation at |action| = 1 (polar_rate: azimuth arc)
    offset_gain: float = 2.0  # 1/s, rate = gain × (angle to the target offset)
    neighbours: int = 2
    reference: Mapping[str, Any] = field(default_factory=dict)
    goal: Mapping[str, Any] = field(default_factory=dict)
    reward_weights: Mapping[str, float] = field(default_factory=dict)
    agent_reward: str = "team"  # per-agent rewards: the team's, or each drone's own share
    termination: TerminationConfig = field(default_factory=TerminationConfig)
    randomize: Mapping[str, float] = field(default_factory=dict)
    wind_force_std: float = 0.0  # N, Ornstein-Uhlenbeck gusts on drones and payload
    wind_time_constant: float = 1.0  # s
    observation_noise_std: float = 0.0  # added to the (scaled) observations
    action_delay_steps: int = 0

    def __post_init__(self) -> None:
        choice(self.name, TASKS, "task.name")
        if not isinstance(self.system, str):
            raise ConfigError("task.system", f"must be a system config name, got {self.system!r}")
        if self.num_drones is not None:
            store(self, "num_drones", integer(self.num_drones, "task.num_drones", 3, 16))
        ticks = integer(self.control_ticks_per_step, "task.control_ticks_per_step", 1, 100)
        store(self, "control_ticks_per_step", ticks)
        choice(self.action_frame, ("payload", "world"), "task.action_frame")
        choice(self.action_mode, ACTION_MODES, "task.action_mode")
        choice(self.agent_reward, AGENT_REWARDS, "task.agent_reward")
        for name in ("max_rate", "action_time_constant", "offset_gain", "wind_time_constant"):
            store(self, name, positive(getattr(self, name), f"task.{name}"))
        for name in ("wind_force_std", "observation_noise_std"):
            store(self, name, positive(getattr(self, name), f"task.{name}", allow_zero=True))
        max_offset = number(self.max_offset, "task.max_offset")
        if not 0.0 < max_offset <= 1.0:
            raise ConfigError("task.max_offset", f"must be in (0, 1] rad, got {max_offset:g}")
        store(self, "max_offset", max_offset)
        store(self, "neighbours", integer(self.neighbours, "task.neighbours", 0, 15))
        store(
            self,
            "action_delay_steps",
            integer(self.action_delay_steps, "task.action_delay_steps", 0, MAX_EPISODE_STEPS),
        )
        for name in ("reference", "goal", "reward_weights", "randomize"):
            if not isinstance(getattr(self, name), Mapping):
                raise ConfigError(f"task.{name}", f"must be a mapping, got {getattr(self, name)!r}")
        store(
            self, "reward_weights", parse_reward_weights(self.reward_weights, "task.reward_weights")
        )
        check_keys(self.randomize, set(RANDOMIZE_LIMITS), "task.randomize")
        spreads = {}
        for key, value in self.randomize.items():
            spread = positive(value, f"task.randomize.{key}", allow_zero=True)
            if spread > RANDOMIZE_LIMITS[key]:
                raise ConfigError(
                    f"task.randomize.{key}",
                    f"must be in [0, {RANDOMIZE_LIMITS[key]:g}], got {spread:g}",
                )
            spreads[key] = spread
        store(self, "randomize", spreads)

    def weight(self, term: str) -> float:
        """Weight of a reward term (0 when the task leaves it out)."""
        return float(self.reward_weights.get(term, 0.0))


def _merge(base: dict[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    out = copy.deepcopy(base)
    for key, value in overrides.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = _merge(dict(out[key]), value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def default_task_dict(task: str) -> dict[str, Any]:
    """The raw defaults of ``task`` from ``configs/tasks/TASK.yaml``."""
    if task not in TASKS:
        raise ConfigError("task", f"must be one of {TASKS}, got {task!r}")
    data = load_yaml((config_dir() / "tasks" / f"{task}.yaml").read_text())
    return dict(data.get("task", data))


def _override_list(value: Any, path: str) -> list[str]:
    """``key=value`` strings of a ``system_overrides`` entry (None: none)."""
    if value is None:
        return []
    if isinstance(value, (str, bytes)) or not isinstance(value, (list, tuple)):
        raise ConfigError(path, f"must be a list of 'key=value' strings, got {value!r}")
    for item in value:
        if not isinstance(item, str) or "=" not in item:
            raise ConfigError(path, f"entries must be 'key=value' strings, got {item!r}")
    return list(value)


def make_task_config(task: str, overrides: Mapping[str, Any] | None = None) -> TaskConfig:
    """Defaults of ``task`` merged with ``overrides``; validated."""
    if overrides and "name" in overrides:
        raise ConfigError("task.name", "is chosen by the task argument, not an override")
    defaults = default_task_dict(task)
    system_overrides = [
        *_override_list(defaults.get("system_overrides"), "task.system_overrides"),
        *_override_list((overrides or {}).get("system_overrides"), "task.system_overrides"),
    ]
    data = _merge(defaults, overrides or {})
    data["system_overrides"] = system_overrides
    data["name"] = task
    allowed = {f.name for f in fields(TaskConfig)}
    check_keys(data, allowed, "task", note=", an unexpected keyword argument")
    term = data.pop("termination", {}) or {}
    check_keys(term, {f.name for f in fields(TerminationConfig)}, "task.termination")
    data["system_overrides"] = tuple(data["system_overrides"])
    return TaskConfig(termination=TerminationConfig(**term), **data)
