"""The RLModule of the RLlib engine: what the actor and the critic read.

The actor must depend on the drone's own observation only (so a drone can act on its own
observation at deployment), the centralised critic on the global state only, and a fresh
actor must act near zero (the zero action is eq. 29), as the SB3 policies do.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch
from gymnasium import spaces

pytest.importorskip("ray", reason="RLlib runs in its own venv: make test-rllib")

from ray.rllib.core.columns import Columns

from rcdpr_agents.rllib import ActorCriticModule

OWN, DRONES = 36, 4


def _module(central: bool) -> ActorCriticModule:
    width = OWN + (DRONES * OWN if central else 0)
    return ActorCriticModule(
        observation_space=spaces.Box(-10, 10, (width,), np.float32),
        action_space=spaces.Box(-1, 1, (2,), np.float32),
        model_config={
            "hidden": [32, 32],
            "log_std_init": -1.6,
            "own_obs_dim": OWN,
            "central_critic": central,
        },
    )


def _actions(module: ActorCriticModule, obs: torch.Tensor) -> torch.Tensor:
    return module.forward_inference({Columns.OBS: obs})[Columns.ACTION_DIST_INPUTS]


@pytest.mark.parametrize("central", [False, True])
def test_actor_reads_the_own_observation_only(central: bool) -> None:
    torch.manual_seed(0)
    module = _module(central)
    obs = torch.randn(16, module.observation_space.shape[0])
    inputs = _actions(module, obs)
    assert inputs.shape == (16, 4)  # mean and log std of 2 actions
    torch.testing.assert_close(inputs[:, 2:], torch.full((16, 2), -1.6))
    assert inputs[:, :2].abs().max() < 0.2  # a fresh actor: near the zero action
    changed = obs.clone()
    changed[:, OWN:] = torch.randn_like(changed[:, OWN:])
    torch.testing.assert_close(_actions(module, changed), inputs)
    if central:  # the actor also acts on the own observation alone (deployment)
        torch.testing.assert_close(_actions(module, obs[:, :OWN]), inputs)


def test_the_central_critic_reads_the_state_only() -> None:
    torch.manual_seed(0)
    module = _module(central=True)
    obs = torch.randn(16, OWN + DRONES * OWN)
    values = module.compute_values({Columns.OBS: obs})
    assert values.shape == (16,)
    own_changed = obs.clone()
    own_changed[:, :OWN] = torch.randn(16, OWN)
    torch.testing.assert_close(module.compute_values({Columns.OBS: own_changed}), values)
    state_changed = obs.clone()
    state_changed[:, OWN:] = torch.randn(16, DRONES * OWN)
    assert not torch.allclose(module.compute_values({Columns.OBS: state_changed}), values)
