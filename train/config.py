"""Training configuration: YAML (``configs/train/NAME.yaml``) plus ``-o key=value`` overrides.

rl-baselines3-zoo style: hyper-parameters live in YAML, dotted command-line overrides
(``-o ppo.learning_rate=1e-4 -o env.num_drones=4``) are applied on top, and the
resolved config is saved into every run folder (``config.yaml``). Unknown keys and
wrong types raise :class:`rcdpr_env.validation.ConfigError` naming the field.
"""

from __future__ import annotations

import copy
import inspect
import json
import re
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import yaml

from rcdpr_env.config import config_dir
from rcdpr_env.envs.scenes import DEFAULT_TASK
from rcdpr_env.envs.tasks import parse_reward_weights
from rcdpr_env.validation import (
    ConfigError,
    boolean,
    check_keys,
    choice,
    integer,
    load_yaml,
    number,
    parse_override,
    positive,
    store,
)

MODES = ("single", "shared")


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
    "use_sde_at_warmup",
    "sde_sample_freq",
    "policy_kwargs",
}
"""SAC constructor arguments that may be set from the config (``sac:``)."""

ARS_KEYS = {
    "directions",
    "top_directions",
    "noise",
    "step_size",
    "seeds_per_direction",
    "harmonics",
    "reward_weights",
}
"""Settings of augmented random search (``ars:``, :mod:`rcdpr_train.engines.ars`)."""

ALGOS = {"ppo": PPO_KEYS, "sac": SAC_KEYS, "mappo": PPO_KEYS, "ars": ARS_KEYS}
"""The algorithm of a run (``algo:``) and the keys of its section: stable-baselines3's
PPO and SAC, or augmented random search of a linear policy."""

SECTIONS = {"ppo": "ppo", "sac": "sac", "mappo": "ppo", "ars": "ars"}
"""The config section holding each algorithm's settings: mappo (PPO with a centralised
critic, :mod:`rcdpr_agents.mappo`) is PPO and reads ``ppo:``."""


VEC_ENVS = ("subproc", "dummy", "batched")

DEVICE_PATTERN = re.compile(r"(cpu|auto|mps|cuda(:\d+)?)")
"""Devices a run may name (PyTorch's device strings)."""

MAX_SEED = 2**31 - 1
"""Largest first seed: leaves room below numpy's 2**32 - 1 for the seeds counted up from it."""

TUNING_SEEDS = range(10_000, 20_000)
"""Episode seeds for tuning (``eval_seed``, the searches): never reported as results."""

DIAGNOSIS_SEEDS = range(20_000, 100_000)
"""Episode seeds for looking into a result after the fact, used for nothing else."""

TRAINING_SEED_BASE = 100_000
"""Training seeds (and ARS's training episodes) are at or above this; evaluation seeds
(1000-1004 in the tables, 1000-1019 in the benchmark) are below :data:`TUNING_SEEDS`."""

ENGINES = ("sb3", "rllib")
"""Who trains: stable-baselines3 in this process, or RLlib on a Ray cluster (local or not)."""

RLLIB_KEYS = ("num_env_runners", "num_learners", "policies")
"""Settings of the ``rllib:`` section (engine: rllib): Ray actors that step envs (0: in the
driver), learner actors (0: in the driver), one policy ``shared`` by the drones or one
``per_drone``."""
RLLIB_POLICIES = ("shared", "per_drone")

RESUME_SETTINGS = (
    "total_timesteps",
    "checkpoint_every",
    "eval_every",
    "eval_baselines",
    "device",
    "torch_threads",
    "vec_env",
)
"""The settings a run's ``config.yaml`` may change before ``--resume``: how far the run goes,
how often it saves and evaluates, which baselines it is compared with, where and on how
many threads it computes, how its envs are stepped (every ``vec_env`` gives the same
trajectories). Every other setting shapes what the run learns (the task and its env, the
algorithm and its settings, the seed, the number of envs, the evaluation seeds that pick
``best/``) and must stay what the checkpoint was trained with
(:meth:`TrainConfig.training_settings`)."""

LR_SCHEDULES = ("constant", "linear")
"""The learning rate over a run: ``constant``, or ``linear`` from the section's
``learning_rate`` down to 0 at ``total_timesteps`` (the usual PPO anneal, which lets a
fine-tune settle instead of jittering at a fixed step size)."""

# Ranges of the algorithm settings: (kind, low, high, low_open); kind "int" or "float".

