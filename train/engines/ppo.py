"""PPO or SAC (stable-baselines3) on the transport task: one policy, or one shared by drones.

(``algo: ars``, random search of a linear policy, is :mod:`rcdpr_train.engines.ars`; ``train`` and
``resume`` hand such runs to it.)

``algo`` in the config picks the algorithm, its section (``ppo:`` / ``sac:``; ``mappo``,
PPO with a centralised critic (:mod:`rcdpr_agents.mappo`), reads ``ppo:``) the settings on top of
the defaults in :data:`ALGORITHMS`. ``train(cfg, run_dir)`` starts a run;
``resume(run_dir)`` continues one from its latest checkpoint with the same step count,
optimiser and normalisation state (SAC's replay buffer is not checkpointed: a resumed SAC
run refills it). ``init_from`` fine-tunes: a new run (its own step count, settings and
reward normalisation) that starts from another run's weights. A stop request (Ctrl-C or
SIGTERM under :func:`rcdpr_train.engines.interrupt.stop_on_signals`, or a KeyboardInterrupt)
saves a checkpoint before returning.
"""

from __future__ import annotations

import copy
import json
import os
import sys
import zipfile
from pathlib import Path
from typing import Any

import torch
import yaml
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import CallbackList
from stable_baselines3.common.logger import (
    CSVOutputFormat,
    HumanOutputFormat,
    Logger,
    TensorBoardOutputFormat,
)
from stable_baselines3.common.utils import LinearSchedule
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from rcdpr_env.validation import ConfigError
from rcdpr_train.checkpoints import (
    CheckpointError,
    atomic_write,
    atomic_write_text,
    check_new_run_dir,
    latest_checkpoint,
    load_run_config,
    resume_from_checkpoint,
    save_checkpoint,
    save_obs_norm,
)
from rcdpr_train.config import SECTIONS, TrainConfig
from rcdpr_train.engines.callbacks import (
    EpisodeInfoLogger,
    PeriodicCheckpoint,
    PeriodicEvaluation,
    StopOnRequest,
)
from rcdpr_train.engines.curriculum import (
    Curriculum,
    CurriculumStep,
    apply_curriculum,
    curriculum_of,
)
from rcdpr_train.engines.interrupt import is_interrupt
from rcdpr_train.engines.vec import make_vec_env

DEFAULT_PPO: dict[str, Any] = {
    "learning_rate": 3e-4,
    "n_steps": 256,
    "batch_size": 256,
    "n_epochs": 10,
    "gamma": 0.99,
    "gae_lambda": 0.95,
    "clip_range": 0.2,
    "ent_coef": 0.0,
    "policy_kwargs": {"net_arch": [128, 128]},
}

DEFAULT_SAC: dict[str, Any] = {
    "learning_rate": 3e-4,
    "buffer_size": 300_000,
    "learning_starts": 5_000,
    "batch_size": 256,
    "gamma": 0.99,
    "train_freq": 1,
    "gradient_steps": 1,
    "policy_kwargs": {"net_arch": [128, 128]},
}

ALGORITHMS: dict[str, tuple[type[BaseAlgorithm], dict[str, Any]]] = {
    "ppo": (PPO, DEFAULT_PPO),
    "sac": (SAC, DEFAULT_SAC),
    "mappo": (PPO, DEFAULT_PPO),  # with rcdpr_agents.mappo.CentralisedCriticPolicy
}
"""Algorithm class and default settings per ``algo``."""


def _settings(cfg: TrainConfig) -> dict[str, Any]:
    """The algorithm's constructor settings: defaults, the config's section, and the
    learning rate as SB3's schedule when ``lr_schedule`` is ``linear``. A deep copy: SB3
    writes into the ``policy_kwargs`` it is given (SAC adds ``use_sde``), which would
    change the config the run then saves."""
    section = copy.deepcopy(dict(getattr(cfg, SECTIONS[cfg.algo])))
    settings = {**copy.deepcopy(ALGORITHMS[cfg.algo][1]), **section}
    if cfg.lr_schedule == "linear":
        # SB3 calls it with the progress remaining, 1 at the run's start and 0 at
        # total_timesteps (resumes included: it counts from the model's own step).
        settings["learning_rate"] = LinearSchedule(float(settings["learning_rate"]), 0.0, 1.0)
    return settings


