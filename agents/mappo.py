"""MAPPO-style PPO (``algo: mappo``): a shared actor on each drone's own observation and a
centralised critic on the global state.

Every drone slot observes ``[own obs | state]`` (:func:`own_and_state`; ``state`` is the
PettingZoo ``state()``: all m observations, drone 0 first), so one SB3 PPO policy serves
both networks. :class:`CentralisedCriticPolicy` is SB3's ``ActorCriticPolicy`` with
separate features extractors (``share_features_extractor=False``): the actor's keeps only
the first ``own_obs_dim`` entries, the critic's the whole vector. Acting therefore needs
only the drone's own observation; the state part matters for the value estimate (training).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import (
    BaseFeaturesExtractor,
    FlattenExtractor,
    MlpExtractor,
)
from stable_baselines3.common.type_aliases import Schedule
from stable_baselines3.common.vec_env import VecEnv
from torch import nn


def own_and_state(observations: np.ndarray) -> np.ndarray:
    """``(..., m, obs_dim)`` → ``(..., m, obs_dim + m·obs_dim)``: row i is ``[obs_i | state]``."""
    obs = np.asarray(observations)
    *batch, m, obs_dim = obs.shape
    state = np.broadcast_to(obs.reshape(*batch, 1, m * obs_dim), (*batch, m, m * obs_dim))
    return np.concatenate([obs, state], axis=-1)


class OwnObservation(BaseFeaturesExtractor):
    """The actor's features: the first ``obs_dim`` entries (the drone's own observation)."""

    def __init__(self, observation_space: spaces.Box, obs_dim: int) -> None:
        super().__init__(observation_space, obs_dim)
        self.obs_dim = obs_dim

    def forward(self, observations: th.Tensor) -> th.Tensor:
        """Drop the state part."""
        return observations[:, : self.obs_dim]


class SplitMlpExtractor(nn.Module):
    """SB3's ``MlpExtractor`` layers, with actor and critic reading inputs of different sizes.

    (``MlpExtractor`` takes one ``feature_dim`` for both; here each network is taken from
    an ``MlpExtractor`` of its own input size, so ``net_arch`` means what it does in SB3.)
    """

    def __init__(
        self,
        actor_dim: int,
        critic_dim: int,
        net_arch: list[int] | dict[str, list[int]],
        activation_fn: type[nn.Module],
        device: th.device | str = "auto",
    ) -> None:
        super().__init__()
        actor = MlpExtractor(actor_dim, net_arch, activation_fn, device)
        critic = MlpExtractor(critic_dim, net_arch, activation_fn, device)
        self.policy_net, self.latent_dim_pi = actor.policy_net, actor.latent_dim_pi
        self.value_net, self.latent_dim_vf = critic.value_net, critic.latent_dim_vf

    def forward(
        self, actor_features: th.Tensor, critic_features: th.Tensor
    ) -> tuple[th.Tensor, th.Tensor]:
        """Latent codes of the actor and the critic."""
        return self.forward_actor(actor_features), self.forward_critic(critic_features)

    def forward_actor(self, features: th.Tensor) -> th.Tensor:
        """The actor's latent code."""
        return self.policy_net(features)

    def forward_critic(self, features: th.Tensor) -> th.Tensor:
        """The critic's latent code."""
        return self.value_net(features)


class CentralisedCriticPolicy(ActorCriticPolicy):
    """``ActorCriticPolicy`` whose actor sees ``obs[:own_obs_dim]`` and critic all of ``obs``.

    ``own_obs_dim`` (a policy keyword, saved with the model) is the per-drone observation
    size; the observation is ``[own | state]`` of size ``own_obs_dim · (m + 1)``. The
    extractors are parameter-free (slice / flatten); ``net_arch`` and the other keywords
    are those of ``ActorCriticPolicy``.
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        lr_schedule: Schedule,
        own_obs_dim: int,
        **kwargs: Any,
    ) -> None:
        size = int(np.prod(observation_space.shape or ()))
        if own_obs_dim < 1 or size <= own_obs_dim or size % own_obs_dim:
            raise ValueError(
                f"own_obs_dim {own_obs_dim} does not fit an [own | state] observation of {size}"
            )
        if kwargs.pop("share_features_extractor", False):
            raise ValueError("the centralised critic cannot share the actor's features extractor")
        if kwargs.get("features_extractor_class", FlattenExtractor) is not FlattenExtractor:
            raise ValueError("the centralised critic sets its own features extractors")
        self.own_obs_dim = own_obs_dim
        super().__init__(
            observation_space,
            action_space,
            lr_schedule,
            share_features_extractor=False,
            **kwargs,
        )

    def _build(self, lr_schedule: Schedule) -> None:
        """Replace SB3's two identical extractors (both of ``features_extractor_class``),
        then build the networks and optimiser as SB3 does."""
        actor = OwnObservation(self.observation_space, self.own_obs_dim)  # type: ignore[arg-type]
        self.features_extractor = self.pi_features_extractor = actor
        self.vf_features_extractor = FlattenExtractor(self.observation_space)
        self.features_dim = actor.features_dim
        super()._build(lr_schedule)

    def _build_mlp_extractor(self) -> None:
        """Actor and critic MLPs on their own input sizes."""
        self.mlp_extractor = SplitMlpExtractor(  # type: ignore[assignment]
            self.pi_features_extractor.features_dim,
            self.vf_features_extractor.features_dim,
            net_arch=self.net_arch,
            activation_fn=self.activation_fn,
            device=self.device,
        )

    def _get_constructor_parameters(self) -> dict[str, Any]:
        """SB3's, plus ``own_obs_dim`` (so ``policy.save`` / ``load`` rebuild it)."""
        data = super()._get_constructor_parameters()
        data["own_obs_dim"] = self.own_obs_dim
        return data


def centralised_critic(
    venv: VecEnv, settings: dict[str, Any]
) -> tuple[type[CentralisedCriticPolicy], dict[str, Any]]:
    """The policy class and PPO settings of a mappo run on ``venv`` (an
    ``AgentsAsEnvs(with_state=True)``, possibly normalised): ``own_obs_dim`` joins the
    policy keywords."""
    own_obs_dim = int(venv.own_obs_dim)  # type: ignore[attr-defined]
    policy_kwargs = {**dict(settings.get("policy_kwargs") or {}), "own_obs_dim": own_obs_dim}
    return CentralisedCriticPolicy, {**settings, "policy_kwargs": policy_kwargs}
