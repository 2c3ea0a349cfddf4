"""The batched vector env against Gymnasium's SyncVectorEnv of single envs (the oracle).

SyncVectorEnv runs K independent ``gymnasium.make`` envs and defines the vector API's
autoreset semantics; the batched env must give the same arrays bit for bit, for every
autoreset mode, backend and thread count.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import rcdpr_env
from rcdpr_env.envs.vector_env import CableTransportVectorEnv
from rcdpr_env.sim.batch import PhysicsPool

K = 3
SHORT = 12  # steps per episode, so that autoresets happen within a test


def _pair(mode: AutoresetMode, **kwargs: Any) -> tuple[gym.vector.VectorEnv, gym.vector.VectorEnv]:
    batched = gym.make_vec(
        rcdpr_env.ENV_ID,
        num_envs=K,
        vectorization_mode="vector_entry_point",
        max_episode_steps=SHORT,
        autoreset_mode=mode,
        **kwargs,
    )
    sync = gym.make_vec(
        rcdpr_env.ENV_ID,
        num_envs=K,
        vectorization_mode="sync",
        max_episode_steps=SHORT,
        vector_kwargs={"autoreset_mode": mode},
        **{k: v for k, v in kwargs.items() if k != "num_threads"},
    )
    return batched, sync


def _assert_same(a: Any, b: Any, where: str) -> None:
    if isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for key in a:
            _assert_same(a[key], b[key], f"{where}.{key}")
    elif isinstance(a, tuple) or (isinstance(a, np.ndarray) and a.dtype == object):
        assert type(a) is type(b) and len(a) == len(b), where
        for x, y in zip(a, b, strict=True):
            _assert_same(x, y, where)
    else:
        np.testing.assert_array_equal(a, b, err_msg=where)


def _run_both(
    batched: gym.vector.VectorEnv, sync: gym.vector.VectorEnv, steps: int
) -> tuple[int, int]:
    """Step both with the same random actions; how many episodes were terminated and
    truncated."""
    _assert_same(batched.reset(seed=7), sync.reset(seed=7), "reset")
    rng = np.random.default_rng(0)
    terminated = truncated = 0
    for t in range(steps):
        actions = rng.uniform(-1, 1, batched.action_space.shape).astype(np.float32)
        got, expected = batched.step(actions), sync.step(actions)
        names = ("obs", "reward", "terminated", "truncated", "info")
        for name, x, y in zip(names, got, expected, strict=True):
            _assert_same(x, y, f"step {t} {name}")
        terminated += int(np.sum(got[2]))
        truncated += int(np.sum(got[3]))
    batched.close()
    sync.close()
    return terminated, truncated


def test_make_vec_builds_the_batched_env_with_batched_spaces() -> None:
    env = gym.make_vec(rcdpr_env.ENV_ID, num_envs=K, vectorization_mode="vector_entry_point")
    single = gym.make(rcdpr_env.ENV_ID)
    assert isinstance(env.unwrapped, CableTransportVectorEnv)
    assert env.single_observation_space == single.observation_space
    assert env.single_action_space == single.action_space
    assert env.observation_space.shape == (K, *single.observation_space.shape)
    assert env.action_space.shape == (K, *single.action_space.shape)
    assert env.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert env.unwrapped.max_episode_steps == rcdpr_env.MAX_EPISODE_STEPS
    obs, info = env.reset(seed=0)
    assert obs.dtype == np.float32 and env.observation_space.contains(obs)
    assert info["tension_cmd"].shape == (K, 8) and info["_tension_cmd"].all()
    assert info["td_feasible"].dtype == np.bool_ and info["time"].tolist() == [0.0] * K
    env.close()
    single.close()


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_matches_sync_vector_env_through_autoresets(mode: AutoresetMode) -> None:
    batched, sync = _pair(mode, task="balance", num_threads=2)
    _, truncated = _run_both(batched, sync, 2 * SHORT + 3)
    assert truncated == 2 * K  # every env autoreset twice


@pytest.mark.slow
def test_matches_sync_vector_env_with_terminations_and_numpy_backend() -> None:
    """Large random actions on the gap task end episodes early (collisions, walls)."""
    batched, sync = _pair(
        AutoresetMode.NEXT_STEP,
        task="gap",
        max_rate=2.0,
        system_overrides=["backend=numpy"],
        num_threads=1,
    )
    terminated, _ = _run_both(batched, sync, 40)
    assert terminated >= 1


def test_threads_do_not_change_results() -> None:
    runs = []
    for threads in (1, 2):
        env = CableTransportVectorEnv(4, "balance", num_threads=threads)
        env.reset(seed=3)
        rng = np.random.default_rng(1)
        for _ in range(5):
            obs, *_ = env.step(rng.uniform(-1, 1, env.action_space.shape))
        runs.append(obs)
        env.close()
    np.testing.assert_array_equal(runs[0], runs[1])


def test_bad_actions_raise_before_any_env_moves() -> None:
    env = CableTransportVectorEnv(2, "balance", max_episode_steps=SHORT)
    reference = CableTransportVectorEnv(2, "balance", max_episode_steps=SHORT)
    env.reset(seed=1)
    reference.reset(seed=1)
    actions = np.zeros(env.action_space.shape)
    with pytest.raises(ValueError, match="shape"):
        env.step(actions[:, :-1])
    bad = actions.copy()
    bad[1, 3] = np.nan
    with pytest.raises(ValueError, match=r"env 1: action for drone_1 is not finite"):
        env.step(bad)
    _assert_same(env.step(actions), reference.step(actions), "after the errors")
    env.close()
    reference.close()


def test_disabled_autoreset_needs_a_reset_mask() -> None:
    env = CableTransportVectorEnv(2, "balance", max_episode_steps=2, autoreset_mode="disabled")
    env.reset(seed=0)
    actions = np.zeros(env.action_space.shape)
    env.step(actions)
    *_, truncated, _ = env.step(actions)
    assert truncated.all()
    with pytest.raises(RuntimeError, match="reset_mask"):
        env.step(actions)
    _, info = env.reset(options={"reset_mask": np.array([True, False])})
    assert info["_time"].tolist() == [True, False] and info["time"][0] == 0.0
    with pytest.raises(RuntimeError, match=r"envs \[1\]"):
        env.step(actions)
    env.reset(options={"reset_mask": np.array([False, True])})
    env.step(actions)
    with pytest.raises(ValueError, match="reset_mask"):
        env.reset(options={"reset_mask": np.array([False, False])})
    env.close()


def test_construction_and_order_errors() -> None:
    with pytest.raises(ValueError, match="num_envs"):
        CableTransportVectorEnv(0)
    with pytest.raises(ValueError, match="render_mode"):
        CableTransportVectorEnv(1, render_mode="human")
    with pytest.raises(ValueError, match="autoreset_mode must be one of"):
        CableTransportVectorEnv(1, autoreset_mode="sometimes")
    with pytest.raises(ValueError, match="num_threads"):
        PhysicsPool(0)
    env = CableTransportVectorEnv(1)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(env.action_space.shape))
    with pytest.raises(ValueError, match="length"):
        env.reset(seed=[1, 2])
    env.close()


def test_rgb_array_render_gives_one_frame_per_env_like_the_single_env() -> None:
    env = CableTransportVectorEnv(2, "balance", render_mode="rgb_array")
    single = gym.make(rcdpr_env.ENV_ID, task="balance", render_mode="rgb_array")
    env.reset(seed=4)
    single.reset(seed=5)  # env 1 of the vector env
    frames = env.render()
    assert frames is not None and len(frames) == 2
    assert all(f.dtype == np.uint8 and f.ndim == 3 and f.std() > 0 for f in frames)
    np.testing.assert_array_equal(frames[1], single.render())
    assert CableTransportVectorEnv(1).render() is None
    env.close()
    single.close()


@pytest.mark.parametrize("threads", [1, 2, 3])
@pytest.mark.parametrize("count", [0, 1, 2, 5])
def test_pool_map_keeps_the_order_of_the_items(threads: int, count: int) -> None:
    """Each item's result in its place, whatever the split over threads; every item by
    exactly one call."""
    pool = PhysicsPool(threads)
    calls: list[int] = []

    def square(x: int) -> int:
        calls.append(x)
        return x * x

    assert pool.map(square, list(range(count))) == [x * x for x in range(count)]
    assert sorted(calls) == list(range(count))
    pool.close()
