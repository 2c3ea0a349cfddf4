"""Imitation labels for the offset interface: a rate-commanding baseline, relabelled.

Oracles: ``offset_coordinates`` inverts the offset interface's target (a settled constant
action reads back as itself), and replaying the labels open loop in the offset interface
repeats what the baseline did in the rate interface (it passes the gap window).
"""

from __future__ import annotations

import numpy as np
import pytest

from rcdpr_env.envs.core import TransportCore
from rcdpr_env.envs.terminations import termination_reason
from rcdpr_env.validation import ConfigError
from rcdpr_train.engines.pretrain import collect, offset_coordinates, offset_lead_steps


@pytest.mark.parametrize("task", ["balance", "gap"])
def test_offset_coordinates_invert_the_offset_target(task: str) -> None:
    core = TransportCore(task, action_mode="offset", max_offset=0.4)
    core.reset(np.random.default_rng(0))
    np.testing.assert_allclose(offset_coordinates(core, 0.4), 0.0, atol=1e-9)
    rng = np.random.default_rng(1)
    action = np.stack([np.full(8, 0.2), rng.uniform(0.0, 0.5, 8)], axis=1)
    for _ in range(120):
        assert not core.step(action).terminated
    np.testing.assert_allclose(offset_coordinates(core, 0.4), action, atol=5e-3)


def test_lead_is_the_offset_law_and_filter_lag() -> None:
    core = TransportCore("gap", action_mode="offset", offset_gain=2.0)
    assert offset_lead_steps(core) == round((0.5 + 2 * 0.15) / 0.05)


def test_replayed_labels_pass_the_window_as_the_baseline_does() -> None:
    overrides = {"action_mode": "offset", "max_offset": 0.8}
    obs, labels = collect("gap", overrides, "shrink-bloom", 1, 1000)
    assert obs.shape == (400, 8, 36) and labels.shape == (400, 8, 2)
    np.testing.assert_allclose(obs[1:, :, 28:30], labels[:-1], atol=1e-6)  # last action
    assert labels[:, :, 1].min() < -0.4  # the shrink is in the labels
    core = TransportCore("gap", **overrides)
    core.reset(np.random.default_rng(1000))
    for action in labels:
        out = core.step(action)
        assert not out.terminated, termination_reason(out.info)


def test_dagger_is_refused_with_offset_labels() -> None:
    with pytest.raises(ConfigError, match=r"train\.pretrain\.dagger_rounds"):
        collect("gap", {"action_mode": "offset"}, "shrink-bloom", 1, 0, learner=object())  # type: ignore[arg-type]