_RANGES: dict[str, tuple[str, float, float, bool]] = {
    "learning_rate": ("float", 0.0, 1.0, True),
    "n_steps": ("int", 1, 1e9, False),
    "batch_size": ("int", 1, 1e9, False),
    "n_epochs": ("int", 1, 1e6, False),
    "gamma": ("float", 0.0, 1.0, True),
    "gae_lambda": ("float", 0.0, 1.0, False),
    "clip_range": ("float", 0.0, 10.0, True),
    "vf_coef": ("float", 0.0, 1e6, False),
    "max_grad_norm": ("float", 0.0, 1e6, True),
    "buffer_size": ("int", 1, 1e12, False),
    "learning_starts": ("int", 0, 1e12, False),
    "tau": ("float", 0.0, 1.0, True),
    "gradient_steps": ("int", -1, 1e9, False),
    "sde_sample_freq": ("int", -1, 1e9, False),
    "directions": ("int", 1, 1e6, False),
    "top_directions": ("int", 1, 1e6, False),
    "noise": ("float", 0.0, 1e3, True),
    "step_size": ("float", 0.0, 1e3, True),
    "seeds_per_direction": ("int", 1, 1e6, False),
    "harmonics": ("int", 0, 64, False),
}


def _policy_keywords(section: str) -> set[str]:
    """The keywords the section's stable-baselines3 policy class takes (``policy_kwargs``)."""
    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.sac.policies import SACPolicy

    policy: type = {"ppo": ActorCriticPolicy, "sac": SACPolicy}[section]
    given_by_sb3 = {"observation_space", "action_space", "lr_schedule"}
    return set(inspect.signature(policy).parameters) - given_by_sb3


def _check_policy_kwargs(section: str, kwargs: Any) -> None:
    """``policy_kwargs``: a mapping of the policy class's keywords, ``net_arch`` a list of
    layer sizes >= 1 (or SB3's per-network dicts)."""
    kwargs = {} if kwargs is None else kwargs
    if not isinstance(kwargs, Mapping):
        raise ConfigError(f"train.{section}.policy_kwargs", f"must be a mapping, got {kwargs!r}")
    allowed = _policy_keywords(section)
    for key in kwargs:
        if key not in allowed:
            raise ConfigError(
                f"train.{section}.policy_kwargs.{key}", f"unknown key; allowed: {sorted(allowed)}"
            )
    arch = kwargs.get("net_arch")
    if arch is None:
        return
    if not arch or isinstance(arch, str) or not isinstance(arch, (list, tuple)):
        raise ConfigError(
            f"train.{section}.policy_kwargs.net_arch", f"must be a list of sizes, got {arch!r}"
        )
    for size in arch:
        if not isinstance(size, Mapping):  # per-network dicts are SB3's own format
            integer(size, f"train.{section}.policy_kwargs.net_arch", 1)


def _check_algorithm_settings(section: str, settings: Mapping[str, Any]) -> dict[str, Any]:
    """The numeric settings of ``ppo:`` / ``sac:`` checked against :data:`_RANGES` and
    normalised; ``policy_kwargs.net_arch`` a list of layer sizes >= 1."""
    out = dict(settings)
    for key, value in settings.items():
        path = f"train.{section}.{key}"
        if key in _RANGES:
            kind, low, high, low_open = _RANGES[key]
            x: float = integer(value, path) if kind == "int" else number(value, path)
            if not (low < x if low_open else low <= x) or x > high:
                bracket = "(" if low_open else "["
                raise ConfigError(path, f"must be in {bracket}{low:g}, {high:g}], got {value!r}")
            out[key] = x
        elif key in ("use_sde", "use_sde_at_warmup"):
            out[key] = boolean(value, path)
        elif key == "ent_coef" and not (section == "sac" and str(value).startswith("auto")):
            out[key] = number(value, path)
            if out[key] < 0:
                raise ConfigError(path, f"must be >= 0, got {value!r}")
    if section in ("ppo", "sac"):
        _check_policy_kwargs(section, settings.get("policy_kwargs"))
    return out


