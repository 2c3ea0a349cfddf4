"""RLlib side of the agents: the actor-critic RLModule the RLlib engine trains, and a
trained RLlib run as a :class:`~rcdpr_agents.learned.LearnedPolicy` for ``rcdpr-eval``.

:class:`ActorCriticModule` mirrors the SB3 policies of this project, so that both engines
train the same model: a Gaussian actor with a state-independent log std (initialised at
``log_std_init``) on the drone's own observation, and a critic on either the same
observation (``ppo``) or the global state (``mappo``: every agent observes ``[own obs |
state]``, :class:`rcdpr_env.integrations.rllib.WithState`; the actor reads the first
``own_obs_dim`` entries only, so at deployment a drone needs its own observation alone).

An RLlib run folder (``engine: rllib``) holds ``config.yaml`` as any run and
``checkpoints/rllib_<N>/``, RLlib's own checkpoints (``Algorithm.save_to_path``), with
``checkpoints/latest.json`` naming the newest; each module's weights are under
``learner_group/learner/rl_module/<module id>`` (``RLModule.from_checkpoint``), the
module ids ``shared`` or ``drone_<i>`` (``rllib.policies: per_drone``).
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import numpy as np
import torch
from ray.rllib.core.columns import Columns
from ray.rllib.core.rl_module.apis import ValueFunctionAPI
from ray.rllib.core.rl_module.rl_module import RLModule
from ray.rllib.core.rl_module.torch import TorchRLModule
from ray.rllib.models.torch.torch_distributions import TorchDiagGaussian
from torch import nn

from rcdpr_agents.learned import LearnedPolicy, PolicyLoadError

CHECKPOINT = re.compile(r"rllib_(\d+)")
"""Names of the RLlib checkpoint folders in a run's ``checkpoints/``."""


def latest_checkpoint(run_dir: Path) -> tuple[Path, int]:
    """``(checkpoint folder, step)`` that ``checkpoints/latest.json`` names: only this run's
    own ``rllib_<step>`` folder, never a path elsewhere."""
    pointer = run_dir / "checkpoints" / "latest.json"
    try:
        entry = json.loads(pointer.read_text())
        step = entry["step"]
        if isinstance(step, bool) or not isinstance(step, int) or step < 0:
            raise ValueError(f"step must be an integer >= 0, got {step!r}")
        if entry.get("model") != f"rllib_{step}":
            raise ValueError(f"model must be 'rllib_{step}', got {entry.get('model')!r}")
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as err:
        raise PolicyLoadError(f"{pointer}: corrupt checkpoint index ({err})") from None
    checkpoint = run_dir / "checkpoints" / f"rllib_{step}"
    if not checkpoint.is_dir():
        raise PolicyLoadError(f"{run_dir}: checkpoint folder {checkpoint.name} is missing")
    return checkpoint, step


def _mlp(inputs: int, hidden: list[int], outputs: int, head_gain: float) -> nn.Sequential:
    """tanh MLP with a linear head, initialised as stable-baselines3 initialises its
    policies: orthogonal weights, gain √2 in the hidden layers and ``head_gain`` in the
    head (0.01 for the actor, so that a fresh policy acts near zero: eq. 29), zero biases."""
    layers: list[nn.Module] = []
    for size in hidden:
        layers += [nn.Linear(inputs, size), nn.Tanh()]
        inputs = size
    layers.append(nn.Linear(inputs, outputs))
    linear = [layer for layer in layers if isinstance(layer, nn.Linear)]
    for layer in linear:
        gain = head_gain if layer is linear[-1] else 2**0.5
        nn.init.orthogonal_(layer.weight, gain=gain)
        nn.init.zeros_(layer.bias)
    return nn.Sequential(*layers)


