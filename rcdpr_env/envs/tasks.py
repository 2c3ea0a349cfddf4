"""Task configuration of the learning environments, and the system each task runs on.

A task's settings are ``configs/tasks/defaults.yaml`` (what every task shares) merged with
the task's own YAML (its registered file, :func:`rcdpr_env.envs.scenes.task_spec`), then
with the keyword overrides given to ``gymnasium.make`` / ``rcdpr_env.parallel_env``
(nested mappings merge key by key; ``system_overrides`` lists add up). Those two files are
the one place every default lives: :class:`TaskConfig` has none. Unknown keys and
out-of-range values raise :class:`rcdpr_env.validation.ConfigError` naming the field
(``task.reward_weights.foo``).
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

from rcdpr_env import MAX_EPISODE_STEPS
from rcdpr_env.config import SystemConfig, config_dir, load_system_config
from rcdpr_env.envs.rewards import TERMS
from rcdpr_env.envs.scenes import DEFAULT_TASK, task_names, task_spec
from rcdpr_env.sim.model import GeometryError, check_geometry
from rcdpr_env.validation import (
    ConfigError,
    check_keys,
    choice,
    integer,
    load_yaml,
    number,
    parse_override,
    positive,
    store,
)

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

    slack_tension: float  # N: a measured tension below this counts as slack
    slack_time: float  # s of continuous slack before the episode ends
    infeasible_time: float  # s of continuous infeasible tension distribution
    max_position_error: float  # m
    max_rotation_error: float  # rad
    min_drone_distance: float  # m; 0 means twice the drone radius

    def __post_init__(self) -> None:
        for f in fields(self):
            allow_zero = f.name == "min_drone_distance"
            value = positive(getattr(self, f.name), f"task.termination.{f.name}", allow_zero)
            store(self, f.name, value)


@dataclass(frozen=True)
class TaskConfig:
    """Everything that defines a learning task on top of a system config.

    ``reference`` is a spec for the payload reference (see :mod:`rcdpr_env.envs.scenes`);
    ``goal`` holds the task's goal parameters (formation radius schedule, window). What
    each field means, and its default, is in ``configs/tasks/defaults.yaml``.
    """

    name: str
    system: str
    system_overrides: tuple[str, ...]
    num_drones: int | None
    control_ticks_per_step: int
    max_rate: float  # rad/s at action magnitude 1
    action_frame: str
    action_time_constant: float  # s
    action_mode: str  # ACTION_MODES
    max_offset: float  # rad
    offset_gain: float  # 1/s
    neighbours: int
    reference: Mapping[str, Any]
    goal: Mapping[str, Any]
    reward_weights: Mapping[str, float]
    disturbance: Mapping[str, Any]  # what goes wrong, read by the task's scene
    agent_reward: str  # AGENT_REWARDS
    termination: TerminationConfig
    randomize: Mapping[str, float]
    wind_force_std: float  # N
    wind_time_constant: float  # s
    observation_noise_std: float
    action_delay_steps: int

    def __post_init__(self) -> None:
        choice(self.name, task_names(), "task.name")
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
        for name in ("reference", "goal", "reward_weights", "randomize", "disturbance"):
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
        measured = task_spec(self.name).scene.measured_randomize
        for key, spread in spreads.items():
            if measured is not None and spread > measured.get(key, 0.0):
                raise ConfigError(
                    f"task.randomize.{key}",
                    f"must be in [0, {measured.get(key, 0.0):g}] on {self.name!r}: its baselines "
                    f"and oracle were measured up to there, got {spread:g}",
                )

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


def _read_task_yaml(path: Any) -> dict[str, Any]:
    data = load_yaml(path.read_text()) or {}
    section = data.get("task", data) if isinstance(data, Mapping) else data
    if not isinstance(section, Mapping):
        raise ConfigError("task", f"{path} must hold a mapping of settings")
    return dict(section)


def default_task_dict(task: str) -> dict[str, Any]:
    """The raw settings of ``task``: ``configs/tasks/defaults.yaml`` with the task's own
    YAML merged in (its ``system_overrides`` added to the shared ones). A task YAML with
    ``extends: OTHER`` starts from OTHER's settings instead (a variation of a task)."""
    return _task_settings(task, ())


def _task_settings(task: str, seen: tuple[str, ...]) -> dict[str, Any]:
    own = _read_task_yaml(task_spec(task).config)
    base = own.pop("extends", None)
    if base is None:
        parent = _read_task_yaml(config_dir() / "tasks" / "defaults.yaml")
    elif base in (*seen, task):
        raise ConfigError("task.extends", f"{task!r} extends itself through {[*seen, base]}")
    else:
        parent = _task_settings(task_spec(base).scene.task, (*seen, task))
    merged = _merge(parent, own)
    merged["system_overrides"] = [
        *_override_list(parent.get("system_overrides"), "task.system_overrides"),
        *_override_list(own.get("system_overrides"), "task.system_overrides"),
    ]
    return merged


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