@dataclass(frozen=True)
class TrainConfig:
    """A resolved training run: task and env overrides, algorithm settings, logistics."""

    task: str = DEFAULT_TASK
    mode: str = "single"  # single policy (Gymnasium) or one policy shared by drones (PettingZoo)
    algo: str = "ppo"  # ppo | sac | mappo (stable-baselines3) | ars; settings in SECTIONS[algo]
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
    # best/ only among evaluations whose payload error is within this multiple of the first
    # eval baseline's on the same tuning episodes (a tracking bar the reward prices weakly)
    best_payload_err_ratio: float | None = None
    device: str = "cpu"
    torch_threads: int = 1  # PyTorch's CPU threads (the envs use the other cores)
    ppo: Mapping[str, Any] = field(default_factory=dict)
    sac: Mapping[str, Any] = field(default_factory=dict)
    ars: Mapping[str, Any] = field(default_factory=dict)  # algo: ars; keys ARS_KEYS
    pretrain: Mapping[str, Any] = field(default_factory=dict)  # behaviour-cloning warm start
    init_from: str | None = None  # fine-tune: start from this run folder's (or .zip's) weights
    lr_schedule: str = "constant"  # constant | linear (to 0 at total_timesteps), LR_SCHEDULES
    curriculum: Mapping[str, Any] = field(default_factory=dict)  # a drawn range, moved in training
    residual: str | None = None  # learn a correction to this feedback law (RESIDUAL_LAWS)
    engine: str = "sb3"  # sb3 | rllib (rcdpr_train.engines.rllib)
    rllib: Mapping[str, Any] = field(default_factory=dict)  # engine: rllib; keys RLLIB_KEYS

    def __post_init__(self) -> None:
        self._check_logistics()
        self._check_algorithm()
        self._check_ars()
        self._check_residual()
        self._check_engine()
        self._check_curriculum()
        self._check_best_rule()

    def _check_logistics(self) -> None:
        """Task, mode, counts, seeds, switches, device and evaluation baselines."""
        from rcdpr_agents.baselines import baselines_for
        from rcdpr_env.envs.scenes import task_names

        choice(self.task, task_names(), "train.task")
        choice(self.mode, MODES, "train.mode")
        choice(self.vec_env, VEC_ENVS, "train.vec_env")
        counts = ("total_timesteps", "n_envs", "checkpoint_every", "eval_every", "torch_threads")
        for name in counts:
            store(self, name, integer(getattr(self, name), f"train.{name}", 1))
        store(self, "eval_episodes", integer(self.eval_episodes, "train.eval_episodes", 0))
        # numpy's and torch's seeds: 32-bit unsigned (envs and evaluations count up from them)
        store(self, "seed", integer(self.seed, "train.seed", 0, MAX_SEED))
        store(self, "eval_seed", integer(self.eval_seed, "train.eval_seed", 0, MAX_SEED))
        for name in ("normalize_obs", "normalize_reward"):
            store(self, name, boolean(getattr(self, name), f"train.{name}"))
        if not isinstance(self.device, str) or not DEVICE_PATTERN.fullmatch(self.device):
            raise ConfigError(
                "train.device", f"must be cpu, cuda, cuda:N, mps or auto, got {self.device!r}"
            )
        if isinstance(self.eval_baselines, str) or not isinstance(
            self.eval_baselines, (list, tuple)
        ):
            raise ConfigError(
                "train.eval_baselines", f"must be a list of names, got {self.eval_baselines!r}"
            )
        allowed = baselines_for(self.task)
        for name in self.eval_baselines:
            if name not in allowed:
                raise ConfigError(
                    "train.eval_baselines", f"{name!r} is not one of {self.task}'s {allowed}"
                )

    def _check_best_rule(self) -> None:
        """``best_payload_err_ratio``: a positive finite multiple, for a run that evaluates
        checkpoints against a reference baseline and so keeps a ``best/`` (any algorithm of
        the sb3 engine, ars too; rllib, which must not evaluate, is refused by the first
        condition)."""
        if self.best_payload_err_ratio is None:
            return
        path = "train.best_payload_err_ratio"
        store(self, "best_payload_err_ratio", positive(self.best_payload_err_ratio, path))
        if not self.eval_baselines or self.eval_episodes == 0:
            raise ConfigError(
                path, "needs eval_episodes > 0 and eval_baselines (the first is the reference)"
            )

    def _check_algorithm(self) -> None:
        """``algo``, the mapping sections, the algorithm settings and the warm start."""
        from rcdpr_train.engines.pretrain import check_labeller, check_pretrain

        choice(self.algo, tuple(ALGOS), "train.algo")
        choice(self.lr_schedule, LR_SCHEDULES, "train.lr_schedule")
        for name in ("env", "ppo", "sac", "ars", "pretrain", "rllib", "curriculum"):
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
            store(self, section, _check_algorithm_settings(section, getattr(self, section)))
        if self.algo == "mappo" and self.mode != "shared":
            raise ConfigError(
                "train.algo", "mappo (centralised critic over the drones) needs mode: shared"
            )
        if self.pretrain and self.algo != "ppo":
            raise ConfigError("train.pretrain", "the imitation warm start is for algo: ppo")
        check_pretrain(self.pretrain)
        if self.pretrain:
            check_labeller(self.pretrain["baseline"], self.task, self.env)
        if self.init_from is not None:
            if not isinstance(self.init_from, str) or not self.init_from:
                raise ConfigError(
                    "train.init_from",
                    f"must be a run folder or .zip (.npz: ars) path, got {self.init_from!r}",
                )
            if self.pretrain:
                raise ConfigError(
                    "train.init_from", "one warm start at a time: drop pretrain or init_from"
                )

    def _check_ars(self) -> None:
        """What augmented random search of a linear policy shared by the drones needs: it
        acts on the raw observations and scales its steps by the spread of the returns
        (so no normalisation) and has no learning rate to schedule."""
        if self.algo != "ars":
            return
        needs = {
            "train.mode": (self.mode == "shared", "shared (one linear policy per drone)"),
            "train.normalize_obs": (not self.normalize_obs, "false"),
            "train.normalize_reward": (
                not self.normalize_reward,
                "false (the step is scaled by the spread of the returns)",
            ),
            "train.lr_schedule": (self.lr_schedule == "constant", "constant"),
        }
        for path, (ok, wanted) in needs.items():
            if not ok:
                raise ConfigError(path, f"must be {wanted} with algo: ars")
        from rcdpr_train.engines.ars import DEFAULT_ARS

        directions = self.ars.get("directions", DEFAULT_ARS["directions"])
        top = self.ars.get("top_directions", DEFAULT_ARS["top_directions"])
        if top > directions:
            raise ConfigError(
                "train.ars.top_directions",
                f"must be at most ars.directions ({directions}), got {top}",
            )
        self._check_search_weights()

    def _check_search_weights(self) -> None:
        """``ars.reward_weights``: reward terms and weights >= 0, as the task's."""
        weights = self.ars.get("reward_weights")
        if weights is not None:
            parse_reward_weights(weights, "train.ars.reward_weights")

    def _check_residual(self) -> None:
        """``residual``: a law of :data:`~rcdpr_agents.residual.RESIDUAL_LAWS` the task
        runs, in an interface the law acts in (its ``action_modes``), stepped in this
        process (``vec_env: batched``, where the wrapper reads each env's task), with no
        cloning warm start;
        or (``algo: ars``) a run folder trained on the task, in its training env."""
        from rcdpr_agents.residual import is_trained_base, residual_law

        if self.residual is None:
            return
        try:
            base = residual_law(self.residual, self.task)
        except ValueError as err:
            raise ConfigError("train.residual", str(err)) from None
        if is_trained_base(self.residual):
            if self.algo != "ars":
                raise ConfigError("train.residual", "a trained run folder is a base for algo: ars")
            trained = getattr(base, "env_overrides", {})
            if dict(self.env) != trained:
                raise ConfigError(
                    "train.residual",
                    f"{self.residual} acts in its training env {trained}: set train.env to it "
                    f"(got {dict(self.env)})",
                )
            return
        mode = self.env.get("action_mode", "rate")
        modes = getattr(base, "action_modes", ())
        if mode not in modes:
            raise ConfigError(
                "train.residual",
                f"{self.residual} acts in env.action_mode {modes}, got {mode!r}",
            )
        if self.vec_env != "batched" and self.algo != "ars":  # ars runs whole episodes
            raise ConfigError("train.residual", "needs vec_env: batched")
        if self.pretrain:
            raise ConfigError(
                "train.residual", "one warm start at a time: drop pretrain (the law is the start)"
            )

    def _check_engine(self) -> None:
        """``engine`` and the ``rllib:`` section; what the RLlib engine supports."""
        choice(self.engine, ENGINES, "train.engine")
        check_keys(self.rllib, set(RLLIB_KEYS), "train.rllib")
        if self.engine != "rllib":
            for key in self.rllib:
                raise ConfigError(
                    f"train.rllib.{key}", f"a setting of engine: rllib (engine is {self.engine})"
                )
            return
        rllib: dict[str, Any] = {
            "num_env_runners": integer(
                self.rllib.get("num_env_runners", 1), "train.rllib.num_env_runners", 0
            ),
            "num_learners": integer(
                self.rllib.get("num_learners", 0), "train.rllib.num_learners", 0
            ),
            "policies": choice(
                self.rllib.get("policies", "shared"), RLLIB_POLICIES, "train.rllib.policies"
            ),
        }
        store(self, "rllib", rllib)
        needs = {
            "train.algo": (self.algo in ("ppo", "mappo"), "ppo or mappo"),
            "train.mode": (self.mode == "shared", "shared (one agent per drone)"),
            "train.normalize_obs": (not self.normalize_obs, "false"),
            "train.normalize_reward": (not self.normalize_reward, "false"),
            "train.eval_episodes": (self.eval_episodes == 0, "0 (evaluate with rcdpr-eval)"),
            "train.pretrain": (not self.pretrain, "empty"),
            "train.init_from": (self.init_from is None, "unset"),
            "train.lr_schedule": (self.lr_schedule == "constant", "constant"),
            "train.residual": (self.residual is None, "unset"),
        }
        for path, (ok, wanted) in needs.items():
            if not ok:
                raise ConfigError(path, f"must be {wanted} with engine: rllib")
        runners = rllib["num_env_runners"]
        if runners and self.n_envs % runners:
            raise ConfigError(
                "train.n_envs",
                f"must be a multiple of rllib.num_env_runners ({runners}), got {self.n_envs}",
            )

    def _check_curriculum(self) -> None:
        """``curriculum``: a range the task draws, moved by the SB3 engine in the one
        process that holds the training envs (``rcdpr_train.engines.curriculum``)."""
        from rcdpr_train.engines.curriculum import curriculum_of

        if not self.curriculum:
            return
        needs = {
            "train.algo": (self.algo != "ars", "ppo, mappo or sac"),
            "train.engine": (self.engine == "sb3", "sb3"),
            "train.vec_env": (self.vec_env == "batched", "batched (one process holds the envs)"),
        }
        for path, (ok, wanted) in needs.items():
            if not ok:
                raise ConfigError(path, f"must be {wanted} with a curriculum")
        curriculum_of(self.curriculum, self.task, self.env, self.total_timesteps)

    def to_dict(self) -> dict[str, Any]:
        """Plain data for ``config.yaml``."""
        out = asdict(self)
        out["eval_baselines"] = list(self.eval_baselines)
        out["env"], out["ppo"], out["sac"] = dict(self.env), dict(self.ppo), dict(self.sac)
        out["ars"] = dict(self.ars)
        out["pretrain"], out["rllib"] = dict(self.pretrain), dict(self.rllib)
        out["curriculum"] = dict(self.curriculum)
        return out

    def training_settings(self) -> dict[str, Any]:
        """The settings that shape what the run learns (all but :data:`RESUME_SETTINGS`), as
        JSON data: what every checkpoint records it was trained with, so that ``--resume``
        can refuse a ``config.yaml`` edited since."""
        shaping = {k: v for k, v in self.to_dict().items() if k not in RESUME_SETTINGS}
        data: dict[str, Any] = json.loads(json.dumps(shaping, default=str))
        return data


