"""The fault-bloom law: what it reads, what it commands, where the cables end up."""

from __future__ import annotations

import numpy as np
import pytest

from rcdpr_agents import FaultBloom, make_baseline
from rcdpr_agents.feedback import FAULT_SEVERITY_ENTRY
from rcdpr_env.envs.core import TransportCore

FAULT = {"fault_time": 2.0, "share": [0.05, 0.05]}  # a known fault: at 2 s, severity 0.95


def test_offset_targets_follow_the_broadcast_severity_only() -> None:
    """Offset interface: zero before the fault; after it (0, gain · severity / max_offset)
    for every drone, whatever the rest of the observation says."""
    core = TransportCore("drone_fault", action_mode="offset", disturbance=FAULT)
    obs, _ = core.reset(np.random.default_rng(1))
    law = FaultBloom(gain=0.2)
    np.testing.assert_array_equal(law.act(obs, core), 0.0)
    obs = np.random.default_rng(2).uniform(-1, 1, obs.shape).astype(np.float32)
    obs[:, FAULT_SEVERITY_ENTRY] = 0.95
    expected = np.zeros((core.num_agents, 2))
    expected[:, 1] = 0.2 * np.float32(0.95) / core.task.max_offset
    np.testing.assert_allclose(law.act(obs, core), expected, rtol=1e-12)


def test_as_a_baseline_it_blooms_every_cable_by_gain_times_severity() -> None:
    """Rate interface: 3 s after the fault every cable's polar angle from the action
    frame's z axis is its rest angle plus 0.2 · 0.95 rad (the geometry from the cable
    directions themselves), and none moved before the fault."""
    core = TransportCore("drone_fault", disturbance=FAULT)
    policy = make_baseline("fault-bloom", "drone_fault")
    obs, _ = core.reset(np.random.default_rng(3))
    policy.reset(core, 3)

    def polar() -> np.ndarray:
        return np.arccos(np.clip(core.frame_directions()[:, 2], -1.0, 1.0))

    rest = polar()
    while core.loop.sim.time < 5.0:
        if core.loop.sim.time < 1.9:
            np.testing.assert_allclose(polar(), rest, atol=5e-3)  # at rest, but for its lag
        out = core.step(policy.act(obs, core))
        obs = out.observations
        assert out.info.get("termination_reason") is None
    np.testing.assert_allclose(polar(), rest + 0.2 * 0.95, atol=5e-3)  # within the lag


def test_refuses_interfaces_it_has_no_targets_in_and_bad_gains() -> None:
    core = TransportCore("drone_fault", action_mode="polar_rate")
    obs, _ = core.reset(np.random.default_rng(4))
    with pytest.raises(ValueError, match="fault-bloom acts in the rate or offset mode"):
        FaultBloom().act(obs, core)
    with pytest.raises(ValueError, match="gain"):
        FaultBloom(gain=-0.1)