def make_task_config(
    task: str | None = None, overrides: Mapping[str, Any] | None = None
) -> TaskConfig:
    """Defaults of ``task`` (None: :data:`~rcdpr_env.envs.scenes.DEFAULT_TASK`) merged with
    ``overrides``; validated."""
    task = DEFAULT_TASK if task is None else task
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
    term = data.pop("termination", None) or {}
    term_fields = {f.name for f in fields(TerminationConfig)}
    check_keys(term, term_fields, "task.termination", required=term_fields)
    missing = sorted(allowed - {"termination"} - set(data))
    if missing:
        raise ConfigError(f"task.{missing[0]}", "missing (configs/tasks/defaults.yaml gives it)")
    data["system_overrides"] = tuple(data["system_overrides"])
    return TaskConfig(termination=TerminationConfig(**term), **data)


# Cable twists tried, largest first, when a team size makes neighbouring drones overlap.
_FALLBACK_TWISTS_DEG = (5.0, 2.5, 1.25)


def _fits(cfg: SystemConfig) -> bool:
    try:
        check_geometry(cfg)
    except GeometryError:
        return False
    return True


def task_system(task: TaskConfig) -> SystemConfig:
    """The system config a task runs on: its ``system`` with the task's overrides and
    team size (fitted so that neighbouring drones stay apart), checked against the task."""
    # Parsed once, keys without the optional "system." prefix, so that what the user set
    # is recognised however it was spelled.
    overrides: dict[str, object] = {}
    for text in task.system_overrides:
        key, value = parse_override(text)
        overrides[key.removeprefix("system.")] = value
    if task.num_drones is None:
        return _checked(task, load_system_config(task.system, overrides))
    given = set(overrides)
    overrides["team.num_drones"] = int(task.num_drones)
    if int(task.num_drones) < 6 and "task_dofs" not in given:
        overrides["task_dofs"] = ["x", "y", "z"]  # 6 DoF need at least 6 cables
    cfg = load_system_config(task.system, overrides)
    if "team.cable_twist_deg" in given or _fits(cfg):
        return _checked(task, cfg)
    # The ring layout alternates the cable azimuths by ±twist, so with more drones than
    # the system was drawn for (default: 8 at 10°; overlap from m = 10 on) neighbours
    # collide: use the largest smaller twist that keeps them apart (some twist is kept
    # for the yaw moment). If none does, building the model raises the original error.
    for twist in _FALLBACK_TWISTS_DEG:
        try:
            candidate = load_system_config(
                task.system, {**overrides, "team.cable_twist_deg": twist}
            )
        except ConfigError:  # e.g. an explicit layout, which has no twist
            break
        if _fits(candidate):
            return _checked(task, candidate)
    return _checked(task, cfg)


def _checked(task: TaskConfig, system: SystemConfig) -> SystemConfig:
    """``system`` once the task's settings that depend on it fit it: the neighbours a
    drone observes, and every rate and time constant against the step it is integrated
    with."""
    m = system.num_drones
    if task.neighbours > m - 1:
        raise ConfigError(
            "task.neighbours", f"must be <= num_drones - 1 = {m - 1}, got {task.neighbours}"
        )
    control_dt = system.timing.control_dt
    # The rate filter is a semi-implicit Euler step of a critically damped 2nd-order
    # system (rcdpr_env.sim.strategies.FilteredRates); its eigenvalues 1 - 2 dt/tau and
    # about 1 stay real and >= 0, i.e. the filter never rings or diverges, for dt <= tau/2.
    if task.action_time_constant < 2 * control_dt - 1e-12:
        raise ConfigError(
            "task.action_time_constant",
            f"must be >= 2 x control_dt = {2 * control_dt:g} s (the rate filter's step "
            f"is stable and does not ring below that ratio), got {task.action_time_constant:g}",
        )
    # The offset and polar-rate laws command gain x angle for one env step: above
    # 1 / step_dt one step turns a cable past its target.
    step_dt = control_dt * task.control_ticks_per_step
    if task.offset_gain * step_dt > 1.0 + 1e-12:
        raise ConfigError(
            "task.offset_gain",
            f"must be <= 1 / step_dt = {1 / step_dt:g} 1/s (one env step must not turn a "
            f"cable past its target), got {task.offset_gain:g}",
        )
    return system
