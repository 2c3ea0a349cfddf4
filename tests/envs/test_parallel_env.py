"""The PettingZoo face ``rcdpr_env.parallel_env``: the Parallel API test, spaces and
state, determinism, agreement with the Gymnasium face, bad actions, episode ends,
random-action robustness and rendering."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import itertools
import math

import gymnasium
import mujoco
import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

import rcdpr_env
from rcdpr_env.envs import CableTransportEnv, CableTransportParallelEnv
from rcdpr_env.envs.observations import OBS_LIMIT
from rcdpr_env.envs.terminations import termination_reason
from rcdpr_env.validation import ConfigError
from tests.envs.env_testlib import (
    TASKS,
    TERMINATION_REASONS,
    action_sequence,
    assert_same,
    check_info,
)

M = 8
OBS_DIM = 36
AGENTS = [f"drone_{i}" for i in range(M)]


def as_dict(actions: np.ndarray) -> dict[str, np.ndarray]:
    return {f"drone_{i}": a for i, a in enumerate(actions)}


def rollout(env: CableTransportParallelEnv, seed: int | None, actions: np.ndarray) -> list:
    obs, infos = env.reset(seed=seed)
    out: list = [obs, infos]
    for a in actions:
        step = env.step(as_dict(a))
        out.append(step)
        if not env.agents:
            break
    return out


# ---------------------------------------------------------------------- API
@pytest.mark.parametrize("task", TASKS)
def test_parallel_api_test(task: str) -> None:
    env = rcdpr_env.parallel_env(task)
    parallel_api_test(env, num_cycles=1000)
    env.close()


def test_spaces_state_and_metadata() -> None:
    env = rcdpr_env.parallel_env()
    assert isinstance(env, CableTransportParallelEnv)
    assert env.possible_agents == AGENTS
    assert env.max_num_agents == M
    obs_space = gymnasium.spaces.Box(-OBS_LIMIT, OBS_LIMIT, (OBS_DIM,), np.float32)
    act_space = gymnasium.spaces.Box(-1.0, 1.0, (2,), np.float32)
    for agent in AGENTS:
        assert env.observation_space(agent) == obs_space
        assert env.action_space(agent) == act_space
        assert env.observation_space(agent) is env.observation_space(agent)
        assert env.action_space(agent) is env.action_space(agent)
        assert env.observation_spaces[agent] is env.observation_space(agent)
        assert env.action_spaces[agent] is env.action_space(agent)
    assert env.state_space == gymnasium.spaces.Box(
        -OBS_LIMIT, OBS_LIMIT, (M * OBS_DIM,), np.float32
    )
    assert env.metadata["name"] == "rcdpr_cable_transport_v0"
    assert env.metadata["is_parallelizable"] is True
    assert env.metadata["render_modes"] == ["human", "rgb_array"]
    assert env.metadata["render_fps"] == 20
    assert env.agents == []  # until reset
    obs, infos = env.reset(seed=0)
    assert env.agents == AGENTS and env.num_agents == M
    assert list(obs) == AGENTS and list(infos) == AGENTS
    state = env.state()
    assert state.dtype == np.float32 and env.state_space.contains(state)
    np.testing.assert_array_equal(state, np.concatenate([obs[a] for a in AGENTS]))
    obs, *_ = env.step(as_dict(np.zeros((M, 2))))
    np.testing.assert_array_equal(env.state(), np.concatenate([obs[a] for a in AGENTS]))
    assert not np.shares_memory(env.state(), env.core.last_obs)


def test_rewards_and_infos_per_agent() -> None:
    env = rcdpr_env.parallel_env("formation")
    obs, infos = env.reset(seed=1)
    for i, agent in enumerate(AGENTS):
        assert infos[agent]["agent_index"] == i
        check_info(infos[agent], M)
    for a in action_sequence(M, 20):
        obs, rewards, terms, truncs, infos = env.step(as_dict(a))
        assert set(rewards) == set(terms) == set(truncs) == set(infos) == set(AGENTS)
        assert len(set(rewards.values())) == 1  # the team reward
        for i, agent in enumerate(AGENTS):
            assert obs[agent].dtype == np.float32
            assert env.observation_space(agent).contains(obs[agent])
            assert infos[agent]["agent_index"] == i
            check_info(infos[agent], M, rewards[agent])
            assert terms[agent] is False and truncs[agent] is False
    # Separate arrays and separate info copies per agent.
    for x, y in itertools.pairwise(AGENTS):
        assert not np.shares_memory(obs[x], obs[y])
        assert infos[x] is not infos[y]
        assert not np.shares_memory(infos[x]["tension_cmd"], infos[y]["tension_cmd"])
    before = infos["drone_1"]["tension_cmd"].copy()
    alive = infos["drone_1"]["reward_alive"]
    infos["drone_0"]["tension_cmd"][:] = -1.0
    infos["drone_0"]["reward_alive"] = 99.0
    np.testing.assert_array_equal(infos["drone_1"]["tension_cmd"], before)
    assert infos["drone_1"]["reward_alive"] == alive != 99.0


def test_observations_do_not_share_memory_between_steps() -> None:
    env = rcdpr_env.parallel_env()
    obs0, _ = env.reset(seed=0)
    zero = as_dict(np.zeros((M, 2)))
    obs1 = env.step(zero)[0]
    kept = {a: o.copy() for a, o in obs1.items()}
    for o in obs0.values():
        o[:] = 99.0
    obs2 = env.step(zero)[0]
    for agent in AGENTS:
        assert not np.shares_memory(obs1[agent], obs2[agent])
        obs2[agent][:] = -99.0
        np.testing.assert_array_equal(obs1[agent], kept[agent])
    np.testing.assert_array_less(np.abs(env.state()), 99.0)


# ---------------------------------------------------------------------- determinism
@pytest.mark.parametrize("task", TASKS)
def test_same_seed_same_trajectory(task: str) -> None:
    actions = action_sequence(M, 50)
    a, b = rcdpr_env.parallel_env(task), rcdpr_env.parallel_env(task)
    first = rollout(a, 21, actions)
    assert len(first) == 52
    assert_same(first, rollout(b, 21, actions))
    rollout(a, 8, actions[::-1])
    assert_same(first, rollout(a, 21, actions))


def test_seed_none_continues_the_generator() -> None:
    actions = action_sequence(M, 5)
    a, b = rcdpr_env.parallel_env(), rcdpr_env.parallel_env()
    rollout(a, 3, actions)
    rollout(b, 3, actions)
    second_a, second_b = rollout(a, None, actions), rollout(b, None, actions)
    assert_same(second_a, second_b)  # the sequence of episodes is reproducible
    seeded = rollout(a, 3, actions)
    assert not np.array_equal(second_a[2][0]["drone_0"], seeded[2][0]["drone_0"])
    fresh = [rollout(rcdpr_env.parallel_env(), None, actions) for _ in range(2)]
    assert not np.array_equal(fresh[0][2][0]["drone_0"], fresh[1][2][0]["drone_0"])


@pytest.mark.parametrize("task", TASKS)
def test_agrees_with_the_gymnasium_face(task: str) -> None:
    """Same seed, same actions: the two faces give the same numbers bit for bit."""
    actions = action_sequence(M, 30, seed=5)
    par, gym_env = rcdpr_env.parallel_env(task), CableTransportEnv(task)
    obs, infos = par.reset(seed=4)
    gobs, ginfo = gym_env.reset(seed=4)
    np.testing.assert_array_equal(np.concatenate([obs[a] for a in AGENTS]), gobs)
    for a in actions:
        obs, rewards, terms, _, infos = par.step(as_dict(a))
        gobs, greward, gterm, _, ginfo = gym_env.step(a.reshape(-1))
        np.testing.assert_array_equal(par.state(), gobs)
        assert rewards["drone_5"] == greward and terms["drone_5"] == gterm
        info = dict(infos["drone_5"])
        assert info.pop("agent_index") == 5
        assert_same(info, ginfo)


# ---------------------------------------------------------------------- bad actions
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_action_names_the_agent(bad: float) -> None:
    env = rcdpr_env.parallel_env()
    env.reset(seed=0)
    actions = as_dict(np.zeros((M, 2)))
    actions["drone_3"] = np.array([0.0, bad])
    with pytest.raises(ValueError, match="drone_3"):
        env.step(actions)


@pytest.mark.parametrize("shape", [(3,), (1, 2), (), (2, 1)])
def test_wrong_action_shape_names_the_agent(shape: tuple[int, ...]) -> None:
    env = rcdpr_env.parallel_env()
    env.reset(seed=0)
    actions = as_dict(np.zeros((M, 2)))
    actions["drone_3"] = np.zeros(shape)
    with pytest.raises(ValueError, match=r"drone_3.*\(2,\)"):
        env.step(actions)


def test_missing_or_unknown_agent_raises() -> None:
    env = rcdpr_env.parallel_env()
    env.reset(seed=0)
    actions = as_dict(np.zeros((M, 2)))
    del actions["drone_3"]
    with pytest.raises(ValueError, match="drone_3"):
        env.step(actions)
    actions = as_dict(np.zeros((M, 2)))
    actions["drone_8"] = np.zeros(2)
    with pytest.raises(ValueError, match="drone_8"):
        env.step(actions)


def test_out_of_range_actions_are_clipped() -> None:
    signs = np.sign(action_sequence(M, 10, seed=4))
    a, b = rcdpr_env.parallel_env(), rcdpr_env.parallel_env()
    assert_same(rollout(a, 6, 5.0 * signs), rollout(b, 6, signs))


def test_step_without_live_agents_raises() -> None:
    env = rcdpr_env.parallel_env()
    with pytest.raises(RuntimeError, match="reset"):
        env.step({})


# ---------------------------------------------------------------------- episode ends
def test_truncation_at_max_episode_steps() -> None:
    env = rcdpr_env.parallel_env(max_episode_steps=3)
    env.reset(seed=0)
    zero = as_dict(np.zeros((M, 2)))
    for _ in range(2):
        _, _, terms, truncs, _ = env.step(zero)
        assert not any(terms.values()) and not any(truncs.values())
        assert env.agents == AGENTS
    _, _, terms, truncs, _ = env.step(zero)
    assert all(truncs.values()) and not any(terms.values()) and set(truncs) == set(AGENTS)
    assert env.agents == []
    with pytest.raises(RuntimeError):
        env.step(zero)
    env.reset()
    assert env.agents == AGENTS


def test_default_max_episode_steps_and_bad_value() -> None:
    assert rcdpr_env.parallel_env().max_episode_steps == 400
    for bad in (0, -3, 2.5, "10", True):
        with pytest.raises(ConfigError, match="max_episode_steps"):
            rcdpr_env.parallel_env(max_episode_steps=bad)


def test_termination_empties_agents() -> None:
    env = rcdpr_env.parallel_env("balance", termination={"max_position_error": 1e-4})
    env.reset(seed=0)
    for _ in range(200):
        obs, _, terms, truncs, infos = env.step(as_dict(np.zeros((M, 2))))
        if not env.agents:
            break
    assert all(terms.values()) and set(terms) == set(AGENTS)
    assert not any(truncs.values())
    for agent in AGENTS:
        assert termination_reason(infos[agent]) == "payload_error"
        assert np.isfinite(obs[agent]).all()
        assert env.observation_space(agent).contains(obs[agent])


def test_overrides_and_team_size() -> None:
    env = rcdpr_env.parallel_env("gap", num_drones=6, neighbours=3)
    assert env.possible_agents == [f"drone_{i}" for i in range(6)]
    assert env.observation_space("drone_5").shape == (30 + 9,)
    assert env.state_space.shape == (6 * 39,)
    obs, _ = env.reset(seed=0)
    assert obs["drone_5"].shape == (39,)
    with pytest.raises(ConfigError, match=r"task\.foo"):
        rcdpr_env.parallel_env(foo=1)
    with pytest.raises(ConfigError, match="task"):
        rcdpr_env.parallel_env("juggle")
    with pytest.raises(ConfigError, match=r"task\.neighbours"):
        rcdpr_env.parallel_env(num_drones=3, neighbours=3)


# ---------------------------------------------------------------------- random actions
@pytest.mark.slow
@pytest.mark.parametrize("task", TASKS)
def test_random_actions_1000_steps(task: str) -> None:
    env = rcdpr_env.parallel_env(task)
    for k, agent in enumerate(env.possible_agents):
        env.action_space(agent).seed(1000 + k)
    obs, infos = env.reset(seed=321)
    episodes = 1
    for _ in range(1000):
        for agent in env.agents:
            assert obs[agent].dtype == np.float32 and np.isfinite(obs[agent]).all()
            assert env.observation_space(agent).contains(obs[agent])
        actions = {agent: env.action_space(agent).sample() for agent in env.agents}
        obs, rewards, terms, _, infos = env.step(actions)
        reward = rewards["drone_0"]
        assert math.isfinite(reward) and set(rewards.values()) == {reward}
        check_info(infos["drone_0"], M, reward)
        check_info(infos[AGENTS[-1]], M, reward)
        reason = termination_reason(infos["drone_0"])
        assert (reason != "") == terms["drone_0"]
        assert env.state_space.contains(env.state())
        if not env.agents:
            assert reason == "" or reason in TERMINATION_REASONS
            obs, infos = env.reset()
            episodes += 1
    assert episodes > 1


# ---------------------------------------------------------------------- handles, render
def test_mujoco_handles_and_render() -> None:
    env = rcdpr_env.parallel_env("balance", render_mode="rgb_array")
    env.reset(seed=0)
    assert isinstance(env.model, mujoco.MjModel)
    assert isinstance(env.data, mujoco.MjData)
    frame = env.render()
    assert isinstance(frame, np.ndarray) and frame.dtype == np.uint8
    assert frame.ndim == 3 and frame.shape[2] == 3
    env.close()
    env.close()
    plain = rcdpr_env.parallel_env()
    plain.reset(seed=0)
    assert plain.render() is None
    with pytest.raises(ValueError, match="render_mode"):
        rcdpr_env.parallel_env(render_mode="ascii")
