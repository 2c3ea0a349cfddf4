"""The trained balance policy shipped in ``policies/balance_shared`` loads and fits the env."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from agents.learned import LearnedPolicy
from rcdpr_env.envs.core import TransportCore

SHIPPED = Path(__file__).resolve().parents[2] / "policies" / "balance_shared"


def test_shipped_policy_loads_and_acts_on_its_task() -> None:
    """Its config names the balance task; it is a shared policy with normalisation whose
    spaces fit the task's env, and it returns bounded, deterministic actions."""
    config = yaml.safe_load((SHIPPED / "config.yaml").read_text())["train"]
    assert config["task"] == "balance" and config["mode"] == "shared"
    policy = LearnedPolicy.load(SHIPPED)
    assert policy.shared and policy.norm is not None and policy.task == "balance"
    core = TransportCore("balance", **policy.env_overrides)
    obs, _ = core.reset(np.random.default_rng(0))
    policy.reset(core, 0)
    actions = policy.act(obs, core)
    assert actions.shape == (core.num_agents, 2)
    assert np.all(np.abs(actions) <= 1.0)
    np.testing.assert_array_equal(actions, policy.act(obs, core))
    core.close()
