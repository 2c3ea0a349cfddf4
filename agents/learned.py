"""A trained stable-baselines3 policy (with its observation normalisation) as a Policy.

:meth:`LearnedPolicy.load` takes a run folder written by ``rcdpr-train``
(``model.zip``, ``obs_norm.npz``, ``config.yaml``: refreshed when training ends or is
interrupted) or a bare ``.zip`` (then without normalisation, training configuration
unknown). Whether the policy acts for the whole team or is shared by the drones is read
from its action space.

Run folder format (what a policy needs outside this package; ``examples/load_and_act.py``
uses nothing else):

``config.yaml``
    ``train.task`` (task name), ``train.env`` (the env overrides it was trained with,
    keywords of ``rcdpr_env.parallel_env(task=..., **env)``), ``train.mode`` (``shared``:
    one policy per drone, ``single``: one policy for the team) and ``train.algo`` (the
    stable-baselines3 class, a key of :data:`ALGORITHMS`; ``ppo`` when absent).
``model.zip``
    The stable-baselines3 model: ``ALGORITHMS[algo].load(path)``.
``obs_norm.npz``
    The observation normalisation (``numpy.load``), every entry a NumPy array:

    ==========  =========  ==========  ================================================
    key         dtype      shape       meaning
    ==========  =========  ==========  ================================================
    enabled     bool       ()          False: observations go to the model unchanged,
                                       and no other key is present
    mean        float64    (d,)        running mean of the observations
    var         float64    (d,)        running variance of the observations
    clip        float64    ()          bound of the normalised observation (10 by default)
    epsilon     float64    ()          added to ``var`` (1e-8 by default)
    ==========  =========  ==========  ================================================

    ``d`` is the model's observation size: the per-drone observation ``obs_dim`` for a
    shared policy (applied to every drone's row), the flat team observation
    ``num_drones * obs_dim`` (drone 0's observation first, as the Gymnasium env gives it)
    for a single policy. The model sees, as float32::

        x_norm = clip((x - mean) / sqrt(var + epsilon), -clip, clip)

    (computed in float64, the formula of ``VecNormalize``), and its deterministic action,
    clipped to [-1, 1], is ``(2,)`` per drone (shared) or ``(2 * num_drones,)`` (single,
    drone i's pair at ``2i, 2i + 1``).

``algo: ars`` (augmented random search, a linear policy shared by the drones)
    The folder holds ``model.npz`` instead of ``model.zip`` and ``obs_norm.npz``: the
    weights ``W``, each drone acting ``clip(W φ(o_i), -1, 1)`` on features of its raw
    observation (``φ(o) = o``, or with drone-identity harmonics appended; format in
    :mod:`rcdpr_agents.linear`); a bare ``.npz`` loads too.

``train.residual`` (optional; :mod:`rcdpr_agents.residual`)
    The name of a feedback law the model's action is a correction to: the policy's
    action is ``clip(law(obs) + model action, -1, 1)`` per drone, the law with its
    defaults for the task (``radius-feedback``: ``(0, -2.0 (r - r*) / max_rate)`` from
    observation entry 23; ``tension-feedback``: ``(0, -0.3 o[18])``), or a trained run
    folder (its policy's action in place of the law's, e.g. ``policies/formation_mappo``,
    loaded from the path as given or relative to the checkout). Absent or null: the
    model's action alone.

``algo: mappo`` (PPO with a centralised critic, shared mode; :mod:`rcdpr_agents.mappo`)
    The model observes, per drone, ``[obs_i | state]`` with ``state`` all drones'
    observations flattened (drone 0 first, the PettingZoo ``state()``), so ``d =
    obs_dim + num_drones * obs_dim``; loading it needs ``rcdpr_agents.mappo`` importable (its
    policy class). Only the critic reads the state part, and the critic is not used to
    act: a drone's action depends on its own observation alone (the first ``obs_dim``
    entries, normalised with the first ``obs_dim`` entries of ``mean`` / ``var``), so at
    deployment each drone needs only its own observation (the state part may hold
    anything, e.g. zeros). :class:`LearnedPolicy` fills it in from the observations it gets.
"""

from __future__ import annotations

import importlib
import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from rcdpr_agents.base import Policy
from rcdpr_agents.residual import residual_actions, residual_law

