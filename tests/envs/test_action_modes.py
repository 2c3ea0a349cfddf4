"""``action_mode: offset``: the action is a target deviation of each cable from its rest
direction, turned into an internal-motion rate; ``polar_rate``: a polar-angle rate and an
azimuth offset. Oracles: spherical geometry of the target (polar angle and azimuth arc
reached), the polar angle's and azimuth's time derivatives from ṅ = ω × n, ω ⊥ n, the
rate cap, and eq. (29) for the zero action (cables fixed in the payload frame)."""

from __future__ import annotations

import numpy as np
import pytest

from rcdpr_env.envs.core import TransportCore
from rcdpr_env.envs.terminations import termination_reason
from rcdpr_env.validation import ConfigError


def _local_dirs(core: TransportCore) -> np.ndarray:
    return core.loop.n_ref @ core.loop.reference_now().rotation


def _angles(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return np.arccos(np.clip(n[:, 2], -1, 1)), np.arctan2(n[:, 1], n[:, 0])


def _worst_rest_deviation(mode: str, task: str = "balance") -> float:
    core = TransportCore(task, action_mode=mode)
    core.reset(np.random.default_rng(2))
    worst = 0.0
    for _ in range(200):
        out = core.step(np.zeros((8, 2)))
        assert not out.terminated
        worst = max(
            worst, float(np.abs(_local_dirs(core) - np.asarray(core.system.cable_dirs)).max())
        )
    return worst


def test_zero_action_keeps_the_cables_fixed_in_the_payload_frame() -> None:
    """Eq. (29) as the rate mode's zero action realises it (the rate filter lags the
    payload's rotation by ~1e-3 rad) is the oracle: the offset mode's zero action holds
    the rest directions at least as closely, since it steers back onto them."""
    rate, offset = _worst_rest_deviation("rate"), _worst_rest_deviation("offset")
    assert rate < 2e-3
    assert offset <= rate


@pytest.mark.parametrize("task", ["balance", "formation"])
def test_polar_rate_zero_action_keeps_the_cables_fixed_in_the_payload_frame(task: str) -> None:
    """Its polar channel is the rate mode's (same lag); its azimuth is steered back."""
    assert _worst_rest_deviation("polar_rate", task) <= 1.05 * _worst_rest_deviation("rate", task)


def test_polar_rate_turns_the_polar_angle_at_the_commanded_rate() -> None:
    """A constant action: each polar angle moves at ``max_rate · a_1`` after the rate
    filter's ramp lag of 2τ (critically damped, time constant τ), and each azimuth
    settles at the rest azimuth moved by ``max_offset · a_0`` of arc."""
    core = TransportCore("formation", action_mode="polar_rate", max_offset=0.4)
    core.reset(np.random.default_rng(0))
    rng = np.random.default_rng(1)
    action = np.stack([np.full(8, 0.2), rng.uniform(-0.35, -0.25, 8)], axis=1)  # a shrink
    steps = 60  # 3 s
    for _ in range(steps):
        out = core.step(action)
        assert not out.terminated, termination_reason(out.info)
    polar0, az0 = _angles(np.asarray(core.system.cable_dirs))
    polar, az = _angles(_local_dirs(core))
    task = core.task
    moving = steps * core.step_dt - 2.0 * task.action_time_constant
    np.testing.assert_allclose(polar - polar0, task.max_rate * action[:, 1] * moving, atol=3e-3)
    arc = np.angle(np.exp(1j * (az - az0))) * np.sin(polar0)
    np.testing.assert_allclose(arc, 0.4 * action[:, 0], atol=3e-3)


def test_polar_rate_target_rates_move_polar_angle_and_azimuth_as_defined() -> None:
    """The instantaneous target ω on random directions and actions: with ṅ = ω × n,
    dθ/dt = −ṅ_z / sin θ is ``max_rate · a_1`` and dφ/dt is ``offset_gain`` × the wrapped
    azimuth error (the speed sin θ · dφ/dt capped at ``max_rate``); ω ⊥ n."""
    core = TransportCore("balance", action_mode="polar_rate", action_frame="world")
    rng = np.random.default_rng(2)
    task = core.task
    for _ in range(50):
        n = rng.normal(size=(8, 3))
        n[:, 2] = -np.abs(n[:, 2]) - 0.3  # away from the vertical, where φ is defined
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        core.loop.n_ref = n
        actions = rng.uniform(-1, 1, (8, 2))
        omega = core.actions.target_rates(core.frame_directions(), actions)
        n_dot = np.cross(omega, n)
        sin_polar = np.hypot(n[:, 0], n[:, 1])
        np.testing.assert_allclose(-n_dot[:, 2] / sin_polar, task.max_rate * actions[:, 1])
        target = core.actions.rest_azimuth + task.max_offset * actions[:, 0] / np.sin(
            core.actions.rest_polar
        )
        error = np.angle(np.exp(1j * (target - np.arctan2(n[:, 1], n[:, 0]))))
        speed = np.clip(task.offset_gain * error * sin_polar, -task.max_rate, task.max_rate)
        azimuth_rate = (n[:, 0] * n_dot[:, 1] - n[:, 1] * n_dot[:, 0]) / sin_polar**2
        np.testing.assert_allclose(azimuth_rate * sin_polar, speed, atol=1e-12)
        assert np.abs(np.sum(omega * n, axis=1)).max() < 1e-12


@pytest.mark.parametrize("task", ["balance", "gap"])
def test_constant_action_reaches_its_target_direction(task: str) -> None:
    core = TransportCore(task, action_mode="offset", max_offset=0.4)
    core.reset(np.random.default_rng(0))
    rng = np.random.default_rng(1)
    # One azimuth turn for all (neighbours keep their spacing), a different tilt each.
    action = np.stack([np.full(8, 0.2), rng.uniform(0.0, 0.5, 8)], axis=1)
    for _ in range(120):  # 6 s: several gain time constants
        out = core.step(action)
        assert not out.terminated, termination_reason(out.info)
    polar0, az0 = _angles(np.asarray(core.system.cable_dirs))
    polar, az = _angles(_local_dirs(core))
    np.testing.assert_allclose(polar - polar0, 0.4 * action[:, 1], atol=2e-3)
    arc = np.angle(np.exp(1j * (az - az0))) * np.sin(polar0)
    np.testing.assert_allclose(arc, 0.4 * action[:, 0], atol=2e-3)


def test_target_rates_are_internal_motions_within_the_rate_cap() -> None:
    core = TransportCore("balance", action_mode="offset", max_rate=0.3)
    core.reset(np.random.default_rng(3))
    rng = np.random.default_rng(4)
    for _ in range(20):
        actions = rng.uniform(-1, 1, (8, 2))
        omega = core.actions.target_rates(core.frame_directions(), actions)
        n = _local_dirs(core)
        assert np.abs(np.sum(omega * n, axis=1)).max() < 1e-12
        assert np.linalg.norm(omega, axis=1).max() <= 0.3 + 1e-12
        core.step(actions * 0.2)


@pytest.mark.parametrize(
    ("overrides", "field"),
    [
        ({"action_mode": "torque"}, "task.action_mode"),
        ({"max_offset": 0.0}, "task.max_offset"),
        ({"max_offset": 1.5}, "task.max_offset"),
        ({"offset_gain": -1.0}, "task.offset_gain"),
    ],
)
def test_bad_offset_settings_name_the_field(overrides: dict, field: str) -> None:
    with pytest.raises(ConfigError, match=field.replace(".", r"\.")):
        TransportCore("balance", **overrides)
