"""Per-agent rewards (``agent_reward: local``): each drone's share of the team reward.

Oracles: the mean over agents is the team reward (the split loses nothing), a change of
one drone's own quantities changes only that drone's reward, relabelling the drones
permutes the rewards, and the env faces hand out exactly these values.
"""

from __future__ import annotations

import numpy as np
import pytest

import rcdpr_env
from rcdpr_env.envs.rewards import RewardInputs, agent_rewards, reward_terms, terms_from_info
from rcdpr_env.validation import ConfigError

M = 8
WEIGHTS = {
    "alive": 1.0,
    "tension_balance": 2.0,
    "tension_margin": 1.0,
    "formation": 0.05,
    "separation": 0.5,
    "cable_clearance": 0.5,
    "tracking": 0.05,
    "smoothness": 0.05,
}


def _distances(rng: np.random.Generator, low: float, high: float) -> np.ndarray:
    d = rng.uniform(low, high, (M, M))
    d = np.triu(d, 1) + np.triu(d, 1).T
    np.fill_diagonal(d, np.inf)
    return d


def _inputs(rng: np.random.Generator, **changes: object) -> RewardInputs:
    base = {
        "tension_cmd": rng.uniform(2.0, 8.0, M),
        "t_min": 0.1,
        "t_max": 10.0,
        "formation_error": float(rng.uniform(0, 0.2)),
        "drone_distances": _distances(rng, 0.2, 0.6),
        "safe_distance": 0.24,
        "cable_distances": _distances(rng, 0.0, 0.2),
        "position_error": float(rng.uniform(0, 0.01)),
        "rotation_error": float(rng.uniform(0, 0.02)),
        "action": rng.uniform(-1, 1, (M, 2)),
        "previous_action": rng.uniform(-1, 1, (M, 2)),
    }
    base.update(changes)
    return RewardInputs(**base)  # type: ignore[arg-type]


def _local(x: RewardInputs) -> np.ndarray:
    return agent_rewards(x, WEIGHTS, reward_terms(x, WEIGHTS))


@pytest.mark.parametrize("seed", range(20))
def test_mean_over_agents_is_the_team_reward(seed: int) -> None:
    x = _inputs(np.random.default_rng(seed))
    team = sum(reward_terms(x, WEIGHTS).values())
    local = _local(x)
    assert local.shape == (M,)
    assert local.mean() == pytest.approx(team, rel=1e-12, abs=1e-12)
    assert np.ptp(local) > 0  # the split does credit drones differently


@pytest.mark.parametrize("seed", range(5))
def test_own_tension_and_action_change_only_own_reward(seed: int) -> None:
    rng = np.random.default_rng(seed)
    x = _inputs(rng)
    j = int(rng.integers(M))
    tension = x.tension_cmd.copy()
    tension[j] += 0.3  # stays inside [2, 8.3]: the margin term (the closest bound) is unchanged
    action = x.action.copy()
    action[j] = -action[j]
    for changed in (
        _inputs(np.random.default_rng(seed), tension_cmd=tension),
        _inputs(np.random.default_rng(seed), action=action),
    ):
        before, after = _local(x), _local(changed)
        others = np.arange(M) != j
        np.testing.assert_array_equal(after[others] - before[others], 0.0 * before[others])
        assert after[j] != before[j]


def test_a_pair_penalty_is_shared_by_its_two_drones() -> None:
    rng = np.random.default_rng(3)
    far = _distances(rng, 5.0, 6.0)  # no pair within range of either penalty
    x = _inputs(rng, drone_distances=far, cable_distances=far)
    close = far.copy()
    close[2, 5] = close[5, 2] = 0.1  # one close pair
    y = _inputs(np.random.default_rng(3), drone_distances=close, cable_distances=far)
    x = _inputs(np.random.default_rng(3), drone_distances=far, cable_distances=far)
    delta = _local(y) - _local(x)
    assert delta[2] == pytest.approx(delta[5]) and delta[2] < 0
    assert np.all(delta[[0, 1, 3, 4, 6, 7]] == 0.0)
    # Team: the pair's penalty once; per agent: half of it each, times m (mean = team).
    team_delta = sum(reward_terms(y, WEIGHTS).values()) - sum(reward_terms(x, WEIGHTS).values())
    assert delta.mean() == pytest.approx(team_delta, rel=1e-12)


def test_relabelling_the_drones_permutes_the_rewards() -> None:
    rng = np.random.default_rng(7)
    x = _inputs(rng)
    p = rng.permutation(M)
    y = RewardInputs(
        tension_cmd=x.tension_cmd[p],
        t_min=x.t_min,
        t_max=x.t_max,
        formation_error=x.formation_error,
        drone_distances=x.drone_distances[np.ix_(p, p)],
        safe_distance=x.safe_distance,
        cable_distances=x.cable_distances[np.ix_(p, p)],
        position_error=x.position_error,
        rotation_error=x.rotation_error,
        action=x.action[p],
        previous_action=x.previous_action[p],
    )
    np.testing.assert_allclose(_local(y), _local(x)[p], rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("mode", ["team", "local"])
def test_parallel_env_hands_out_the_split(mode: str) -> None:
    env = rcdpr_env.parallel_env("balance", agent_reward=mode)
    env.reset(seed=4)
    rng = np.random.default_rng(0)
    for _ in range(10):
        actions = {a: rng.uniform(-0.3, 0.3, 2).astype(np.float32) for a in env.agents}
        _, rewards, _, _, infos = env.step(actions)
        values = np.array([rewards[a] for a in env.possible_agents])
        team = sum(terms_from_info(infos["drone_0"]).values())
        np.testing.assert_array_equal(values, infos["drone_0"]["agent_rewards"])
        assert values.mean() == pytest.approx(team, rel=1e-12)
        if mode == "team":
            assert np.all(values == team)
        else:
            assert np.ptp(values) > 0


def test_unknown_agent_reward_mode_names_the_field() -> None:
    with pytest.raises(ConfigError, match=r"task\.agent_reward.*team.*local"):
        rcdpr_env.parallel_env("balance", agent_reward="selfish")