ALGORITHMS: dict[str, str] = {"ppo": "PPO", "sac": "SAC", "mappo": "PPO"}
"""``train.algo`` of a run config -> the stable-baselines3 class (imported when loading);
``ars`` runs hold a linear policy instead (:mod:`rcdpr_agents.linear`)."""


def model_file(algo: str) -> str:
    """The policy's file in a run folder: ``model.npz`` for ``ars``, else ``model.zip``."""
    return "model.npz" if algo == "ars" else "model.zip"


class PolicyLoadError(ValueError):
    """A policy file that is missing, unreadable or does not fit the environment."""


def algorithm_class(algo: Any, where: str = "train.algo") -> Any:
    """The stable-baselines3 class named by ``algo`` (a key of :data:`ALGORITHMS`)."""
    name = ALGORITHMS.get(algo) if isinstance(algo, str) else None
    if name is None:
        raise PolicyLoadError(f"{where}: unknown algorithm {algo!r}; known: {sorted(ALGORITHMS)}")
    return getattr(importlib.import_module("stable_baselines3"), name)


def policy_class(algo: str) -> Any:
    """The stable-baselines3 policy class a model of ``algo`` is built with."""
    if algo == "mappo":
        from rcdpr_agents.mappo import CentralisedCriticPolicy

        return CentralisedCriticPolicy
    if algo == "sac":
        from stable_baselines3.sac.policies import SACPolicy

        return SACPolicy
    from stable_baselines3.common.policies import ActorCriticPolicy

    return ActorCriticPolicy


def custom_objects(algo: str) -> dict[str, Any]:
    """``custom_objects`` for resuming training from this project's own checkpoints: the
    policy class by reference, not unpickled from the file (a MAPPO file names it by the
    module path it was trained under, which may not exist where it is loaded)."""
    return {"policy_class": policy_class(algo)} if algo == "mappo" else {}


def _box(entry: Any, low: float, high: float, where: str) -> Any:
    """A float32 Box rebuilt from the plain-text fields SB3 stores beside a pickled space."""
    from gymnasium import spaces

    if not isinstance(entry, dict) or "Box" not in str(entry.get(":type:")):
        raise PolicyLoadError(f"{where}: not a Box space")
    try:
        stored = entry["_shape"]
        shape = tuple(int(n) for n in (json.loads(stored) if isinstance(stored, str) else stored))
    except (KeyError, TypeError, ValueError):
        raise PolicyLoadError(f"{where}: unreadable space shape") from None
    if entry.get("dtype") != "float32" or len(shape) != 1:
        raise PolicyLoadError(f"{where}: expected a 1-D float32 Box, got {entry.get('dtype')}")
    return spaces.Box(low, high, shape, np.float32)


def safe_load_objects(model_path: Path, algo: str) -> dict[str, Any]:
    """Stand-ins for every pickled field of a stable-baselines3 zip, so that loading it to
    act unpickles nothing: the file's ``data`` is JSON in which SB3 keeps some fields as
    cloudpickle blobs (which a crafted file can make run code); the weights are read
    with ``torch.load(weights_only=True)``. The stand-ins are what acting needs (the
    policy class, the spaces from their stored shape) or nothing (buffers, schedules);
    a pickled field this loader does not know is refused."""
    from stable_baselines3.common.type_aliases import TrainFreq, TrainFrequencyUnit
    from stable_baselines3.common.utils import ConstantSchedule

    from rcdpr_env.envs.observations import OBS_LIMIT

    try:
        data = json.loads(zipfile.ZipFile(model_path).read("data"))
    except (OSError, KeyError, ValueError, zipfile.BadZipFile) as err:
        problem = f"not a stable-baselines3 model: {err}"
        raise PolicyLoadError(f"{model_path}: cannot load policy ({problem})") from None
    pickled = {k for k, v in data.items() if isinstance(v, dict) and ":serialized:" in v}
    standins: dict[str, Any] = {
        "policy_class": policy_class(algo),
        "observation_space": _box(
            data.get("observation_space"), -OBS_LIMIT, OBS_LIMIT, str(model_path)
        ),
        "action_space": _box(data.get("action_space"), -1.0, 1.0, str(model_path)),
        "lr_schedule": ConstantSchedule(0.0),
        "learning_rate": 0.0,  # a schedule object when trained with lr_schedule: linear
        "clip_range": ConstantSchedule(0.0),
        "train_freq": TrainFreq(1, TrainFrequencyUnit.STEP),
        **dict.fromkeys(
            (
                "_last_obs",
                "_last_episode_starts",
                "_last_original_obs",
                "ep_info_buffer",
                "ep_success_buffer",
                "rollout_buffer_class",
                "replay_buffer_class",
            )
        ),
    }
    unknown = sorted(pickled - standins.keys())
    if unknown:
        raise PolicyLoadError(
            f"{model_path}: holds pickled fields this loader does not rebuild ({unknown}); "
            "it was not written by rcdpr-train: load it with stable-baselines3 only if you "
            "trust it"
        )
    return {key: standins[key] for key in pickled}


