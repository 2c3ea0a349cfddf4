"""The RLlib engine of ``rcdpr-train`` (``engine: rllib``): multi-agent PPO on a Ray cluster.

The same train configs as the stable-baselines3 engine: ``ppo:`` holds the PPO settings
under their SB3 names (mapped onto RLlib's in :func:`algorithm_config`), ``algo: mappo``
gives the critic the global state, ``n_envs`` envs are split over
``rllib.num_env_runners`` Ray actors. Steps count drone steps (env steps × drones), as in
SB3's shared mode: ``total_timesteps``, ``checkpoint_every``, the update of ``n_steps ×
n_envs × drones`` and its minibatches of ``batch_size``. ``rllib.policies`` is ``shared``
(one policy for all drones) or ``per_drone``. Rewards and observations are not normalised
(``normalize_obs`` and ``normalize_reward`` must be false; the value loss is not clipped).

The run folder is an SB3 run's: ``config.yaml``, ``checkpoints/`` (RLlib's own, see
:mod:`rcdpr_agents.rllib`; ``latest.json`` written last), ``tb/`` (TensorBoard: RLlib's
metrics, every reward term's mean episode sum under ``reward_terms/`` and the count of
each termination reason under ``termination/``) and ``tb/progress.csv``. ``address``
(``rcdpr-train --address``, or ``RAY_ADDRESS``) joins a running cluster; otherwise a
local Ray instance starts and stops with the run. SIGINT and SIGTERM stop a run as they
stop the other engines' (:mod:`rcdpr_train.engines.interrupt`): after the iteration under
way, with a checkpoint (the run's policy, which ``rcdpr-eval`` loads).
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import time
from pathlib import Path
from typing import Any

import ray
import yaml
from ray.rllib.algorithms.algorithm import Algorithm
from ray.rllib.algorithms.ppo import PPOConfig
from ray.rllib.callbacks.callbacks import RLlibCallback
from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
from ray.rllib.core.rl_module.rl_module import RLModuleSpec
from torch.utils.tensorboard import SummaryWriter

import rcdpr_env
from rcdpr_agents.learned import PolicyLoadError
from rcdpr_agents.rllib import CHECKPOINT, ActorCriticModule, latest_checkpoint
from rcdpr_env.envs.rewards import TERMS, info_key
from rcdpr_env.envs.terminations import termination_reason
from rcdpr_env.integrations.rllib import register
from rcdpr_train.checkpoints import (
    KEEP_CHECKPOINTS,
    CheckpointError,
    atomic_write_text,
    check_new_run_dir,
    load_run_config,
    resume_from_checkpoint,
)
from rcdpr_train.config import TrainConfig
from rcdpr_train.engines.interrupt import is_interrupt, stop_on_signals, stop_requested
from rcdpr_train.engines.ppo import DEFAULT_PPO


class EpisodeTerms(RLlibCallback):
    """Per episode: the sum of each reward term (drone 0's info: the team reward's terms,
    or its own share with ``agent_reward: local``) and the reason it ended."""

    def on_episode_step(self, *, episode: Any, **kwargs: Any) -> None:
        info = next(iter(episode.get_infos(-1).values()), None)
        if info:
            sums = episode.custom_data.setdefault("terms", dict.fromkeys(TERMS, 0.0))
            for term in TERMS:
                sums[term] += float(info[info_key(term)])
            episode.custom_data["last_info"] = info

    def on_episode_end(self, *, episode: Any, metrics_logger: Any, **kwargs: Any) -> None:
        for term, total in episode.custom_data.get("terms", {}).items():
            metrics_logger.log_value(f"reward_terms/{term}", total, reduce="mean", window=100)
        info = episode.custom_data.get("last_info")
        reason = (termination_reason(info) if info else None) or "time_limit"
        metrics_logger.log_value(f"termination/{reason}", 1, reduce="sum")


def shared_policy(agent_id: str, episode: Any, **kwargs: Any) -> str:
    """Every drone acts with the module ``shared``."""
    return "shared"


def own_policy(agent_id: str, episode: Any, **kwargs: Any) -> str:
    """Drone ``drone_i`` acts with its own module ``drone_i``."""
    return agent_id


def _team(cfg: TrainConfig) -> tuple[int, int]:
    """``(num_drones, obs_dim)`` of the configured env."""
    env = rcdpr_env.parallel_env(cfg.task, **dict(cfg.env))
    try:
        agent = env.possible_agents[0]
        return len(env.possible_agents), int(env.observation_space(agent).shape[0])
    finally:
        env.close()


def algorithm_config(cfg: TrainConfig, num_drones: int, obs_dim: int) -> PPOConfig:
    """RLlib's PPO config for ``cfg`` and its team (see the module docstring for the
    mapping)."""
    settings = {**DEFAULT_PPO, **dict(cfg.ppo)}
    policy_kwargs = dict(settings.get("policy_kwargs") or {})
    central = cfg.algo == "mappo"
    module = RLModuleSpec(
        module_class=ActorCriticModule,
        model_config={
            "hidden": list(policy_kwargs.get("net_arch", [64, 64])),
            "log_std_init": float(policy_kwargs.get("log_std_init", 0.0)),
            "own_obs_dim": obs_dim,
            "central_critic": central,
        },
    )
    per_drone = cfg.rllib["policies"] == "per_drone"
    ids = [f"drone_{i}" for i in range(num_drones)] if per_drone else ["shared"]
    runners = cfg.rllib["num_env_runners"]
    return (
        PPOConfig()
        .environment(
            register(), env_config={"task": cfg.task, **dict(cfg.env), "with_state": central}
        )
        .framework("torch")
        .env_runners(
            num_env_runners=runners,
            num_envs_per_env_runner=cfg.n_envs // max(1, runners),
            rollout_fragment_length=int(settings["n_steps"]),
        )
        .learners(num_learners=cfg.rllib["num_learners"])
        .multi_agent(
            policies=set(ids),
            policy_mapping_fn=own_policy if per_drone else shared_policy,
            count_steps_by="agent_steps",  # batches in drone steps, as SB3's shared slots
        )
        .rl_module(rl_module_spec=MultiRLModuleSpec(rl_module_specs=dict.fromkeys(ids, module)))
        .training(
            lr=float(settings["learning_rate"]),
            gamma=float(settings["gamma"]),
            lambda_=float(settings["gae_lambda"]),
            clip_param=float(settings["clip_range"]),
            entropy_coeff=float(settings.get("ent_coef", 0.0)),
            vf_loss_coeff=float(settings.get("vf_coef", 0.5)),
            grad_clip=float(settings.get("max_grad_norm", 0.5)),
            num_epochs=int(settings["n_epochs"]),
            minibatch_size=int(settings["batch_size"]),
            train_batch_size_per_learner=int(settings["n_steps"]) * cfg.n_envs * num_drones,
            use_kl_loss=False,  # PPO-clip, as stable-baselines3
            vf_clip_param=float("inf"),
        )
        .callbacks(EpisodeTerms)
        .debugging(seed=cfg.seed)
    )


def _connect(address: str | None) -> bool:
    """Join the cluster at ``address`` (or ``RAY_ADDRESS``), else start a local Ray; True
    if this run started it (and so stops it)."""
    if ray.is_initialized():
        return False
    address = address or os.environ.get("RAY_ADDRESS")
    if address:
        ray.init(address=address, log_to_driver=False)
        return False
    ray.init(include_dashboard=False, log_to_driver=False)
    return True


# ---------------------------------------------------------------------- checkpoints
def save(run_dir: Path, algo: Algorithm, step: int, cfg: TrainConfig) -> Path:
    """``checkpoints/rllib_<step>/`` (written under a temporary name, then renamed), then
    ``latest.json`` with what the run ``cfg`` trained it with; older checkpoints beyond the
    last few are removed."""
    folder = run_dir / "checkpoints"
    folder.mkdir(parents=True, exist_ok=True)
    name = f"rllib_{step}"
    tmp, final = folder / f".{name}.tmp", folder / name
    shutil.rmtree(tmp, ignore_errors=True)
    algo.save_to_path(str(tmp.resolve()))
    shutil.rmtree(final, ignore_errors=True)
    os.replace(tmp, final)
    entry = {
        "step": step,
        "model": name,
        "vecnorm": None,
        "engine": "rllib",
        "trained_with": cfg.training_settings(),
    }
    atomic_write_text(folder / "latest.json", json.dumps(entry) + "\n")
    steps = sorted(
        (int(m.group(1)) for p in folder.iterdir() if (m := CHECKPOINT.fullmatch(p.name))),
        reverse=True,
    )
    for old in steps[KEEP_CHECKPOINTS:]:
        shutil.rmtree(folder / f"rllib_{old}", ignore_errors=True)
    return final


def latest(run_dir: Path) -> tuple[Path, int]:
    """``(checkpoint folder, step)`` of the newest complete RLlib checkpoint."""
    try:
        return latest_checkpoint(run_dir)
    except PolicyLoadError as err:
        raise CheckpointError(str(err)) from None


def _remove_stale(run_dir: Path) -> None:
    """The checkpoint folders a killed :func:`save` left under their temporary names."""
    for tmp in (run_dir / "checkpoints").glob(".rllib_*.tmp"):
        shutil.rmtree(tmp, ignore_errors=True)


# ---------------------------------------------------------------------- training
def _scalars(result: dict[str, Any], prefix: str = "") -> dict[str, float]:
    """The numeric leaves of an RLlib result, as ``a/b/c`` keys."""
    out: dict[str, float] = {}
    for key, value in result.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            if key != "config":
                out.update(_scalars(value, f"{name}/"))
        elif isinstance(value, (int, float)) and not isinstance(value, bool):
            out[name] = float(value)
        elif hasattr(value, "item") and getattr(value, "ndim", 1) == 0:
            out[name] = float(value.item())
    return out


PROGRESS_COLUMNS = (
    "time/total_timesteps",
    "time/iteration",
    "time/time_elapsed",
    "rollout/ep_rew_mean",
    "rollout/ep_len_mean",
    "time/env_steps_per_s",
)


def _append_progress(path: Path, row: dict[str, float]) -> None:
    new = not path.is_file() or path.stat().st_size == 0
    with open(path, "a", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=PROGRESS_COLUMNS)
        if new:
            writer.writeheader()
        writer.writerow(row)


def _progress_row(
    result: dict[str, Any], step: int, iteration_s: float, before_s: float
) -> dict[str, float]:
    """One ``progress.csv`` row (SB3's column names) for an iteration that took
    ``iteration_s`` after ``before_s`` seconds of the run."""
    runners = result.get("env_runners", {})
    return {
        "time/total_timesteps": step,
        "time/iteration": int(result.get("training_iteration", 0)),
        "time/time_elapsed": round(before_s + iteration_s, 3),
        "rollout/ep_rew_mean": float(runners.get("episode_return_mean", float("nan"))),
        "rollout/ep_len_mean": float(runners.get("episode_len_mean", float("nan"))),
        "time/env_steps_per_s": round(
            float(runners.get("num_env_steps_sampled", 0)) / max(iteration_s, 1e-9), 1
        ),
    }


def _train_loop(
    cfg: TrainConfig, run_dir: Path, algo: Algorithm, step: int, num_drones: int
) -> bool:
    """Iterate until ``total_timesteps`` drone steps; False if a stop was requested
    (:mod:`rcdpr_train.engines.interrupt`: the iteration under way is finished first; a
    second signal stops at once). A checkpoint is saved every ``checkpoint_every`` drone
    steps and at the end either way.

    The request is a flag read between iterations because a ``KeyboardInterrupt`` raised
    inside ``algo.train()`` can be lost in Ray's and RLlib's own handling (a CI run once
    trained on to the end after a Ctrl-C). The caller holds the signals
    (:func:`~rcdpr_train.engines.interrupt.stop_on_signals`)."""
    tb = run_dir / "tb"
    tb.mkdir(parents=True, exist_ok=True)
    writer = SummaryWriter(str(tb))
    saved, start = step, time.monotonic()
    try:
        while step < cfg.total_timesteps and not stop_requested():
            began = time.monotonic()
            result = algo.train()
            step = _env_steps(algo) * num_drones
            for key, value in _scalars(result).items():
                writer.add_scalar(key, value, step)
            row = _progress_row(result, step, time.monotonic() - began, began - start)
            _append_progress(tb / "progress.csv", row)
            print(json.dumps(row), flush=True)
            if step - saved >= cfg.checkpoint_every:
                save(run_dir, algo, step, cfg)
                saved = step
    except (KeyboardInterrupt, SystemError) as err:  # a second signal
        if not is_interrupt(err):
            raise
    finally:
        writer.close()
    # Interrupted inside an iteration, the algorithm may have sampled more than the last
    # row says: the checkpoint is labelled with its own count, which a resume checks.
    step = _env_steps(algo) * num_drones
    if step != saved or not (run_dir / "checkpoints" / "latest.json").exists():
        save(run_dir, algo, step, cfg)
    return step >= cfg.total_timesteps


def _env_steps(algo: Algorithm) -> int:
    """Env steps sampled over the algorithm's lifetime (restored with its checkpoint)."""
    value = algo.metrics.peek(("env_runners", "num_env_steps_sampled_lifetime"), default=0)
    return int(value)


def _describe_nodes(algo: Algorithm) -> list[str]:
    """The Ray node of each remote env runner (``cluster.json``: where the work ran)."""
    group = algo.env_runner_group
    if group is None or group.num_remote_env_runners() == 0:
        return []
    return list(
        group.foreach_env_runner(
            lambda runner: ray.get_runtime_context().get_node_id(), local_env_runner=False
        )
    )


def _prepare(cfg: TrainConfig) -> tuple[PPOConfig, int]:
    """The algorithm config and the team size, from one env built to read the team (bad
    settings fail here, before anything is written)."""
    num_drones, obs_dim = _team(cfg)
    return algorithm_config(cfg, num_drones, obs_dim), num_drones


def _run(
    cfg: TrainConfig,
    run_dir: Path,
    address: str | None,
    checkpoint: Path | None,
    step: int,
    prepared: tuple[PPOConfig, int] | None = None,
) -> bool:
    """Build the algorithm (restored from ``checkpoint`` at ``step``), train it, stop it.

    SIGINT and SIGTERM request a stop from once Ray is up: ``ray.init`` replaces the
    process's SIGTERM handler with one that exits at once (a driver that started a local
    Ray also takes down its nodes), so a handler set before it would lose ``kill``; Ray's
    come back before it shuts down. A request while the algorithm is built stops the run
    before its first iteration, with a checkpoint."""
    config, num_drones = prepared or _prepare(cfg)
    started = _connect(address)
    try:
        with stop_on_signals():
            algo = config.build_algo()
            try:
                if checkpoint is not None:
                    algo.restore_from_path(str(checkpoint.resolve()))
                    if _env_steps(algo) * num_drones != step:  # the checkpoint's count rules
                        raise CheckpointError(
                            f"{run_dir}: latest.json says step {step}, its checkpoint has "
                            f"{_env_steps(algo) * num_drones}; the checkpoint index is corrupt"
                        )
                nodes = _describe_nodes(algo)
                placement = {"env_runner_nodes": nodes, "nodes": len(set(nodes))}
                atomic_write_text(run_dir / "cluster.json", json.dumps(placement, indent=2) + "\n")
                return _train_loop(cfg, run_dir, algo, step, num_drones)
            finally:
                algo.stop()
    finally:
        if started:
            ray.shutdown()


def train(cfg: TrainConfig, run_dir: Path, address: str | None = None) -> bool:
    """Start a new RLlib run in ``run_dir`` (a new or empty folder)."""
    check_new_run_dir(run_dir)
    prepared = _prepare(cfg)  # bad settings fail before anything is written
    run_dir.mkdir(parents=True, exist_ok=True)
    atomic_write_text(
        run_dir / "config.yaml", yaml.safe_dump({"train": cfg.to_dict()}, sort_keys=False)
    )
    return _run(cfg, run_dir, address, None, 0, prepared)


def resume(run_dir: Path, address: str | None = None) -> bool:
    """Continue an RLlib run from its latest checkpoint up to ``total_timesteps``; a run
    that failed before its first checkpoint starts over
    (:func:`~rcdpr_train.checkpoints.resume_from_checkpoint` says which, or refuses)."""
    cfg = load_run_config(run_dir)
    _remove_stale(run_dir)
    if not resume_from_checkpoint(run_dir, cfg):
        print(json.dumps({"run_dir": str(run_dir), "status": "no checkpoint: starting over"}))
        return _run(cfg, run_dir, address, None, 0)
    checkpoint, step = latest(run_dir)
    if step >= cfg.total_timesteps:
        print(
            json.dumps(
                {"run_dir": str(run_dir), "status": "already complete", "num_timesteps": step}
            )
        )
        return True
    return _run(cfg, run_dir, address, checkpoint, step)
