"""Behaviour-cloning warm start of a PPO policy from a baseline (``pretrain:`` in the config).

PPO from scratch spends most of a short budget learning not to crash the team (random
cable rates quickly collide drones or make the tension distribution infeasible). A warm
start copies a baseline first: ``episodes`` seeded episodes of the baseline (seeds
``seed, seed + 1, ...``, disjoint from training and evaluation seeds) give
``(observation, action)`` pairs; the observation normaliser is initialised with their
statistics; the actor's mean is fitted to the actions by least squares (Adam); the
action log-std is set to ``log_std``. PPO then improves on the copy with its own reward.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import torch

from agents.base import Policy, run_episode
from rcdpr_env.config import ConfigError
from rcdpr_env.envs.core import TransportCore

PRETRAIN_KEYS = {"baseline", "episodes", "epochs", "batch_size", "learning_rate", "log_std", "seed"}
DEFAULTS: dict[str, Any] = {
    "episodes": 8,
    "epochs": 40,
    "batch_size": 512,
    "learning_rate": 1e-3,
    "log_std": -2.0,
    "seed": 20_000,
}


def check_pretrain(spec: Mapping[str, Any]) -> None:
    """Validate a ``pretrain:`` mapping (empty means no warm start)."""
    for key in spec:
        if key not in PRETRAIN_KEYS:
            raise ConfigError(
                f"train.pretrain.{key}", f"unknown key; allowed: {sorted(PRETRAIN_KEYS)}"
            )
    if spec and "baseline" not in spec:
        raise ConfigError("train.pretrain.baseline", "missing (e.g. greedy)")


class _Recorder:
    """Wraps a policy and keeps every (observations, actions) pair it produces."""

    def __init__(self, policy: Policy) -> None:
        self.policy = policy
        self.observations: list[np.ndarray] = []
        self.actions: list[np.ndarray] = []

    def reset(self, core: TransportCore, seed: int | None) -> None:
        self.policy.reset(core, seed)

    def act(self, observations: np.ndarray, core: TransportCore) -> np.ndarray:
        actions = self.policy.act(observations, core)
        self.observations.append(np.array(observations, dtype=np.float32))
        self.actions.append(np.array(actions, dtype=np.float32))
        return actions


def collect(
    task: str, env_overrides: Mapping[str, Any], baseline: str, episodes: int, seed: int
) -> tuple[np.ndarray, np.ndarray]:
    """Per-step observations ``(N, m, obs_dim)`` and actions ``(N, m, 2)`` of a baseline."""
    from agents.baselines import make_baseline

    recorder = _Recorder(make_baseline(baseline, task))
    core = TransportCore(task, **dict(env_overrides))
    try:
        for k in range(episodes):
            run_episode(core, recorder, seed + k)
    finally:
        core.close()
    return np.stack(recorder.observations), np.stack(recorder.actions)


def warm_start(
    model: Any,
    vecnorm: Any | None,
    spec: Mapping[str, Any],
    task: str,
    env_overrides: Mapping[str, Any],
    shared: bool,
) -> dict[str, float]:
    """Fit ``model``'s actor to the baseline's actions; returns the fit's statistics."""
    p = {**DEFAULTS, **dict(spec)}
    obs, act = collect(task, env_overrides, str(p["baseline"]), int(p["episodes"]), int(p["seed"]))
    x = obs.reshape(-1, obs.shape[-1]) if shared else obs.reshape(obs.shape[0], -1)
    y = act.reshape(-1, 2) if shared else act.reshape(act.shape[0], -1)
    if vecnorm is not None and vecnorm.norm_obs:
        vecnorm.obs_rms.mean = x.mean(axis=0).astype(np.float64)
        vecnorm.obs_rms.var = x.var(axis=0).astype(np.float64)
        vecnorm.obs_rms.count = float(len(x))
        x = np.clip(
            (x - vecnorm.obs_rms.mean) / np.sqrt(vecnorm.obs_rms.var + vecnorm.epsilon),
            -vecnorm.clip_obs,
            vecnorm.clip_obs,
        )
    policy = model.policy
    device = policy.device
    xt = torch.as_tensor(x, dtype=torch.float32, device=device)
    yt = torch.as_tensor(y, dtype=torch.float32, device=device)
    params = [*policy.mlp_extractor.policy_net.parameters(), *policy.action_net.parameters()]
    if policy.share_features_extractor:
        params += list(policy.features_extractor.parameters())
    optimiser = torch.optim.Adam(params, lr=float(p["learning_rate"]))
    generator = torch.Generator().manual_seed(int(p["seed"]))
    batch = int(p["batch_size"])
    loss = torch.tensor(0.0)
    for _ in range(int(p["epochs"])):
        order = torch.randperm(len(xt), generator=generator)
        for start in range(0, len(xt), batch):
            idx = order[start : start + batch]
            features = policy.extract_features(xt[idx], policy.pi_features_extractor)
            mean = policy.action_net(policy.mlp_extractor.forward_actor(features))
            loss = torch.mean((mean - yt[idx]) ** 2)
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
    with torch.no_grad():
        policy.log_std.fill_(float(p["log_std"]))
    return {
        "samples": float(len(x)),
        "final_mse": float(loss.detach()),
        "action_var": float(np.var(y)),
    }