class LearnedPolicy:
    """Deterministic actions of a stable-baselines3 model from per-agent observations
    ``(m, obs_dim)``.

    ``task`` and ``env_overrides`` are its training configuration (``None`` and ``{}``
    when unknown, e.g. a bare ``.zip``); evaluation runs it there
    (:mod:`rcdpr_train.report.evaluate`).
    """

    def __init__(
        self,
        model: Any,
        norm: tuple[np.ndarray, np.ndarray, float] | None = None,
        name: str = "learned",
        task: str | None = None,
        env_overrides: dict[str, Any] | None = None,
        residual: str | None = None,
    ) -> None:
        self.model = model
        self.norm = norm  # (mean, std, clip)
        self.name = name
        self.task = task
        self.env_overrides = dict(env_overrides or {})
        self.residual = residual
        self._law: Policy | None = None
        if residual is not None:
            if task is None:
                raise PolicyLoadError(f"{name}: a residual policy needs its task")
            try:
                self._law = residual_law(residual, task)
            except ValueError as err:
                raise PolicyLoadError(f"{name}: train.residual: {err}") from None

    @classmethod
    def load(cls, source: str | Path, device: str = "cpu") -> LearnedPolicy:
        """From a run folder or a ``.zip``; errors are one-line :class:`PolicyLoadError`."""
        path = Path(source)
        task, overrides, norm, algo, engine, residual = None, {}, None, "ppo", "sb3", None
        model_path = path
        where = "train.algo"
        if path.is_dir():
            config = path / "config.yaml"
            if config.is_file():
                try:
                    train = (yaml.safe_load(config.read_text()) or {}).get("train", {})
                    task, overrides = train.get("task"), dict(train.get("env") or {})
                    algo, engine = train.get("algo", "ppo"), train.get("engine", "sb3")
                    residual = train.get("residual")
                except (yaml.YAMLError, AttributeError, TypeError, ValueError) as err:
                    problem = " ".join(str(err).split())
                    raise PolicyLoadError(f"{config}: unreadable run config ({problem})") from None
                where = f"{config}: train.algo"
            if engine == "rllib":
                return _load_rllib(path, task, overrides)
            if algo == "ars":
                model = _load_linear(path / model_file(algo), source)
                return cls(model, None, str(source), task, overrides, residual)
            model_path = path / "model.zip"
            norm = read_obs_norm(path / "obs_norm.npz")
        elif path.suffix == ".npz":
            return cls(_load_linear(path, source), None, str(source))
        algorithm = algorithm_class(algo, where)
        if not model_path.is_file():
            raise PolicyLoadError(f"{source}: no model found (expected a run folder or a .zip)")
        objects = safe_load_objects(model_path, algo)
        try:
            model = algorithm.load(model_path, device=device, custom_objects=objects)
        except Exception as err:
            raise PolicyLoadError(f"{model_path}: cannot load policy ({err})") from None
        return cls(model, norm, str(source), task, overrides, residual)

    def check_spaces(self, num_agents: int, obs_dim: int) -> None:
        """Raise :class:`PolicyLoadError` unless the policy fits m agents of ``obs_dim``."""
        shape = tuple(self.model.observation_space.shape)
        expected = (obs_dim,) if self.shared else (num_agents * obs_dim,)
        if self.centralised:
            expected = (obs_dim + num_agents * obs_dim,)  # [own | state]
        if shape != expected:
            raise PolicyLoadError(
                f"{self.name}: policy observes shape {shape}, the environment needs {expected} "
                f"({num_agents} drones x {obs_dim} per drone, "
                f"{'shared' if self.shared else 'team'} policy)"
            )

    @property
    def shared(self) -> bool:
        """True for a policy shared by the drones (one action pair per drone)."""
        return tuple(self.model.action_space.shape) == (2,)

    @property
    def law(self) -> Policy | None:
        """What the model's action corrects (``train.residual``: a feedback law, or a
        trained run folder's policy), None when the model acts alone."""
        return self._law

    @property
    def centralised(self) -> bool:
        """True for a mappo policy (centralised critic): it observes ``[obs_i | state]``."""
        return getattr(getattr(self.model, "policy", None), "own_obs_dim", None) is not None

    def reset(self, core: Any, seed: int | None) -> None:
        """Check the spaces against the core; the policy (and its law) is stateless."""
        self.check_spaces(core.num_agents, core.obs_dim)
        if self._law is not None:
            self._law.reset(core, seed)

    def act(self, observations: np.ndarray, core: Any) -> np.ndarray:
        """``(m, 2)`` actions for ``(m, obs_dim)`` observations."""
        m = observations.shape[0]
        x = observations if self.shared else observations.reshape(1, -1)
        if self.centralised:
            from rcdpr_agents.mappo import (
                own_and_state,  # a mappo model needs rcdpr_agents.mappo anyway
            )

            x = own_and_state(observations)
        if self.norm is not None:
            mean, std, clip = self.norm
            x = np.clip((x - mean) / std, -clip, clip)
        action, _ = self.model.predict(x.astype(np.float32), deterministic=True)
        own = np.clip(np.asarray(action, dtype=float).reshape(m, 2), -1.0, 1.0)
        if self._law is None:
            return own
        return residual_actions(own, self._law.act(observations, core))


