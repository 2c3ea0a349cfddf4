"""Real short runs of the RL clients people use, on the env as shipped (no user wrapper).

The client versions come from the ``interop`` extra (``pyproject.toml``), installed by
``make test``. BenchMARL, whose pins conflict with these, has a venv and a test of its
own (``test_benchmarl.py``).
"""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
import supersuit
import torch
from stable_baselines3 import PPO
from tianshou.algorithm.modelfree.sac import SAC, SACPolicy
from tianshou.algorithm.optim import AdamOptimizerFactory
from tianshou.data import Collector, VectorReplayBuffer
from tianshou.env import DummyVectorEnv
from tianshou.trainer import OffPolicyTrainerParams
from tianshou.utils.net.common import Net
from tianshou.utils.net.continuous import ContinuousActorProbabilistic, ContinuousCritic
from torchrl.envs.libs.pettingzoo import PettingZooWrapper
from torchrl.envs.utils import check_env_specs

import rcdpr_env
from rcdpr_env.envs.rewards import TERMS, info_key

M = 8


@pytest.mark.filterwarnings("ignore:PettingZoo in TorchRL is tested using version")
def test_torchrl_pettingzoo_wrapper_specs_and_rollout() -> None:
    env = PettingZooWrapper(
        rcdpr_env.parallel_env(task="balance", max_cycles=30),
        return_state=True,
        categorical_actions=False,
        seed=0,
    )
    check_env_specs(env)
    rollout = env.rollout(12)
    group = next(iter(env.group_map))  # one group of every drone
    info = rollout["next", group, "info"]
    assert rollout[group, "observation"].shape == (12, M, 36)
    assert rollout["state"].shape == (12, M * 36)
    # The reward terms arrive as tensors and still sum to each drone's reward.
    terms = sum(info[info_key(name)] for name in TERMS)
    torch.testing.assert_close(terms, rollout["next", group, "reward"].squeeze(-1))
    assert (info["termination_code"] == 0).all()


def test_supersuit_vec_env_trains_sb3_ppo() -> None:
    vec = supersuit.pettingzoo_env_to_vec_env_v1(
        rcdpr_env.parallel_env(task="formation", max_cycles=40)
    )
    vec = supersuit.concat_vec_envs_v1(vec, 2, num_cpus=0, base_class="stable_baselines3")
    # No ``seed=``: SB3 would call ``venv.seed``, which SuperSuit's vec env does not have.
    model = PPO("MlpPolicy", vec, n_steps=16, batch_size=64, n_epochs=1, device="cpu")
    model.learn(300)
    assert model.num_timesteps >= 300 and vec.num_envs == 2 * M
    vec.close()


def test_tianshou_sac_trainer_runs_an_epoch() -> None:
    def make() -> gymnasium.Env:
        return gymnasium.make(rcdpr_env.ENV_ID, task="balance", max_episode_steps=20)

    torch.manual_seed(0)
    env = make()
    obs_dim, act_dim = env.observation_space.shape[0], env.action_space.shape[0]
    actor = ContinuousActorProbabilistic(
        preprocess_net=Net(state_shape=obs_dim, hidden_sizes=[32]),
        action_shape=act_dim,
        unbounded=True,
        conditioned_sigma=True,
    )
    critic = ContinuousCritic(
        preprocess_net=Net(
            state_shape=obs_dim, action_shape=act_dim, hidden_sizes=[32], concat=True
        )
    )
    algorithm = SAC(
        policy=SACPolicy(actor=actor, action_space=env.action_space),
        policy_optim=AdamOptimizerFactory(lr=1e-3),
        critic=critic,
        critic_optim=AdamOptimizerFactory(lr=1e-3),
    )
    train_envs = DummyVectorEnv([make, make])
    training = Collector(algorithm, train_envs, VectorReplayBuffer(1000, 2), exploration_noise=True)
    testing = Collector(algorithm, DummyVectorEnv([make]))
    training.reset()
    testing.reset()
    stats = algorithm.run_training(
        OffPolicyTrainerParams(
            training_collector=training,
            test_collector=testing,
            max_epochs=1,
            epoch_num_steps=60,
            collection_step_num_env_steps=10,
            test_step_num_episodes=1,
            batch_size=16,
            show_progress=False,
            verbose=False,
        )
    )
    assert stats.update_step > 0 and np.isfinite(stats.best_reward)
    # The buffer holds the info as numbers (a None would be NaN here).
    batch = training.buffer[: len(training.buffer)]
    assert np.isfinite(batch.info["reward_alive"]).all()
    assert (batch.info["termination_code"] >= 0).all()
