"""Imitation labels for ``action_mode: polar_rate``: a rate-commanding baseline's actions
converted into that interface. Oracle: the rate interface itself, whose target ω for the
same cable directions the converted actions must reproduce; and a clone-free check that
the relabelled closed-loop shrink/bloom law flies its episode as it does in its own
interface."""

from __future__ import annotations

import numpy as np
import pytest

from rcdpr_agents.base import run_episode
from rcdpr_agents.baselines import make_baseline
from rcdpr_env.envs.core import TransportCore
from rcdpr_env.validation import ConfigError
from rcdpr_train.engines.pretrain import collect, polar_rate_actions


@pytest.mark.parametrize("frame", ["world", "payload"])
def test_converted_actions_command_the_rate_interfaces_target(frame: str) -> None:
    polar = TransportCore("formation", action_mode="polar_rate", action_frame=frame)
    rate = TransportCore("formation", action_frame=frame)
    rng = np.random.default_rng(0)
    for core in (polar, rate):
        core.reset(np.random.default_rng(1))
    for _ in range(50):
        rest = np.asarray(polar.system.cable_dirs)
        n = rest + rng.normal(scale=0.1, size=(8, 3))  # within the offset's reach
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        polar.loop.n_ref = rate.loop.n_ref = n
        actions = rng.uniform(-0.3, 0.3, (8, 2))
        np.testing.assert_allclose(
            polar.actions.target_rates(
                polar.frame_directions(), polar_rate_actions(polar, actions)
            ),
            rate.actions.target_rates(rate.frame_directions(), actions),
            atol=1e-12,
        )


def test_relabelled_law_flies_as_in_its_own_interface() -> None:
    """Shrink/bloom's labels, flown in the polar-rate interface, give its rate-interface
    episode: the same formation error to 1 %, and the full episode (replayed from the
    recorded labels, which collect flew in that interface)."""
    law = make_baseline("shrink-bloom", "formation")
    own = run_episode(TransportCore("formation"), law, 7)
    obs, labels = collect("formation", {"action_mode": "polar_rate"}, "shrink-bloom", 1, 7)
    assert len(labels) == own.steps == 400
    replay = run_episode(TransportCore("formation", action_mode="polar_rate"), _Replay(labels), 7)
    assert replay.steps == 400
    assert replay.mean_formation_error == pytest.approx(own.mean_formation_error, rel=0.01)
    assert obs.shape == (400, 8, TransportCore("formation").obs_dim)


class _Replay:
    """Plays recorded actions back, open loop."""

    def __init__(self, actions: np.ndarray) -> None:
        self.actions = list(actions)

    def reset(self, core: TransportCore, seed: int | None) -> None:
        """Nothing to reset: the recording is played once."""

    def act(self, observations: np.ndarray, core: TransportCore) -> np.ndarray:
        return np.asarray(self.actions.pop(0), dtype=float)


def test_greedy_is_refused_as_a_polar_rate_labeller() -> None:
    """Its search starts from its own last rate action, which relabelling cannot re-anchor."""
    with pytest.raises(ConfigError, match=r"train\.pretrain\.baseline"):
        collect("formation", {"action_mode": "polar_rate"}, "greedy", 1, 0)
