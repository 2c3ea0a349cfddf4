"""Training configuration: YAML (``configs/train/NAME.yaml``) plus ``-o key=value`` overrides.

rl-baselines3-zoo style: hyper-parameters live in YAML, dotted command-line overrides
(``-o ppo.learning_rate=1e-4 -o env.num_drones=4``) are applied on top, and the
resolved config is saved into every run folder (``config.yaml``). Unknown keys and
wrong types raise :class:`rcdpr_env.config.ConfigError` naming the field.
"""

from __future__ import annotations

import copy
import re
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import yaml

from rcdpr_env.config import ConfigError, config_dir

MODES = ("single", "shared")


class _Loader(yaml.SafeLoader):
    """YAML 1.1 safe loading, plus YAML 1.2 floats: ``1e-4`` is a float, not a string."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."),
)


def _yaml_load(text: str) -> Any:
    return yaml.load(text, Loader=_Loader)


PPO_KEYS = {
    "learning_rate",
    "n_steps",
    "batch_size",
    "n_epochs",
    "gamma",
    "gae_lambda",
    "clip_range",
    "ent_coef",
    "vf_coef",
    "max_grad_norm",
    "target_kl",
    "policy_kwargs",
    "use_sde",
    "sde_sample_freq",
}
"""PPO constructor arguments that may be set from the config (``ppo:``)."""

SAC_KEYS = {
    "learning_rate",
    "buffer_size",
    "learning_starts",
    "batch_size",
    "tau",
    "gamma",
    "train_freq",
    "gradient_steps",
    "ent_coef",
    "target_entropy",
    "use_sde",
    "policy_kwargs",
}
"""SAC constructor arguments that may be set from the config (``sac:``)."""

ALGOS = {"ppo": PPO_KEYS, "sac": SAC_KEYS, "mappo": PPO_KEYS}
"""stable-baselines3 algorithm of a run (``algo:``) and the keys of its section."""

SECTIONS = {"ppo": "ppo", "sac": "sac", "mappo": "ppo"}
"""The config section holding each algorithm's settings: mappo (PPO with a centralised
critic, :mod:`rcdpr_agents.mappo`) is PPO and reads ``ppo:``."""


VEC_ENVS = ("subproc", "dummy", "batched")


@dataclass(frozen=True)
class TrainConfig:
    """A resolved training run: task and env overrides, algorithm settings, logistics."""

    task: str = "balance"
    mode: str = "single"  # single policy (Gymnasium) or one policy shared by drones (PettingZoo)
    algo: str = "ppo"  # ppo | sac | mappo (stable-baselines3); settings in SECTIONS[algo]
    env: Mapping[str, Any] = field(default_factory=dict)  # overrides for the task
    total_timesteps: int = 100_000
    n_envs: int = 2
    vec_env: str = "subproc"  # subproc | dummy | batched (one process, batched vector env)
    seed: int = 0
    normalize_obs: bool = False  # the observations are scaled to O(1) by design (see docs)
    normalize_reward: bool = True
    checkpoint_every: int = 20_000  # env steps (summed over envs)
    eval_every: int = 20_000
    eval_episodes: int = 3
    eval_seed: int = 10_000  # evaluation seeds are eval_seed, eval_seed + 1, ...
    eval_baselines: tuple[str, ...] = ("fixed-frame",)
    device: str = "cpu"
    torch_threads: int = 1  # PyTorch's CPU threads (the envs use the other cores)
    ppo: Mapping[str, Any] = field(default_factory=dict)
    sac: Mapping[str, Any] = field(default_factory=dict)
    pretrain: Mapping[str, Any] = field(default_factory=dict)  # behaviour-cloning warm start

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ConfigError("train.mode", f"must be one of {MODES}, got {self.mode!r}")
        if self.vec_env not in VEC_ENVS:
            raise ConfigError("train.vec_env", f"must be one of {VEC_ENVS}, got {self.vec_env!r}")
        counts = ("total_timesteps", "n_envs", "checkpoint_every", "eval_every", "torch_threads")
        for name in counts:
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ConfigError(f"train.{name}", f"must be an integer >= 1, got {value!r}")
        if not isinstance(self.eval_episodes, int) or self.eval_episodes < 0:
            raise ConfigError(
                "train.eval_episodes", f"must be an integer >= 0, got {self.eval_episodes!r}"
            )
        if not isinstance(self.seed, int) or isinstance(self.seed, bool):
            raise ConfigError("train.seed", f"must be an integer, got {self.seed!r}")
        if self.algo not in ALGOS:
            raise ConfigError("train.algo", f"must be one of {tuple(ALGOS)}, got {self.algo!r}")
        for name in ("env", "ppo", "sac", "pretrain"):
            if not isinstance(getattr(self, name), Mapping):
                raise ConfigError(
                    f"train.{name}", f"must be a mapping, got {getattr(self, name)!r}"
                )
        for section in sorted(set(SECTIONS.values())):
            keys = ALGOS[section]
            for key in getattr(self, section):
                if key not in keys:
                    raise ConfigError(
                        f"train.{section}.{key}", f"unknown key; allowed: {sorted(keys)}"
                    )
        if self.algo == "mappo" and self.mode != "shared":
            raise ConfigError(
                "train.algo", "mappo (centralised critic over the drones) needs mode: shared"
            )
        if self.pretrain and self.algo != "ppo":
            raise ConfigError("train.pretrain", "the imitation warm start is for algo: ppo")
        from rcdpr_agents.baselines import BASELINES
        from rcdpr_train.pretrain import check_pretrain

        check_pretrain(self.pretrain)
        for name in self.eval_baselines:
            if name not in BASELINES:
                raise ConfigError("train.eval_baselines", f"{name!r} is not one of {BASELINES}")

    def to_dict(self) -> dict[str, Any]:
        """Plain data for ``config.yaml``."""
        out = asdict(self)
        out["eval_baselines"] = list(self.eval_baselines)
        out["env"], out["ppo"], out["sac"] = dict(self.env), dict(self.ppo), dict(self.sac)
        out["pretrain"] = dict(self.pretrain)
        return out


def _set_dotted(data: dict[str, Any], key: str, value: Any) -> None:
    parts = key.split(".")
    node = data
    for part in parts[:-1]:
        child = node.get(part)
        if child is None:
            child = node[part] = {}
        if not isinstance(child, dict):
            raise ConfigError(f"train.{key}", f"'{part}' is not a mapping")
        node = child
    node[parts[-1]] = value


def parse_overrides(overrides: Sequence[str]) -> list[tuple[str, Any]]:
    """``["a.b=1", ...]`` into ``[("a.b", 1), ...]`` with YAML-typed values."""
    out = []
    for item in overrides:
        if "=" not in item:
            raise ConfigError("train", f"override {item!r} must look like key=value")
        key, raw = item.split("=", 1)
        try:
            value = _yaml_load(raw)
        except yaml.YAMLError as err:
            problem = " ".join(str(err).split())
            raise ConfigError(
                f"train.{key.strip()}", f"unreadable value {raw!r} ({problem})"
            ) from None
        out.append((key.strip(), value))
    return out


def resolve_path(source: str | Path) -> Path:
    """A config path, or a bare name in ``configs/train/``."""
    path = Path(source)
    if not path.suffix:
        path = config_dir() / "train" / f"{source}.yaml"
    if not path.is_file():
        available = sorted(p.stem for p in (config_dir() / "train").glob("*.yaml"))
        raise FileNotFoundError(
            f"training config {str(source)!r} not found; available: {available}"
        )
    return path


def train_config_from_dict(data: Mapping[str, Any]) -> TrainConfig:
    """Validate a raw mapping (with or without the top-level ``train:`` key)."""
    raw = dict(data.get("train", data)) if isinstance(data, Mapping) else None
    if raw is None:
        raise ConfigError("train", "expected a mapping")
    allowed = {f.name for f in fields(TrainConfig)}
    for key in raw:
        if key not in allowed:
            raise ConfigError(f"train.{key}", f"unknown key; allowed keys: {sorted(allowed)}")
    if "eval_baselines" in raw:
        raw["eval_baselines"] = tuple(raw["eval_baselines"] or ())
    return TrainConfig(**raw)


def load_train_config(
    source: str | Path | Mapping[str, Any], overrides: Sequence[str] = ()
) -> TrainConfig:
    """Load a training config and apply dotted ``key=value`` overrides."""
    if isinstance(source, Mapping):
        where, loaded = "train", copy.deepcopy(dict(source))
    else:
        path = resolve_path(source)
        where = str(path)
        try:
            loaded = _yaml_load(path.read_text()) or {}
        except yaml.YAMLError as err:
            problem = " ".join(str(err).split())
            raise ConfigError(where, f"unreadable YAML ({problem})") from None
    # Unwrap ``train:`` first, so that overrides apply to the settings themselves.
    if isinstance(loaded, Mapping):
        loaded = loaded.get("train", loaded)
    if not isinstance(loaded, Mapping):
        raise ConfigError(where, "expected a mapping of training settings")
    data = dict(loaded)
    for key, value in parse_overrides(overrides):
        # Error messages name fields "train.<key>": accept that spelling as well.
        _set_dotted(data, key.removeprefix("train."), value)
    return train_config_from_dict(data)