def resolve_run_path(source: str | Path) -> Path:
    """A run folder or policy file named in a config (``init_from``, ``residual``): as
    given when it exists there, else relative to the checkout (``policies/...``)."""
    from rcdpr_env.config import config_dir

    path = Path(source)
    if not path.is_absolute() and not path.exists():
        path = config_dir().parent / path
    return path


def _load_linear(model_path: Path, source: str | Path) -> Any:
    """An ``algo: ars`` run's linear policy (:mod:`rcdpr_agents.linear`)."""
    from rcdpr_agents.linear import LinearModel

    if not model_path.is_file():
        raise PolicyLoadError(f"{source}: no model found (expected {model_path.name})")
    try:
        return LinearModel.load(model_path)
    except ValueError as err:
        raise PolicyLoadError(f"cannot load policy ({err})") from None


def _load_rllib(run_dir: Path, task: str | None, overrides: dict[str, Any]) -> LearnedPolicy:
    """An RLlib run folder (``engine: rllib``) as a policy; needs Ray in this venv."""
    try:
        from rcdpr_agents.rllib import RllibPolicy
    except ImportError as err:
        raise PolicyLoadError(
            f"{run_dir}: an RLlib run needs Ray RLlib to load ({err}); use .venv-rllib "
            "(make install-rllib)"
        ) from None
    return RllibPolicy.load_run(run_dir, task, overrides)


def read_obs_norm(path: Path) -> tuple[np.ndarray, np.ndarray, float] | None:
    """``(mean, std, clip)`` from an ``obs_norm.npz``, or None when absent or disabled."""
    if not path.is_file():
        return None
    try:
        with open(path, "rb") as fh, np.load(fh) as data:
            if not bool(data["enabled"]):
                return None
            std = np.sqrt(np.asarray(data["var"]) + float(data["epsilon"]))
            return np.asarray(data["mean"]), std, float(data["clip"])
    except (OSError, KeyError, ValueError, zipfile.BadZipFile) as err:
        raise PolicyLoadError(f"{path}: unreadable normalisation ({err})") from None


def norm_from_vecnormalize(vecnorm: Any | None) -> tuple[np.ndarray, np.ndarray, float] | None:
    """The same triple from a live ``VecNormalize`` (evaluation during training)."""
    if vecnorm is None or not vecnorm.norm_obs:
        return None
    return (
        vecnorm.obs_rms.mean.copy(),
        np.sqrt(vecnorm.obs_rms.var + vecnorm.epsilon),
        float(vecnorm.clip_obs),
    )