def _with_normalisation(cfg: TrainConfig, venv: VecEnv) -> VecEnv:
    if not (cfg.normalize_obs or cfg.normalize_reward):
        return venv
    return VecNormalize(
        venv,
        norm_obs=cfg.normalize_obs,
        norm_reward=cfg.normalize_reward,
        clip_obs=10.0,
        gamma=float(_settings(cfg)["gamma"]),
    )


def _vecnorm(venv: VecEnv) -> VecNormalize | None:
    return venv if isinstance(venv, VecNormalize) else None


class AppendingCSVOutputFormat(CSVOutputFormat):
    """SB3's CSV log, but an existing file is continued rather than truncated (resume)."""

    def __init__(self, filename: str) -> None:
        path = Path(filename)
        if not path.is_file() or path.stat().st_size == 0:
            super().__init__(filename)
            return
        self.file = open(filename, "r+")  # noqa: SIM115 - closed by Logger.close
        header = self.file.readline().rstrip("\n")
        self.keys = header.split(",") if header else []
        self.file.seek(0, os.SEEK_END)
        self.separator = ","
        self.quotechar = '"'


def training_logger(run_dir: Path, echo: bool = True) -> Logger:
    """stdout table (keys up to 64 characters: ``eval/<policy>/<metric>`` would collide
    when truncated to SB3's default 36; none without ``echo``: rcdpr-bench shows a
    progress bar instead), ``tb/progress.csv`` (continued on resume) and TensorBoard."""
    folder = run_dir / "tb"
    folder.mkdir(parents=True, exist_ok=True)
    formats = [
        AppendingCSVOutputFormat(str(folder / "progress.csv")),
        TensorBoardOutputFormat(str(folder)),
    ]
    if echo:
        formats.insert(0, HumanOutputFormat(sys.stdout, max_length=64))
    return Logger(folder=str(folder), output_formats=formats)


def _callbacks(
    cfg: TrainConfig,
    run_dir: Path,
    venv: VecEnv,
    model_is_fresh: bool,
    curriculum: Curriculum | None,
) -> CallbackList:
    from rcdpr_train.report.evaluate import evaluation_during_training

    callbacks = [
        StopOnRequest(),
        EpisodeInfoLogger(),
        PeriodicCheckpoint(run_dir, cfg, _vecnorm(venv)),
    ]
    critic_rollouts = int(cfg.pretrain.get("critic_rollouts", 0))
    if critic_rollouts > 0 and model_is_fresh:
        from rcdpr_train.engines.pretrain import FrozenActor

        callbacks.append(FrozenActor(critic_rollouts))
    if curriculum is not None:
        callbacks.append(CurriculumStep(curriculum, venv))
    if cfg.eval_episodes > 0:
        callbacks.append(
            PeriodicEvaluation(cfg.eval_every, evaluation_during_training(cfg, run_dir, venv))
        )
    return CallbackList(callbacks)


def _learn(
    model: BaseAlgorithm,
    cfg: TrainConfig,
    run_dir: Path,
    venv: VecEnv,
    remaining: int,
    progress_bar: bool,
    echo: bool,
) -> bool:
    """Train for ``remaining`` steps; False if interrupted (a checkpoint is saved either way)."""
    model.set_logger(training_logger(run_dir, echo))
    target = model.num_timesteps + remaining
    curriculum = curriculum_of(cfg.curriculum, cfg.task, cfg.env, cfg.total_timesteps)
    if curriculum is not None:  # the episodes the first reset draws follow it too
        apply_curriculum(venv, curriculum, model.num_timesteps)
    try:
        model.learn(
            total_timesteps=remaining,
            callback=_callbacks(cfg, run_dir, venv, model.num_timesteps == 0, curriculum),
            reset_num_timesteps=False,
            progress_bar=progress_bar,
            tb_log_name=cfg.algo,
        )
    except (
        KeyboardInterrupt,
        SystemError,
    ) as err:  # a second signal (rcdpr_train.engines.interrupt)
        if not is_interrupt(err):
            raise
    finally:
        model.logger.close()
    completed = model.num_timesteps >= target
    # The deployable policy is refreshed on interruption too, so an interrupted run
    # can be evaluated; resuming continues from the checkpoint.
    save_checkpoint(run_dir, model, _vecnorm(venv), cfg)
    _final_save(run_dir, model, venv)
    return completed


