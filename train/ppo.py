"""PPO (stable-baselines3) on the transport task: one policy, or one policy shared by drones.

``train(cfg, run_dir)`` starts a run; ``resume(run_dir)`` continues one from its
latest checkpoint with the same step count, optimiser and normalisation state.
Ctrl-C (KeyboardInterrupt) saves a checkpoint before returning.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import yaml
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import CallbackList
from stable_baselines3.common.logger import configure
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from train.callbacks import EpisodeInfoLogger, PeriodicCheckpoint, PeriodicEvaluation
from train.checkpoints import (
    CheckpointError,
    atomic_write,
    atomic_write_text,
    latest_checkpoint,
    save_checkpoint,
    save_obs_norm,
)
from train.config import TrainConfig, train_config_from_dict
from train.vec import make_vec_env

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


def _with_normalisation(cfg: TrainConfig, venv: VecEnv) -> VecEnv:
    if not (cfg.normalize_obs or cfg.normalize_reward):
        return venv
    return VecNormalize(
        venv,
        norm_obs=cfg.normalize_obs,
        norm_reward=cfg.normalize_reward,
        clip_obs=10.0,
        gamma=float(cfg.ppo.get("gamma", DEFAULT_PPO["gamma"])),
    )


def _vecnorm(venv: VecEnv) -> VecNormalize | None:
    return venv if isinstance(venv, VecNormalize) else None


def _callbacks(cfg: TrainConfig, run_dir: Path, venv: VecEnv) -> CallbackList:
    from train.evaluate import evaluation_during_training

    callbacks = [
        EpisodeInfoLogger(),
        PeriodicCheckpoint(run_dir, cfg.checkpoint_every, _vecnorm(venv)),
    ]
    if cfg.eval_episodes > 0:
        callbacks.append(
            PeriodicEvaluation(cfg.eval_every, evaluation_during_training(cfg, run_dir, venv))
        )
    return CallbackList(callbacks)


def _learn(
    model: PPO, cfg: TrainConfig, run_dir: Path, venv: VecEnv, remaining: int, progress_bar: bool
) -> bool:
    """Train for ``remaining`` steps; False if interrupted (a checkpoint is saved either way)."""
    model.set_logger(configure(str(run_dir / "tb"), ["stdout", "csv", "tensorboard"]))
    completed = True
    try:
        model.learn(
            total_timesteps=remaining,
            callback=_callbacks(cfg, run_dir, venv),
            reset_num_timesteps=False,
            progress_bar=progress_bar,
            tb_log_name="ppo",
        )
    except KeyboardInterrupt:
        completed = False
    # The deployable policy is refreshed on interruption too, so an interrupted run
    # can be evaluated; resuming continues from the checkpoint.
    save_checkpoint(run_dir, model, _vecnorm(venv))
    atomic_write(run_dir / "model.zip", lambda p: model.save(p))
    save_obs_norm(run_dir / "obs_norm.npz", _vecnorm(venv))
    return completed


def train(cfg: TrainConfig, run_dir: Path, progress_bar: bool = True) -> bool:
    """Start a new run in ``run_dir`` (which must not hold one already)."""
    if (run_dir / "config.yaml").exists():
        raise CheckpointError(
            f"{run_dir} already holds a run; use --resume {run_dir} or choose another --run-dir"
        )
    run_dir.mkdir(parents=True, exist_ok=True)
    atomic_write_text(
        run_dir / "config.yaml", yaml.safe_dump({"train": cfg.to_dict()}, sort_keys=False)
    )
    venv = _with_normalisation(cfg, make_vec_env(cfg))
    try:
        params = {**DEFAULT_PPO, **dict(cfg.ppo)}
        model = PPO("MlpPolicy", venv, seed=cfg.seed, device=cfg.device, verbose=0, **params)
        return _learn(model, cfg, run_dir, venv, cfg.total_timesteps, progress_bar)
    finally:
        venv.close()


def load_run_config(run_dir: Path) -> TrainConfig:
    """The resolved config saved in a run folder."""
    path = run_dir / "config.yaml"
    if not path.is_file():
        raise CheckpointError(f"{run_dir} is not a run folder (no config.yaml)")
    try:
        return train_config_from_dict(yaml.safe_load(path.read_text()))
    except yaml.YAMLError as err:
        raise CheckpointError(f"{path}: unreadable ({err})") from None


def resume(run_dir: Path, progress_bar: bool = True) -> bool:
    """Continue a run from its latest checkpoint up to its ``total_timesteps``."""
    cfg = load_run_config(run_dir)
    model_path, norm_path, step = latest_checkpoint(run_dir)
    venv: VecEnv = make_vec_env(cfg)
    try:
        if norm_path is not None:
            venv = VecNormalize.load(str(norm_path), venv)
        try:
            model = PPO.load(model_path, env=venv, device=cfg.device)
        except Exception as err:
            raise CheckpointError(f"{model_path}: cannot load checkpoint ({err})") from None
        remaining = cfg.total_timesteps - step
        if remaining <= 0:
            print(
                json.dumps(
                    {"run_dir": str(run_dir), "status": "already complete", "num_timesteps": step}
                )
            )
            return True
        return _learn(model, cfg, run_dir, venv, remaining, progress_bar)
    finally:
        venv.close()
