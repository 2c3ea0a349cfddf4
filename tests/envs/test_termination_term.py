"""The ``termination`` reward term: −weight on the step that ends an episode early, only."""

from __future__ import annotations

import numpy as np

from rcdpr_env.envs.core import TransportCore
from rcdpr_env.envs.rewards import terms_from_info
from rcdpr_env.envs.tasks import make_task_config
from rcdpr_env.envs.terminations import termination_reason


def test_termination_term_prices_only_the_terminating_step() -> None:
    """The zero action (eq. 29 here: the gap payload does not rotate) hits a wall of the
    window: every step before costs nothing under the term, that one −weight."""
    weight = make_task_config("gap").weight("termination")
    assert weight > 0
    core = TransportCore("gap")
    core.reset(np.random.default_rng(1000))
    values = []
    for _ in range(400):
        out = core.step(np.zeros((8, 2)))
        values.append(out.info["reward_termination"])
        if out.terminated:
            break
    assert out.terminated and termination_reason(out.info) == "wall_collision"
    assert values[-1] == -weight
    assert all(v == 0.0 for v in values[:-1])
    assert out.reward == sum(terms_from_info(out.info).values())


def test_time_limit_is_not_a_termination() -> None:
    core = TransportCore("balance", reward_weights={"termination": 5.0})
    core.reset(np.random.default_rng(3))
    for _ in range(60):
        out = core.step(np.zeros((8, 2)))
        assert out.info["reward_termination"] == 0.0
    assert not out.terminated
