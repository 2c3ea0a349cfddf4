"""Behaviour-cloning warm start: the actor copies a baseline's actions."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from rcdpr_env.validation import ConfigError
from rcdpr_train.engines.pretrain import check_pretrain, collect, warm_start
from rcdpr_train.engines.vec import AgentsAsEnvs, StackedAgentsEnv


def test_unknown_or_incomplete_pretrain_spec_names_the_field() -> None:
    with pytest.raises(ConfigError, match=r"train\.pretrain\.epoch"):
        check_pretrain({"baseline": "greedy", "epoch": 3})
    with pytest.raises(ConfigError, match=r"train\.pretrain\.baseline"):
        check_pretrain({"episodes": 3})


@pytest.mark.slow
def test_warm_start_fits_the_baselines_actions() -> None:
    """After the fit the actor's mean reproduces shrink/bloom's actions far better than the
    untrained actor (MSE below a quarter of it), the normaliser holds the data statistics
    and the log-std is set."""
    venv = VecNormalize(AgentsAsEnvs(DummyVecEnv([lambda: StackedAgentsEnv("balance")])))
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=64, seed=0, device="cpu")
    spec = {"baseline": "shrink-bloom", "episodes": 1, "epochs": 30, "log_std": -2.5}
    obs, act = collect("balance", {}, "shrink-bloom", 1, 20_000)
    x = obs.reshape(-1, obs.shape[-1])
    y = act.reshape(-1, 2)

    def mse() -> float:
        xn = np.clip((x - venv.obs_rms.mean) / np.sqrt(venv.obs_rms.var + venv.epsilon), -10, 10)
        pred, _ = model.predict(xn.astype(np.float32), deterministic=True)
        return float(np.mean((pred - y) ** 2))

    venv.obs_rms.mean, venv.obs_rms.var = x.mean(axis=0), x.var(axis=0)
    before = mse()
    fit = warm_start(model, venv, spec, "balance", {}, shared=True)
    after = mse()
    assert after < 0.25 * before
    assert fit["samples"] == len(x)
    np.testing.assert_allclose(venv.obs_rms.mean, x.mean(axis=0), rtol=1e-6)
    assert torch.allclose(model.policy.log_std, torch.full_like(model.policy.log_std, -2.5))
    venv.close()
