"""``run_episode`` statistics against a direct recomputation from the recorded steps."""

from __future__ import annotations

import numpy as np
import pytest

from rcdpr_agents import FixedFrame, ShrinkBloom, run_episode, tension_balance_cost
from rcdpr_env.envs.core import TransportCore


def test_statistics_of_a_short_episode() -> None:
    """Cost, margin, errors, reward and traces of 30 steps, recomputed from the infos."""
    core = TransportCore("balance")
    infos: list[dict] = []
    rewards: list[float] = []

    def keep(c: TransportCore, actions: np.ndarray, out) -> None:
        infos.append(out.info)
        rewards.append(out.reward)

    policy = ShrinkBloom([(0.0, 5.0, 0.2)])
    stats = run_episode(core, policy, 3, max_steps=30, record=True, on_step=keep)
    assert stats.steps == 30 and len(infos) == 30
    assert stats.termination_reason is None
    t_min, t_max = core.system.tension.t_min, core.system.tension.t_max
    h = 0.5 * (t_max - t_min)
    tensions = np.array([i["tension_cmd"] for i in infos])
    np.testing.assert_array_equal(stats.tension_cmd, tensions)
    direct = float(np.mean(np.mean(((tensions - (t_min + h)) / h) ** 2, axis=1)))
    assert stats.tension_balance_cost == pytest.approx(direct, rel=1e-12)
    # The weighted reward term is −weight × the same cost, step by step.
    weight = core.task.weight("tension_balance")
    terms = np.array([i["reward_tension_balance"] for i in infos])
    per_step = np.array([tension_balance_cost(t, t_min, t_max) for t in tensions])
    np.testing.assert_allclose(terms, -weight * per_step, rtol=1e-12)
    margin = min(float((tensions - t_min).min()), float((t_max - tensions).min()))
    assert stats.min_tension_margin == pytest.approx(margin, rel=1e-12)
    assert stats.total_reward == pytest.approx(sum(rewards), rel=1e-12)
    pos_err = np.mean([i["payload_pos_err"] for i in infos])
    assert stats.mean_position_error == pytest.approx(pos_err, rel=1e-12)
    form_err = np.mean([i["formation_err"] for i in infos])
    assert stats.mean_formation_error == pytest.approx(form_err, rel=1e-12, abs=1e-15)
    np.testing.assert_array_equal(stats.formation_radius, [i["formation_radius"] for i in infos])
    # info["time"] is the start of each step's last control tick (0.01 s before its end).
    np.testing.assert_allclose(stats.time, 0.05 * np.arange(1, 31) - 0.01, atol=1e-9)
    assert stats.actions is not None and stats.actions.shape == (30, 8, 2)
    assert stats.formation_radius[-1] < stats.formation_radius[0]  # it did shrink


def test_unrecorded_and_terminated_episode() -> None:
    """Without ``record`` no traces; a terminated episode reports its reason and length."""
    core = TransportCore("gap")
    stats = run_episode(core, FixedFrame(), 0, max_steps=400)
    assert stats.tension_cmd is None and stats.formation_radius is None
    assert stats.termination_reason == "wall_collision"  # the resting team is too wide
    assert 0 < stats.steps < 400
    again = run_episode(core, FixedFrame(), 0, max_steps=400)
    assert again == stats  # same seed, same episode (the core and the policy are reset)
