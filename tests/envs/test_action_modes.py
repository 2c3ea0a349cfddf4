"""``action_mode: offset``: the action is a target deviation of each cable from its rest
direction, turned into an internal-motion rate. Oracles: spherical geometry of the target
(polar angle and azimuth arc reached), ω ⊥ n, the rate cap, and eq. (29) for the zero
action (cables fixed in the payload frame)."""

from __future__ import annotations

import numpy as np
import pytest

from rcdpr_env.config import ConfigError
from rcdpr_env.envs.core import TransportCore
from rcdpr_env.envs.terminations import termination_reason


def _local_dirs(core: TransportCore) -> np.ndarray:
    return core.loop.n_ref @ core.loop.reference_now().rotation


def _angles(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return np.arccos(np.clip(n[:, 2], -1, 1)), np.arctan2(n[:, 1], n[:, 0])


def _worst_rest_deviation(mode: str) -> float:
    core = TransportCore("balance", action_mode=mode)
    core.reset(np.random.default_rng(2))
    worst = 0.0
    for _ in range(200):
        out = core.step(np.zeros((8, 2)))
        assert not out.terminated
        worst = max(worst, float(np.abs(_local_dirs(core) - core.rest_dirs).max()))
    return worst


def test_zero_action_keeps_the_cables_fixed_in_the_payload_frame() -> None:
    """Eq. (29) as the rate mode's zero action realises it (the rate filter lags the
    payload's rotation by ~1e-3 rad) is the oracle: the offset mode's zero action holds
    the rest directions at least as closely, since it steers back onto them."""
    rate, offset = _worst_rest_deviation("rate"), _worst_rest_deviation("offset")
    assert rate < 2e-3
    assert offset <= rate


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
    polar0, az0 = _angles(core.rest_dirs)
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
        omega = core.target_rates(actions)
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