def _initial_weights_path(source: str) -> Path:
    """The ``model.zip`` that ``init_from`` names: a run folder or a ``.zip``, relative to
    the working directory or, in a checkout, to the repository (``policies/...``)."""
    from rcdpr_agents.learned import read_obs_norm, resolve_run_path

    path = resolve_run_path(source)
    model = path / "model.zip" if path.is_dir() else path
    if not model.is_file():
        raise ConfigError("train.init_from", f"{source}: no run folder with model.zip, nor a .zip")
    if path.is_dir() and read_obs_norm(path / "obs_norm.npz") is not None:
        raise ConfigError(
            "train.init_from",
            f"{source} was trained with normalize_obs: its running statistics would "
            "start over; fine-tune only runs without observation normalisation",
        )
    return model


def _load_initial_weights(model: BaseAlgorithm, source: str, device: str) -> None:
    """Fine-tuning: the policy (and optimiser) weights of ``source`` in a freshly built
    model, by SB3's ``set_parameters``; the architectures must match exactly."""
    path = _initial_weights_path(source)
    try:
        model.set_parameters(str(path), exact_match=True, device=device)
    except (RuntimeError, ValueError, KeyError) as err:
        raise ConfigError(
            "train.init_from", f"{path}: its weights do not fit this model ({err})"
        ) from None


def _zero_correction(model: BaseAlgorithm) -> None:
    """A residual policy's first action is the law's: the layer that outputs the action
    mean (PPO's ``action_net``, SAC's ``actor.mu``) starts at zero weights and bias."""
    policy: Any = model.policy
    layer = policy.actor.mu if hasattr(policy, "actor") else policy.action_net
    with torch.no_grad():
        layer.weight.zero_()
        layer.bias.zero_()


def train(cfg: TrainConfig, run_dir: Path, progress_bar: bool = True, echo: bool = True) -> bool:
    """Start a new run in ``run_dir``: a new or empty folder (a run's own is refused, so is
    one holding anything else, which the run's files could overwrite). ``echo``: print
    the training log's table to stdout (SB3 engines)."""
    check_new_run_dir(run_dir)
    return _start(cfg, run_dir, progress_bar, echo)


def _start(cfg: TrainConfig, run_dir: Path, progress_bar: bool, echo: bool) -> bool:
    """Train ``cfg`` from scratch in ``run_dir`` (writing or rewriting its config)."""
    if cfg.algo == "ars":
        from rcdpr_train.engines import ars

        return ars.start(cfg, run_dir)
    # The env and the model are built before anything is written, so bad settings leave
    # no half-made run folder behind (one that --run-dir would then refuse).
    torch.set_num_threads(cfg.torch_threads)
    venv = _with_normalisation(cfg, make_vec_env(cfg))
    try:
        algorithm = ALGORITHMS[cfg.algo][0]
        policy: Any = "MlpPolicy"
        settings = _settings(cfg)
        if cfg.algo == "mappo":
            from rcdpr_agents.mappo import centralised_critic

            policy, settings = centralised_critic(venv, settings)
        try:
            model = algorithm(policy, venv, seed=cfg.seed, device=cfg.device, verbose=0, **settings)
        except (TypeError, ValueError, AssertionError) as err:
            section = SECTIONS[cfg.algo]
            raise ConfigError(f"train.{section}", f"invalid {cfg.algo} settings ({err})") from None
        if cfg.init_from is not None:
            _load_initial_weights(model, cfg.init_from, cfg.device)
        elif cfg.residual is not None:
            _zero_correction(model)
        run_dir.mkdir(parents=True, exist_ok=True)
        atomic_write_text(
            run_dir / "config.yaml", yaml.safe_dump({"train": cfg.to_dict()}, sort_keys=False)
        )
        if cfg.pretrain:
            from rcdpr_train.engines.pretrain import warm_start

            fit = warm_start(
                model, _vecnorm(venv), cfg.pretrain, cfg.task, cfg.env, shared=cfg.mode == "shared"
            )
            atomic_write_text(run_dir / "pretrain.json", json.dumps(fit, indent=2) + "\n")
        return _learn(model, cfg, run_dir, venv, cfg.total_timesteps, progress_bar, echo)
    finally:
        venv.close()


