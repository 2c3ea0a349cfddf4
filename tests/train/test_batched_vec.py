"""The SB3 adapter of the batched vector env against SB3's DummyVecEnv of single envs."""

from __future__ import annotations

from collections.abc import Callable

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv

import rcdpr_env
from rcdpr_env.envs.vector_env import CableTransportVectorEnv
from rcdpr_train.config import TrainConfig
from rcdpr_train.engines.vec import AgentsAsEnvs, BatchedVecEnv, StackedAgentsEnv, make_vec_env

K = 2
STEPS = 10  # per episode: the runs below cross two resets


def _single() -> gym.Env:
    return gym.make(rcdpr_env.ENV_ID, task="balance", num_drones=4, max_episode_steps=STEPS)


def _stacked() -> gym.Env:
    return StackedAgentsEnv("balance", {"num_drones": 4, "max_episode_steps": STEPS})


def _compare(got: VecEnv, expected: VecEnv, steps: int) -> None:
    got.seed(11)
    expected.seed(11)
    np.testing.assert_array_equal(got.reset(), expected.reset())
    rng = np.random.default_rng(2)
    for t in range(steps):
        actions = rng.uniform(-1, 1, (got.num_envs, *got.action_space.shape)).astype(np.float32)
        a, b = got.step(actions), expected.step(actions)
        for x, y in zip(a[:3], b[:3], strict=True):
            np.testing.assert_array_equal(x, y, err_msg=f"step {t}")
        for info_a, info_b in zip(a[3], b[3], strict=True):
            assert info_a["TimeLimit.truncated"] == info_b["TimeLimit.truncated"]
            assert ("terminal_observation" in info_a) == ("terminal_observation" in info_b)
            if "terminal_observation" in info_b:
                np.testing.assert_array_equal(
                    info_a["terminal_observation"], info_b["terminal_observation"]
                )
            np.testing.assert_array_equal(info_a["tension_cmd"], info_b["tension_cmd"])
    got.close()
    expected.close()


def test_single_mode_matches_dummy_vec_env() -> None:
    batched = CableTransportVectorEnv(K, "balance", num_drones=4, max_episode_steps=STEPS)
    _compare(BatchedVecEnv(batched), DummyVecEnv([_single] * K), 2 * STEPS + 2)


def test_shared_mode_matches_dummy_vec_env_of_stacked_agents() -> None:
    batched = CableTransportVectorEnv(K, "balance", num_drones=4, max_episode_steps=STEPS)
    factories: list[Callable[[], gym.Env]] = [_stacked] * K
    _compare(
        AgentsAsEnvs(BatchedVecEnv(batched, stacked=True)),
        AgentsAsEnvs(DummyVecEnv(factories)),
        STEPS + 2,
    )


def test_make_vec_env_batched_in_both_modes() -> None:
    env = {"num_drones": 4, "max_episode_steps": 3}
    for mode, slots in (("single", K), ("shared", 4 * K)):
        venv = make_vec_env(TrainConfig(mode=mode, n_envs=K, vec_env="batched", env=env))
        try:
            assert venv.num_envs == slots
            venv.reset()
            for _ in range(3):
                _, _, dones, infos = venv.step(
                    np.zeros((slots, *venv.action_space.shape), np.float32)
                )
            assert dones.all() and all(info["episode"]["l"] == 3 for info in infos)
            assert venv.env_is_wrapped(gym.Wrapper) == [False] * slots
        finally:
            venv.close()


def test_adapter_attribute_access() -> None:
    venv = BatchedVecEnv(CableTransportVectorEnv(K, "balance", num_drones=4))
    assert venv.get_attr("num_agents") == [4, 4]
    assert venv.get_attr("render_mode") == [None, None]
    venv.set_attr("previous_action", np.ones((4, 2)), indices=[1])
    assert venv.get_attr("previous_action")[1].sum() == 8.0
    assert venv.get_images() == [None, None]
    with pytest.raises(AttributeError):
        venv.get_attr("no_such_attribute")
    venv.close()
