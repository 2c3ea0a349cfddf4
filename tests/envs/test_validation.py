"""Bad env arguments are refused at construction, naming the field; what passes is
normalised, so nothing fails later. A property test draws argument mixes: each gives a
``ConfigError`` at construction or valid steps, never a late crash."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import rcdpr_env
from rcdpr_env.envs import CableTransportEnv
from rcdpr_env.envs.core import TransportCore
from rcdpr_env.validation import ConfigError

M = 8
INF = math.inf


@pytest.mark.parametrize(
    ("task", "overrides", "path"),
    [
        ("balance", {"max_rate": INF}, "task.max_rate"),
        ("balance", {"max_rate": "fast"}, "task.max_rate"),
        ("balance", {"max_rate": True}, "task.max_rate"),
        ("balance", {"max_rate": 1 + 2j}, "task.max_rate"),
        ("balance", {"reward_weights": {"alive": INF}}, "task.reward_weights.alive"),
        ("balance", {"wind_force_std": INF}, "task.wind_force_std"),
        ("balance", {"neighbours": 2.5}, "task.neighbours"),
        ("balance", {"num_drones": 8.5}, "task.num_drones"),
        ("balance", {"num_drones": "abc"}, "task.num_drones"),
        ("balance", {"control_ticks_per_step": 0}, "task.control_ticks_per_step"),
        ("balance", {"randomize": {"payload_mass": 1.0}}, "task.randomize.payload_mass"),
        ("balance", {"randomize": {"cable_length": -0.1}}, "task.randomize.cable_length"),
        ("balance", {"reference": {"amplitude": 1.0}}, "task.reference.amplitude"),
        ("balance", {"reference": {"period_range": [5.0]}}, "task.reference.period_range"),
        ("balance", {"reference": {"period_range": [9.0, 5.0]}}, "task.reference.period_range"),
        (
            "balance",
            {"reference": {"amplitude_pos": [0.1, INF, 0]}},
            "task.reference.amplitude_pos",
        ),
        ("balance", {"goal": {"radius_range": [0.6, 1.0]}}, "task.goal.radius_range"),
        ("balance", {"goal": 3}, "task.goal"),
        ("formation", {"goal": {"changes": 0}}, "task.goal.changes"),
        ("formation", {"goal": {"changes": 2.5}}, "task.goal.changes"),
        ("formation", {"goal": {"change_every": 0}}, "task.goal.change_every"),
        ("formation", {"goal": {"change_every": -1.0}}, "task.goal.change_every"),
        ("formation", {"goal": {"radius_range": [1]}}, "task.goal.radius_range"),
        ("formation", {"goal": {"targets": [1.0]}}, "task.goal.targets"),
        ("gap", {"reference": {"speed": 0}}, "task.reference.speed"),
        ("gap", {"goal": {"half_width": INF}}, "task.goal.half_width"),
        ("gap", {"goal": {"half_width": [0.8, 0.9, 1.0]}}, "task.goal.half_width"),
        ("gap", {"goal": {"width": 1.0}}, "task.goal.width"),
        ("gap", {"system_overrides": "backend=numpy"}, "task.system_overrides"),
    ],
)
def test_bad_value_is_refused_at_construction(task: str, overrides: dict, path: str) -> None:
    with pytest.raises(ConfigError) as err:
        TransportCore(task, **overrides)
    assert err.value.path == path, str(err.value)


def test_numeric_strings_are_normalised_to_numbers() -> None:
    """YAML 1.1 reads ``5e-1`` as a string; what validation accepts is stored as a float."""
    core = TransportCore("formation", max_rate="5e-1", goal={"change_every": "4e0"})
    assert core.task.max_rate == 0.5 and isinstance(core.task.max_rate, float)
    core.reset(np.random.default_rng(0))
    assert core.scene.goal.change_every == 4.0
    out = core.step(np.full((M, 2), 0.3))
    assert np.isfinite(out.observations).all()


@pytest.mark.parametrize(
    "overrides, path",
    [
        ({"action_delay_steps": "2"}, "task.action_delay_steps"),
        ({"neighbours": "2"}, "task.neighbours"),
        ({"control_ticks_per_step": "5"}, "task.control_ticks_per_step"),
        ({"num_drones": "8"}, "task.num_drones"),
        ({"goal": {"changes": "3"}}, "task.goal.changes"),
    ],
)
def test_integer_settings_refuse_strings(overrides: dict, path: str) -> None:
    """Every YAML reads ``2`` as an integer: a string for an integer setting is a mistake,
    refused naming the field (numbers keep their YAML 1.1 leniency, above)."""
    task = "formation" if "goal" in overrides else "balance"
    with pytest.raises(ConfigError, match="got the string") as err:
        TransportCore(task, **overrides)
    assert err.value.path == path


@pytest.mark.parametrize("bad", [np.full((M, 2), 0.1 + 0.1j), np.full((M, 2), "a")])
def test_complex_or_text_actions_raise(bad: np.ndarray) -> None:
    env = CableTransportEnv("balance")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action must be real numbers"):
        env.step(bad.reshape(-1))
    penv = rcdpr_env.parallel_env()
    penv.reset(seed=0)
    actions: dict[str, Any] = {a: np.zeros(2) for a in penv.agents}
    actions["drone_3"] = bad[0]
    with pytest.raises(ValueError, match="action for drone_3 must be real numbers"):
        penv.step(actions)


VALUES = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=32),
    st.integers(-3, 20),
    st.sampled_from(["0.5", "5e-1", "abc", "", None, True, [0.5], {"a": 1}, 1j]),
)
FIELDS = st.sampled_from(
    [
        "max_rate",
        "max_offset",
        "offset_gain",
        "neighbours",
        "num_drones",
        "action_time_constant",
        "wind_force_std",
        "observation_noise_std",
        "action_delay_steps",
        "control_ticks_per_step",
    ]
)
NESTED = st.sampled_from(
    [
        ("goal", "changes"),
        ("goal", "change_every"),
        ("goal", "radius_range"),
        ("reference", "ramp_time"),
        ("reference", "period_range"),
        ("termination", "slack_time"),
        ("randomize", "payload_mass"),
        ("reward_weights", "tracking"),
    ]
)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    task=st.sampled_from(["balance", "formation"]),
    flat=st.dictionaries(FIELDS, VALUES, max_size=3),
    nested=st.lists(st.tuples(NESTED, VALUES), max_size=2),
)
def test_any_argument_mix_fails_at_construction_or_runs(
    task: str, flat: dict[str, Any], nested: list[tuple[tuple[str, str], Any]]
) -> None:
    overrides: dict[str, Any] = dict(flat)
    for (section, key), value in nested:
        overrides.setdefault(section, {})[key] = value
    try:
        core = TransportCore(task, **overrides)
    except ConfigError:
        return
    obs, _ = core.reset(np.random.default_rng(0))
    assert np.isfinite(obs).all()
    for _ in range(3):
        out = core.step(np.full((core.num_agents, 2), 0.5))
        assert np.isfinite(out.observations).all() and math.isfinite(out.reward)
        if out.terminated:
            break