def _final_save(run_dir: Path, model: Any, venv: VecEnv) -> None:
    """The policy a user loads: ``model.zip`` and ``obs_norm.npz`` (each written atomically)."""
    atomic_write(run_dir / "model.zip", lambda p: model.save(p))
    save_obs_norm(run_dir / "obs_norm.npz", _vecnorm(venv))


def _final_save_matches(run_dir: Path, step: int) -> bool:
    """Whether ``model.zip`` and ``obs_norm.npz`` exist and the model is at ``step`` (read
    from the zip's JSON, nothing unpickled)."""
    if not (run_dir / "obs_norm.npz").is_file():
        return False
    try:
        data = json.loads(zipfile.ZipFile(run_dir / "model.zip").read("data"))
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return False
    return data.get("num_timesteps") == step


def resume(run_dir: Path, progress_bar: bool = True, echo: bool = True) -> bool:
    """Continue a run from its latest checkpoint up to its ``total_timesteps``; a run that
    failed before its first checkpoint starts again from its saved config
    (:func:`~rcdpr_train.checkpoints.resume_from_checkpoint` says which, or refuses)."""
    cfg = load_run_config(run_dir)
    if not resume_from_checkpoint(run_dir, cfg):
        print(json.dumps({"run_dir": str(run_dir), "status": "no checkpoint: starting over"}))
        return _start(cfg, run_dir, progress_bar, echo)
    if cfg.algo == "ars":
        from rcdpr_train.engines import ars

        return ars.resume(cfg, run_dir)
    torch.set_num_threads(cfg.torch_threads)
    model_path, norm_path, step = latest_checkpoint(run_dir)
    venv: VecEnv = make_vec_env(cfg)
    try:
        if norm_path is not None:
            try:
                venv = VecNormalize.load(str(norm_path), venv)
            except Exception as err:
                raise CheckpointError(
                    f"{norm_path}: cannot load normalisation ({type(err).__name__}: {err})"
                ) from None
        try:
            from rcdpr_agents.learned import custom_objects

            model = ALGORITHMS[cfg.algo][0].load(
                model_path, env=venv, device=cfg.device, custom_objects=custom_objects(cfg.algo)
            )
        except Exception as err:
            raise CheckpointError(f"{model_path}: cannot load checkpoint ({err})") from None
        if int(model.num_timesteps) != step:  # the model's own count is the truth
            raise CheckpointError(
                f"{run_dir}: latest.json says step {step}, its model has "
                f"{model.num_timesteps}; the checkpoint index is corrupt"
            )
        remaining = cfg.total_timesteps - step
        if remaining <= 0:
            # A kill during the final save may have left no model.zip / obs_norm.npz, or
            # a stale model.zip from an earlier interruption: write them from the checkpoint.
            if not _final_save_matches(run_dir, step):
                _final_save(run_dir, model, venv)
            print(
                json.dumps(
                    {"run_dir": str(run_dir), "status": "already complete", "num_timesteps": step}
                )
            )
            return True
        return _learn(model, cfg, run_dir, venv, remaining, progress_bar, echo)
    finally:
        venv.close()