def _set_dotted(data: dict[str, Any], key: str, value: Any, root: str = "train") -> None:
    parts = key.split(".")
    node = data
    for part in parts[:-1]:
        child = node.get(part)
        if child is None:
            child = node[part] = {}
        if not isinstance(child, dict):
            raise ConfigError(f"{root}.{key}", f"'{part}' is not a mapping")
        node = child
    node[parts[-1]] = value


def parse_overrides(overrides: Sequence[str], root: str = "train") -> list[tuple[str, Any]]:
    """``["a.b=1", ...]`` into ``[("a.b", 1), ...]`` with YAML-typed values; errors name
    the field as ``ROOT.a.b``."""
    return [parse_override(item, root) for item in overrides]


def nested_overrides(overrides: Sequence[str], root: str) -> dict[str, Any]:
    """``["goal.changes=3", "max_rate=0.4"]`` as ``{"goal": {"changes": 3}, "max_rate":
    0.4}``: dotted keys reach into nested settings, as in a YAML file."""
    data: dict[str, Any] = {}
    for key, value in parse_overrides(overrides, root):
        _set_dotted(data, key, value, root)
    return data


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
    if isinstance(raw.get("eval_baselines"), list):
        raw["eval_baselines"] = tuple(raw["eval_baselines"])
    elif raw.get("eval_baselines", ()) is None:
        raw["eval_baselines"] = ()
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
            loaded = load_yaml(path.read_text()) or {}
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
