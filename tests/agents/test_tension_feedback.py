"""The decentralised tension-feedback baseline: what it reads, what it commands, what it does."""

from __future__ import annotations

import numpy as np
import pytest

from rcdpr_agents import FixedFrame, TensionFeedback, make_baseline, run_episode
from rcdpr_agents.feedback import TENSION_ENTRY
from rcdpr_env.envs.core import TransportCore


def test_reads_only_its_own_tension_entry() -> None:
    rng = np.random.default_rng(0)
    obs = rng.uniform(-1, 1, (8, 36))
    policy = TensionFeedback(gain=0.5)
    base = policy.act(obs, None)  # type: ignore[arg-type]
    assert np.all(base[:, 0] == 0.0)  # no azimuth rate
    np.testing.assert_array_equal(base[:, 1], np.clip(-0.5 * obs[:, TENSION_ENTRY], -1, 1))
    other = obs.copy()
    other[:, np.arange(36) != TENSION_ENTRY] = rng.uniform(-1, 1, (8, 35))
    np.testing.assert_array_equal(policy.act(other, None), base)  # type: ignore[arg-type]
    swapped = obs.copy()
    swapped[3, TENSION_ENTRY] = -2.0  # one drone's tension moves only its own action
    changed = policy.act(swapped, None)  # type: ignore[arg-type]
    assert np.flatnonzero((changed != base).any(axis=1)).tolist() == [3]


@pytest.mark.parametrize("gain", [0.0, -1.0, float("nan")])
def test_bad_gain_is_refused(gain: float) -> None:
    with pytest.raises(ValueError, match="gain"):
        TensionFeedback(gain)


def test_on_balance_it_lowers_the_tension_cost_of_eq29_and_keeps_the_episode() -> None:
    """Tilting a low-tension cable out raises its tension: the whole episode runs with a
    lower tension-balance cost than eq. (29) on the same seed, the payload still tracked."""
    core = TransportCore("balance")
    feedback = run_episode(core, make_baseline("tension-feedback", "balance"), 3)
    fixed = run_episode(core, FixedFrame(), 3)
    assert feedback.steps == fixed.steps == 400
    assert feedback.termination_reason is None
    assert feedback.tension_balance_cost < 0.6 * fixed.tension_balance_cost
    assert feedback.mean_position_error < 0.01