class ActorCriticModule(TorchRLModule, ValueFunctionAPI):
    """Gaussian actor on the own observation, critic on it or on the global state.

    ``model_config``: ``hidden`` (layer sizes of both networks), ``log_std_init``,
    ``own_obs_dim`` (the actor's input: the first entries of the observation) and
    ``central_critic`` (the critic reads the entries after them, else the same ones).
    """

    def setup(self) -> None:
        cfg = self.model_config
        self.own_obs_dim = int(cfg["own_obs_dim"])
        self.central_critic = bool(cfg.get("central_critic", False))
        hidden = [int(h) for h in cfg.get("hidden", [64, 64])]
        act_dim = int(self.action_space.shape[0])
        critic_in = self.observation_space.shape[0] - self.own_obs_dim
        self.actor = _mlp(self.own_obs_dim, hidden, act_dim, head_gain=0.01)
        self.log_std = nn.Parameter(torch.full((act_dim,), float(cfg.get("log_std_init", 0.0))))
        self.critic = _mlp(
            critic_in if self.central_critic else self.own_obs_dim, hidden, 1, head_gain=1.0
        )
        self.action_dist_cls = TorchDiagGaussian

    def _forward(self, batch: dict[str, Any], **kwargs: Any) -> dict[str, Any]:
        mean = self.actor(batch[Columns.OBS][..., : self.own_obs_dim])
        log_std = self.log_std.expand_as(mean)
        return {Columns.ACTION_DIST_INPUTS: torch.cat([mean, log_std], dim=-1)}

    def compute_values(self, batch: dict[str, Any], embeddings: Any = None) -> torch.Tensor:
        obs = batch[Columns.OBS]
        x = obs[..., self.own_obs_dim :] if self.central_critic else obs[..., : self.own_obs_dim]
        return self.critic(x).squeeze(-1)


class RllibPolicy(LearnedPolicy):
    """Deterministic actions (the Gaussian's mean, clipped to [-1, 1]) of a trained RLlib
    run: ``modules[i]`` acts for drone i (the same module for all when shared)."""

    def __init__(
        self,
        modules: dict[str, RLModule],
        name: str,
        task: str | None,
        env_overrides: dict[str, Any],
    ) -> None:
        super().__init__(modules, None, name, task, env_overrides)
        self.modules = modules

    @classmethod
    def load_run(
        cls, run_dir: Path, task: str | None, env_overrides: dict[str, Any]
    ) -> RllibPolicy:
        """The modules of a run's latest checkpoint: ``shared``, or ``drone_<i>`` each."""
        checkpoint, _ = latest_checkpoint(run_dir)
        root = checkpoint / "learner_group" / "learner" / "rl_module"
        ids = sorted(
            (p.name for p in root.iterdir() if p.is_dir()) if root.is_dir() else (),
            key=lambda name: (len(name), name),
        )
        if ids != ["shared"] and not all(re.fullmatch(r"drone_\d+", i) for i in ids):
            raise PolicyLoadError(f"{root}: expected the module 'shared' or 'drone_<i>', got {ids}")
        try:
            modules = {i: RLModule.from_checkpoint(root / i) for i in ids}
        except Exception as err:
            problem = " ".join(str(err).split())
            raise PolicyLoadError(f"{checkpoint}: cannot load RLlib modules ({problem})") from None
        return cls(modules, str(run_dir), task, env_overrides)

    @property
    def shared(self) -> bool:
        return True  # one action pair per drone, from its own observation

    @property
    def centralised(self) -> bool:
        return False  # the actor reads the own observation only

    def check_spaces(self, num_agents: int, obs_dim: int) -> None:
        if "shared" not in self.modules and len(self.modules) != num_agents:
            raise PolicyLoadError(
                f"{self.name}: trained for {len(self.modules)} drones, the environment has "
                f"{num_agents}"
            )
        own = {int(getattr(m, "own_obs_dim", -1)) for m in self.modules.values()}
        if own != {obs_dim}:
            raise PolicyLoadError(
                f"{self.name}: policy observes {sorted(own)} entries per drone, the "
                f"environment gives {obs_dim}"
            )

    def act(self, observations: np.ndarray, core: Any) -> np.ndarray:
        """``(m, 2)`` actions: drone i's module on its own observation row (one forward
        pass over all rows for the shared module)."""
        obs = torch.as_tensor(np.asarray(observations, dtype=np.float32))
        with torch.no_grad():
            if "shared" in self.modules:
                mean = self._mean(self.modules["shared"], obs)
            else:
                mean = torch.cat(
                    [
                        self._mean(self.modules[f"drone_{i}"], obs[i : i + 1])
                        for i in range(len(obs))
                    ]
                )
        return np.clip(mean.numpy().astype(float), -1.0, 1.0)

    @staticmethod
    def _mean(module: RLModule, obs: torch.Tensor) -> torch.Tensor:
        inputs = module.forward_inference({Columns.OBS: obs})[Columns.ACTION_DIST_INPUTS]
        return inputs[..., : inputs.shape[-1] // 2]
