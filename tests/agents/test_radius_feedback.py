"""The decentralised radius-feedback baseline: what it reads, what it commands, what it does."""

from __future__ import annotations

import numpy as np
import pytest

from rcdpr_agents import FixedFrame, RadiusFeedback, make_baseline, run_episode
from rcdpr_agents.feedback import RADIUS_ERROR_ENTRY
from rcdpr_env.envs.core import TransportCore
from rcdpr_env.envs.observations import OBSERVATION_FIELDS


def test_the_entry_it_reads_is_the_goals_radius_error() -> None:
    """Entry 23 is the goal's second entry (its layout from the observation table), and on
    formation it equals the measured radius minus the target the scene reports."""
    start = 0
    for name, size in OBSERVATION_FIELDS:
        if name == "goal":
            break
        start += size
    assert start + 1 == RADIUS_ERROR_ENTRY
    core = TransportCore("formation")
    core.reset(np.random.default_rng(5))
    out = core.step(np.zeros((core.num_agents, 2)))
    expected = out.info["formation_radius"] - core.scene.target_radius(core.loop.sim.time)
    np.testing.assert_allclose(out.observations[:, RADIUS_ERROR_ENTRY], expected, atol=1e-6)


def test_commands_the_same_clipped_polar_rate_from_that_entry_only() -> None:
    """5 cm too wide at gain 2: every drone tilts in at 0.1 rad/s of polar angle, which is
    a_1 = −0.2 at max_rate 0.5 rad/s; 50 cm saturates at −1; the other entries are ignored."""
    core = TransportCore("formation")
    assert core.task.max_rate == 0.5
    rng = np.random.default_rng(0)
    obs = rng.uniform(-1, 1, (8, 36))
    obs[:, RADIUS_ERROR_ENTRY] = 0.05  # every agent observes the same team radius error
    policy = RadiusFeedback(gain=2.0)
    actions = policy.act(obs, core)
    np.testing.assert_allclose(actions, np.tile([0.0, -0.2], (8, 1)), atol=1e-15)
    obs[:, np.arange(36) != RADIUS_ERROR_ENTRY] = rng.uniform(-1, 1, (8, 35))
    np.testing.assert_array_equal(policy.act(obs, core), actions)
    obs[:, RADIUS_ERROR_ENTRY] = -0.5  # far too narrow: tilt out at the rate cap
    np.testing.assert_array_equal(policy.act(obs, core), np.tile([0.0, 1.0], (8, 1)))


@pytest.mark.parametrize("gain", [0.0, -1.0, float("nan")])
def test_bad_gain_is_refused(gain: float) -> None:
    with pytest.raises(ValueError, match="gain"):
        RadiusFeedback(gain)


def test_options_reach_the_law_and_bad_ones_are_named() -> None:
    law = make_baseline("radius-feedback", "formation", gain=1.5)
    assert isinstance(law, RadiusFeedback) and law.gain == 1.5
    with pytest.raises(ValueError, match="radius-feedback"):
        make_baseline("radius-feedback", "formation", radius_gain=1.5)


@pytest.mark.slow
def test_on_formation_it_follows_the_target_radius_where_eq29_does_not() -> None:
    """Seed 3 (neither a tuning nor an evaluation seed): the whole episode, a formation error
    under a quarter of eq. (29)'s, radii that shrink and grow back as the targets do, and
    the payload still tracked to a millimetre."""
    core = TransportCore("formation")
    law = run_episode(core, make_baseline("radius-feedback", "formation"), 3, record=True)
    fixed = run_episode(core, FixedFrame(), 3)
    assert law.steps == fixed.steps == 400 and law.termination_reason is None
    assert law.mean_formation_error < 0.25 * fixed.mean_formation_error
    assert law.mean_position_error < 1e-3
    radius = law.formation_radius
    assert radius is not None
    targets = np.array([core.scene.target_radius(t) for t in np.asarray(law.time)])
    late = np.asarray(law.time) % core.scene.goal.change_every > 3.0  # settled after a jump
    assert np.max(np.abs(radius - targets)[late]) < 0.02
