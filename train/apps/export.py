"""A trained run as one self-contained ONNX actor (``rcdpr-export RUN --onnx OUT``).

The ONNX file maps observations to the run's deterministic actions, everything that acts
folded in, so that a deployment needs only an ONNX runtime:

- the observation normalisation of ``obs_norm.npz`` (in float64, as
  :class:`~rcdpr_agents.learned.LearnedPolicy` computes it, then float32 for the network);
- the model: a stable-baselines3 actor's deterministic action, the mean of its Gaussian
  (PPO; MAPPO's actor, which reads the drone's own observation only; ``tanh``-squashed for
  SAC), or an ARS run's linear map ``W φ(o)``
  (:mod:`rcdpr_agents.linear`, harmonics included), clipped to [-1, 1] as the env clips;
- for a residual run (``train.residual``), the law it corrects (a feedback law of
  :mod:`rcdpr_agents.feedback`, or a trained run folder's actor, itself exported the same
  way), added and clipped as :func:`rcdpr_agents.residual.residual_actions` does.

Input ``observations`` float32 ``(batch, d)``, output ``actions`` float32 ``(batch, k)``:
per agent (``d = obs_dim``, ``k = 2``: one row per drone, any number of rows) for a shared
policy, per team (``d = num_drones · obs_dim``, drone 0 first; ``k = 2 · num_drones``)
for a single one. ``OUT.json`` beside it (:func:`sidecar`) says so, with the observation
layout, the action interface and the env settings the run was trained in. What cannot be
expressed (an RLlib run, a model or law of a kind this module does not know) is refused
in one line.

Before writing, the export runs the ONNX model with onnxruntime on the observations of an
episode of the run's own policy in its training env and refuses it unless every action is
within :data:`TOLERANCE` of the policy's (the sidecar records the difference). The files
are written atomically: the ONNX file and its sidecar land together or not at all.
"""

from __future__ import annotations

import importlib.metadata
import json
import tempfile
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import torch
import yaml
from numpy.typing import NDArray
from torch import nn

from rcdpr_agents.feedback import EntryFeedback
from rcdpr_agents.learned import LearnedPolicy
from rcdpr_agents.linear import ATTACH, LinearModel
from rcdpr_env.envs.core import TransportCore
from rcdpr_env.envs.observations import observation_structure
from rcdpr_train.checkpoints import atomic_write

OPSET = 17
"""ONNX opset of the exported graph (onnxruntime reads it since 1.11)."""

TOLERANCE = 1e-5
"""Largest difference an export may show from the run's own actions (:func:`check`)."""

CHECK_SEED, CHECK_STEPS = 0, 32
"""The episode whose observations every export is checked on (its first steps)."""

FORMAT = "rcdpr-export/1"
"""Version of the sidecar's layout."""

ACTION_INTERFACE = (
    "action_mode",
    "action_frame",
    "max_rate",
    "max_offset",
    "offset_gain",
    "action_time_constant",
    "action_delay_steps",
)
"""Task settings that say what an action commands (the env card explains each)."""


class ExportError(ValueError):
    """A run that cannot be exported, or an export that does not act as the run."""


class _Normalise(nn.Module):
    """``clip((x - mean) / std, -clip, clip)`` in float64, as float32: the run's
    observation normalisation, computed as :class:`LearnedPolicy` does."""

    mean: torch.Tensor
    std: torch.Tensor

    def __init__(self, mean: NDArray[np.float64], std: NDArray[np.float64], clip: float) -> None:
        super().__init__()
        self.register_buffer("mean", torch.as_tensor(mean, dtype=torch.float64))
        self.register_buffer("std", torch.as_tensor(std, dtype=torch.float64))
        self.clip = float(clip)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Normalised float32 observations."""
        z = (x.double() - self.mean) / self.std
        return torch.clamp(z, -self.clip, self.clip).float()


class _ActorCriticMean(nn.Module):
    """The mean of a stable-baselines3 ``ActorCriticPolicy``'s action distribution (its
    deterministic action, with or without gSDE), from the actor's features extractor
    (MAPPO's keeps the own observation) and MLP."""

    def __init__(self, policy: Any) -> None:
        super().__init__()
        self.features = policy.pi_features_extractor
        self.mlp = policy.mlp_extractor
        self.action_net = policy.action_net

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """The mean, float32."""
        return self.action_net(self.mlp.forward_actor(self.features(x)))


class _SacMean(nn.Module):
    """The mean of a stable-baselines3 SAC actor's Gaussian, before its ``tanh``."""

    def __init__(self, actor: Any) -> None:
        super().__init__()
        self.features = actor.features_extractor
        self.latent_pi = actor.latent_pi
        self.mu = actor.mu

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """The mean, float32."""
        return self.mu(self.latent_pi(self.features(x)))


class _Squash(nn.Module):
    """A squashed policy's deterministic action (SAC, or PPO with ``squash_output``):
    ``tanh`` of the mean, unscaled to the action box as ``predict`` does."""

    low: torch.Tensor
    high: torch.Tensor

    def __init__(self, low: NDArray[np.float32], high: NDArray[np.float32]) -> None:
        super().__init__()
        self.register_buffer("low", torch.as_tensor(low, dtype=torch.float32))
        self.register_buffer("high", torch.as_tensor(high, dtype=torch.float32))

    def forward(self, mean: torch.Tensor) -> torch.Tensor:
        """The action in the box, float32."""
        return self.low + 0.5 * (torch.tanh(mean) + 1.0) * (self.high - self.low)


class _Linear(nn.Module):
    """``W φ(o)`` in float64 (:mod:`rcdpr_agents.linear`). The harmonics ``cos kθ, sin kθ``
    of the attachment azimuth come from ``(cos θ, sin θ) = (x, y) / |(x, y)|`` and the
    recurrence of ``(cos θ + i sin θ)^k``: the same features without an ``atan2``, which
    ONNX lacks."""

    weights: torch.Tensor

    def __init__(self, model: LinearModel) -> None:
        super().__init__()
        self.register_buffer("weights", torch.as_tensor(model.weights, dtype=torch.float64))
        self.harmonics = model.harmonics

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """The linear map of the features, float64."""
        o = x.double()
        if not self.harmonics:
            return o @ self.weights.T
        a, b = o[:, ATTACH], o[:, ATTACH + 1]
        r = torch.sqrt(a * a + b * b)
        safe = torch.where(r > 0, r, torch.ones_like(r))
        c1 = torch.where(r > 0, a / safe, torch.ones_like(r))  # atan2(0, 0) = 0
        s1 = torch.where(r > 0, b / safe, torch.zeros_like(r))
        cosines, sines = [c1], [s1]
        for _ in range(self.harmonics - 1):
            c, s = cosines[-1], sines[-1]
            cosines.append(c * c1 - s * s1)
            sines.append(s * c1 + c * s1)
        features = torch.cat(
            [o, torch.ones_like(r)[:, None], torch.stack(cosines, 1), torch.stack(sines, 1)], 1
        )
        return features @ self.weights.T


class _Clipped(nn.Module):
    """A model's action as float64, clipped to [-1, 1] (the env's action box)."""

    def __init__(self, *stages: nn.Module) -> None:
        super().__init__()
        self.stages = nn.Sequential(*stages)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """The clipped action, float64."""
        return torch.clamp(self.stages(x).double(), -1.0, 1.0)


class _EntryLaw(nn.Module):
    """A feedback law of :mod:`rcdpr_agents.feedback`: ``(0, clip(k · o[entry], -1, 1))``
    in float64, ``k = -gain · scale``."""

    def __init__(self, entry: int, factor: float) -> None:
        super().__init__()
        self.entry, self.factor = entry, factor

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """The law's actions, float64."""
        polar = torch.clamp(self.factor * x[:, self.entry].double(), -1.0, 1.0)
        return torch.stack([torch.zeros_like(polar), polar], 1)


class _Residual(nn.Module):
    """``clip(law(o) + correction(o), -1, 1)`` (:func:`rcdpr_agents.residual.residual_actions`)."""

    def __init__(self, law: nn.Module, correction: nn.Module) -> None:
        super().__init__()
        self.law, self.correction = law, correction

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """The residual policy's actions, float64."""
        return torch.clamp(self.law(x) + self.correction(x), -1.0, 1.0)


class _Float32(nn.Module):
    """The exported graph: float32 observations in, float32 actions out."""

    def __init__(self, actor: nn.Module) -> None:
        super().__init__()
        self.actor = actor

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        """The actions."""
        return self.actor(observations).float()


def _model_actor(policy: LearnedPolicy) -> nn.Module:
    """The policy's own model (normalisation included), clipped, as a float64 module."""
    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.sac.policies import SACPolicy

    model = policy.model
    if isinstance(model, LinearModel):
        return _Clipped(_Linear(model))
    network = getattr(model, "policy", None)
    stages: list[nn.Module] = []
    if policy.norm is not None:
        mean, std, clip = policy.norm
        if policy.centralised:  # the actor reads the own observation, the first entries
            own = network.own_obs_dim  # type: ignore[union-attr]
            mean, std = mean[:own], std[:own]
        stages.append(_Normalise(mean, std, clip))
    if isinstance(network, ActorCriticPolicy):
        stages.append(_ActorCriticMean(network))
    elif isinstance(network, SACPolicy):
        stages.append(_SacMean(network.actor))
    else:
        raise ExportError(
            f"{policy.name}: a {type(model).__name__} policy is not exported (rcdpr-export takes "
            "the stable-baselines3 runs, PPO, MAPPO and SAC, and ARS runs)"
        )
    if network.squash_output:
        stages.append(_Squash(model.action_space.low, model.action_space.high))
    return _Clipped(*stages)


def _law_actor(law: Any, core: TransportCore, name: str) -> nn.Module:
    """The law a residual policy corrects, as a float64 module."""
    if isinstance(law, LearnedPolicy):
        return actor_module(law, core)
    if isinstance(law, EntryFeedback):
        return _EntryLaw(law.entry, -law.gain * law.scale(core))
    raise ExportError(f"{name}: its residual law {type(law).__name__} cannot be expressed in ONNX")


def actor_module(policy: LearnedPolicy, core: TransportCore) -> nn.Module:
    """``policy``'s deterministic actions as a torch module: float32 observations (rows
    of one drone, or of the team for a single policy) to float64 actions, as
    :meth:`LearnedPolicy.act` gives them; ``core`` is its training env (for a law's scale)."""
    own = _model_actor(policy)
    if policy.law is None:
        return own
    return _Residual(_law_actor(policy.law, core, policy.name), own)


def onnx_bytes(module: nn.Module, input_size: int) -> bytes:
    """``module`` (wrapped to float32 in and out) as an ONNX model, the batch dimension
    free: torch's TorchScript-based exporter (``dynamo=False``), stable-baselines3's
    documented recipe."""
    graph = _Float32(module).eval()
    with tempfile.TemporaryDirectory() as folder, torch.no_grad(), warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # that of the TorchScript exporter
        path = Path(folder) / "actor.onnx"
        torch.onnx.export(
            graph,
            (torch.zeros(1, input_size),),
            path,
            input_names=["observations"],
            output_names=["actions"],
            dynamic_axes={"observations": {0: "batch"}, "actions": {0: "batch"}},
            opset_version=OPSET,
            dynamo=False,
        )
        return path.read_bytes()


def onnx_actions(session: Any, observations: NDArray[np.floating], team: bool) -> np.ndarray:
    """``(m, 2)`` actions of an onnxruntime session for the team's ``(m, obs_dim)``
    observations: one row per drone, or (``team``) one flat row."""
    m = observations.shape[0]
    x = np.asarray(observations, dtype=np.float32)
    (actions,) = session.run(["actions"], {"observations": x.reshape(1, -1) if team else x})
    return np.asarray(actions, dtype=np.float64).reshape(m, 2)


def check(model: bytes, policy: LearnedPolicy, core: TransportCore, team: bool) -> dict[str, Any]:
    """Run the ONNX ``model`` with onnxruntime on the observations of the first
    :data:`CHECK_STEPS` steps of an episode of ``policy`` in ``core`` and compare with its
    actions; :class:`ExportError` beyond :data:`TOLERANCE`, else what was checked."""
    import onnxruntime

    session = onnxruntime.InferenceSession(model, providers=["CPUExecutionProvider"])
    obs, _ = core.reset(np.random.default_rng(CHECK_SEED))
    policy.reset(core, CHECK_SEED)
    worst, steps = 0.0, 0
    while steps < CHECK_STEPS:
        actions = policy.act(obs, core)
        worst = max(worst, float(np.max(np.abs(onnx_actions(session, obs, team) - actions))))
        steps += 1
        outcome = core.step(actions)
        if outcome.terminated:
            break
        obs = outcome.observations
    if not worst <= TOLERANCE:
        raise ExportError(
            f"{policy.name}: the exported actor differs from the run's policy by {worst:.3g} "
            f"(more than {TOLERANCE:g}) on seed {CHECK_SEED}; nothing written"
        )
    return {"seed": CHECK_SEED, "steps": steps, "max_abs_diff": worst, "tolerance": TOLERANCE}


def sidecar(policy: LearnedPolicy, algo: str, core: TransportCore) -> dict[str, Any]:
    """What a deployment needs to know beside the ONNX file: the input (its rows and the
    observation layout), the output and the action interface it commands, the env
    settings the run was trained in (its ``config.yaml``), and the package that wrote it."""
    team = not policy.shared
    m, obs_dim = core.num_agents, core.obs_dim
    return {
        "format": FORMAT,
        "rcdpr_env_version": importlib.metadata.version("rcdpr-env"),
        "run": {"algo": algo, "mode": "single" if team else "shared", "residual": policy.residual},
        "input": {
            "name": "observations",
            "dtype": "float32",
            "shape": ["batch", m * obs_dim if team else obs_dim],
            "rows": "team" if team else "agent",
            "num_drones": m,
            "obs_dim": obs_dim,
            "observation_structure": observation_structure(core.task.neighbours),
        },
        "output": {
            "name": "actions",
            "dtype": "float32",
            "shape": ["batch", 2 * m if team else 2],
            "low": -1.0,
            "high": 1.0,
        },
        "action_interface": {
            **{key: getattr(core.task, key) for key in ACTION_INTERFACE},
            "step_dt": core.step_dt,
        },
        "env": {"task": policy.task, "overrides": policy.env_overrides},
    }


def _train_section(run_dir: Path) -> dict[str, Any]:
    """The ``train:`` section of a run folder's ``config.yaml`` (which
    :meth:`LearnedPolicy.load` reads too), with its task."""
    config = run_dir / "config.yaml"
    if not config.is_file():
        raise ExportError(f"{run_dir}: not a run folder of rcdpr-train (no config.yaml in it)")
    try:
        train = (yaml.safe_load(config.read_text()) or {}).get("train")
    except (yaml.YAMLError, AttributeError) as err:
        problem = " ".join(str(err).split())
        raise ExportError(f"{config}: unreadable run config ({problem})") from None
    if not isinstance(train, dict) or not isinstance(train.get("task"), str):
        raise ExportError(f"{config}: not a run config (no train.task)")
    return train


def sidecar_path(out: Path) -> Path:
    """The sidecar of ``OUT.onnx``: ``OUT.json``."""
    return out.with_suffix(".json")


def export(run_dir: Path, out: Path) -> dict[str, Any]:
    """Export the run folder ``run_dir`` to ``out`` (``.onnx``) and its sidecar; the
    sidecar's content. Nothing is written unless the export passed :func:`check`."""
    try:
        import onnx  # noqa: F401  (torch.onnx's exporter imports it)
        import onnxruntime  # noqa: F401
    except ImportError as err:
        raise ExportError(
            f"rcdpr-export needs the export extra, onnx and onnxruntime ({err}): "
            "pip install '.[export]' from the checkout (make install has it)"
        ) from None
    if out.suffix != ".onnx":
        raise ExportError(f"--onnx {out}: the file name must end in .onnx")
    for path in (out, sidecar_path(out)):
        if path.is_dir():
            raise ExportError(f"--onnx {out}: {path} is a folder")
    train = _train_section(run_dir)
    if train.get("engine", "sb3") != "sb3":
        raise ExportError(f"{run_dir}: an engine: {train['engine']} run is not exported")
    policy = LearnedPolicy.load(run_dir)
    team = not policy.shared
    core = TransportCore(policy.task, **policy.env_overrides)
    try:
        policy.reset(core, CHECK_SEED)  # its spaces fit its training env
        size = core.num_agents * core.obs_dim if team else core.obs_dim
        model = onnx_bytes(actor_module(policy, core), size)
        described = {
            **sidecar(policy, train.get("algo", "ppo"), core),
            "check": check(model, policy, core, team),
        }
    finally:
        core.close()
    text = json.dumps(described, indent=2) + "\n"

    def write_both(sidecar_tmp: Path) -> None:  # the ONNX file lands just before its sidecar
        sidecar_tmp.write_text(text)
        atomic_write(out, lambda p: p.write_bytes(model))

    atomic_write(sidecar_path(out), write_both)
    return described
