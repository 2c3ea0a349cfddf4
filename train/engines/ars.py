"""Augmented random search (ARS) of a linear policy shared by the drones (``algo: ars``).

Mania, Guy and Recht (2018), *Simple random search of static linear policies is
competitive for reinforcement learning*, version V1-t: each iteration perturbs the weights
``W`` of the policy ``a_i = clip(W φ(o_i), -1, 1)`` (:mod:`rcdpr_agents.linear`: ``φ`` is
the observation, with ``ars.harmonics`` drone-identity features after it; with
``train.residual`` added to a feedback law) along ``directions`` Gaussian directions
``δ_k``, both ways (``W ± noise δ_k``), scores each perturbed policy by its mean return over
``seeds_per_direction`` whole deterministic episodes (the same seeds for every
perturbation of an iteration), keeps the ``top_directions`` directions with the best
``max(r+, r-)`` and steps

    W += step_size / (top_directions σ_R) Σ_k (r+_k − r-_k) δ_k,

σ_R the standard deviation of the kept returns. ``ars.reward_weights`` (term -> weight,
on top of the task's) changes the return the directions are scored by, and only that:
the policy's env, its evaluations and ``eval/`` curves keep the task's reward, while
``rollout/`` and ``reward_terms/`` log the search's. No observation normalisation (the
observations are O(1) by design, docs/learning.md); the step's scaling by σ_R takes the
place of reward normalisation.

Why it is here: the return of a whole deterministic episode is what the task asks for,
and on ``formation`` PPO's noisy per-step updates walk away from a good feedback law,
while random search on that return improves it (docs/learning.md).

Each iteration's directions and episode seeds come from ``(seed, iteration)`` alone, so a
run is the same bit for bit however many processes step it and whether or not it was
interrupted and resumed. Training episodes use seeds at or above
:data:`TRAINING_SEED_BASE`, away from the tuning (``eval_seed``, 10000 by default) and
report (1000-1004) seeds. With ``vec_env: subproc`` the episodes run in ``n_envs``
processes; otherwise in this one. ``total_timesteps``, ``checkpoint_every`` and
``eval_every`` count drone steps (m per env step), as in shared PPO.
"""

from __future__ import annotations

import json
import time
from collections import Counter, defaultdict
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass, field
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray

from rcdpr_agents.base import run_episode
from rcdpr_agents.learned import LearnedPolicy
from rcdpr_agents.linear import ACTION_DIM, LinearModel, feature_count
from rcdpr_agents.residual import is_trained_base
from rcdpr_env import MAX_EPISODE_STEPS
from rcdpr_env.envs.core import TransportCore
from rcdpr_env.envs.rewards import TERMS as REWARD_TERMS
from rcdpr_env.envs.rewards import info_key
from rcdpr_env.validation import ConfigError
from rcdpr_train.config import TRAINING_SEED_BASE, TrainConfig
from rcdpr_train.engines.interrupt import ignore_signals, is_interrupt, stop_requested

DEFAULT_ARS: dict[str, Any] = {
    "directions": 8,
    "top_directions": 4,
    "noise": 0.003,
    "step_size": 0.001,
    "seeds_per_direction": 4,
    "harmonics": 0,
    "reward_weights": None,
}
"""Settings of ``ars:`` when unset (those of the formation search in docs/learning.md)."""

_SEED_HIGH = 2**31
"""Training episodes draw their seeds from ``[TRAINING_SEED_BASE, _SEED_HIGH)``."""


@dataclass(frozen=True)
class EpisodeResult:
    """What an iteration needs of one training episode."""

    total_reward: float
    steps: int
    termination: str  # "time_limit" when it ran whole
    term_sums: Mapping[str, float] = field(default_factory=dict)  # weighted reward terms


@dataclass(frozen=True)
class RolloutJob:
    """Episodes of one linear policy on given seeds (what a worker process runs)."""

    task: str
    env: Mapping[str, Any]
    residual: str | None
    weights: NDArray[np.float64]
    harmonics: int
    seeds: tuple[int, ...]


def ars_update(
    weights: NDArray[np.float64],
    deltas: NDArray[np.float64],
    returns_plus: NDArray[np.float64],
    returns_minus: NDArray[np.float64],
    top_directions: int,
    step_size: float,
) -> tuple[NDArray[np.float64], float]:
    """One ARS V1-t step (module docstring): the new weights and σ_R. ``deltas`` are
    ``(directions, *weights.shape)``; returns ``(directions,)``. Equal kept returns
    (σ_R = 0) carry no direction: the weights stay."""
    scores = np.maximum(returns_plus, returns_minus)
    kept = np.argsort(-scores, kind="stable")[:top_directions]
    sigma = float(np.std(np.concatenate([returns_plus[kept], returns_minus[kept]])))
    if sigma == 0.0:
        return weights.copy(), sigma
    differences = returns_plus[kept] - returns_minus[kept]
    step = np.tensordot(differences, deltas[kept], axes=1)
    return weights + step_size / (top_directions * sigma) * step, sigma


def iteration_draws(
    seed: int, iteration: int, directions: int, shape: tuple[int, ...], episodes: int
) -> tuple[NDArray[np.float64], tuple[int, ...]]:
    """An iteration's Gaussian directions and its training episodes' seeds, from
    ``(seed, iteration)`` alone (so resuming repeats them exactly)."""
    rng = np.random.default_rng([seed, iteration])
    deltas = rng.standard_normal((directions, *shape))
    seeds = rng.integers(TRAINING_SEED_BASE, _SEED_HIGH, size=episodes)
    return deltas, tuple(int(s) for s in seeds)


_CORES: dict[str, TransportCore] = {}
"""Each process's cores, by task and overrides (built once, reset per episode)."""


def _core(task: str, env: Mapping[str, Any]) -> TransportCore:
    key = json.dumps([task, env], sort_keys=True, default=str)
    if key not in _CORES:
        _CORES[key] = TransportCore(task, **env)
    return _CORES[key]


def _term_adder(sums: defaultdict[str, float]) -> Callable[..., None]:
    """An ``on_step`` that adds each step's weighted reward terms to ``sums``."""

    def add(_core: TransportCore, _actions: Any, outcome: Any) -> None:
        for name in REWARD_TERMS:
            key = info_key(name)
            if key in outcome.info:
                sums[name] += float(outcome.info[key])

    return add


def run_rollout(job: RolloutJob) -> list[EpisodeResult]:
    """The job's episodes, whole and deterministic, with their weighted reward terms."""
    core = _core(job.task, job.env)
    if job.residual is not None and is_trained_base(job.residual):
        import torch

        torch.set_num_threads(1)  # one process per core steps the episodes
    model = LinearModel(job.weights, harmonics=job.harmonics)
    policy = LearnedPolicy(model, None, "ars", job.task, residual=job.residual)
    results = []
    for seed in job.seeds:
        sums: defaultdict[str, float] = defaultdict(float)
        stats = run_episode(core, policy, seed, MAX_EPISODE_STEPS, on_step=_term_adder(sums))
        reason = stats.termination_reason or "time_limit"
        results.append(EpisodeResult(stats.total_reward, stats.steps, reason, dict(sums)))
    return results


Runner = Callable[[Sequence[RolloutJob]], list[list[EpisodeResult]]]
"""Runs rollout jobs and returns their results in order."""


@contextmanager
def rollout_runner(processes: int) -> Iterator[Runner]:
    """``run(jobs)``: the jobs' results in order, in ``processes`` worker processes (spawned:
    nothing of this process's state is forked) or, for 1, in this process."""
    if processes <= 1:
        yield lambda jobs: _until_stopped(map(run_rollout, jobs), len(jobs))
        return
    pool = ProcessPoolExecutor(
        max_workers=processes, mp_context=get_context("spawn"), initializer=ignore_signals
    )
    try:
        yield lambda jobs: _until_stopped(pool.map(run_rollout, jobs), len(jobs))
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


class StopRequestError(Exception):
    """A signal asked for a stop during an iteration's rollouts: the iteration is dropped
    (the search state stays at the last whole one) and the run saves its checkpoint."""


def _until_stopped(results: Iterator[list[EpisodeResult]], jobs: int) -> list[list[EpisodeResult]]:
    """The ``jobs`` results in order, checking for a stop request after each job but the
    last (a whole iteration is kept)."""
    out = []
    for result in results:
        out.append(result)
        if len(out) < jobs and stop_requested():
            raise StopRequestError
    return out


@dataclass
class SearchState:
    """Where a search stands: its weights (over ``harmonics``' features), drone steps and
    iterations so far."""

    weights: NDArray[np.float64]
    num_timesteps: int = 0
    iteration: int = 0
    harmonics: int = 0

    def model(self) -> LinearModel:
        """The policy at this point."""
        return LinearModel(self.weights, self.num_timesteps, self.harmonics)

    def save(self, path: str | Path) -> None:
        """A checkpoint: the keys of ``model.npz`` and ``iteration``."""
        self.model().save(path, iteration=self.iteration)

    @classmethod
    def load(cls, path: Path) -> SearchState:
        """From :meth:`save`'s file; ``ValueError`` when it is not one."""
        model = LinearModel.load(path)
        try:
            with open(path, "rb") as fh, np.load(fh, allow_pickle=False) as data:
                iteration = int(data["iteration"])
        except (OSError, KeyError, ValueError) as err:
            raise ValueError(f"{path}: not an ARS checkpoint ({err})") from None
        return cls(model.weights, model.num_timesteps, iteration, model.harmonics)


class Search:
    """An ARS run in a run folder: iterations, logging, checkpoints, evaluations."""

    def __init__(self, cfg: TrainConfig, run_dir: Path, state: SearchState) -> None:
        self.cfg, self.run_dir, self.state = cfg, run_dir, state
        self.settings = {**DEFAULT_ARS, **dict(cfg.ars)}
        self.num_drones = _core(cfg.task, dict(cfg.env)).num_agents

    def iterate(self, run: Runner) -> dict[str, float]:
        """One iteration: perturbed episodes, the update, the counts; its log record."""
        s, state, cfg = self.settings, self.state, self.cfg
        deltas, seeds = iteration_draws(
            cfg.seed,
            state.iteration,
            s["directions"],
            state.weights.shape,
            s["seeds_per_direction"],
        )
        env = search_env(cfg)
        jobs = [
            RolloutJob(
                cfg.task,
                env,
                cfg.residual,
                state.weights + sign * s["noise"] * d,
                state.harmonics,
                seeds,
            )
            for d in deltas
            for sign in (1.0, -1.0)
        ]
        results = run(jobs)
        means = np.array([np.mean([e.total_reward for e in r]) for r in results]).reshape(-1, 2)
        weights, sigma = ars_update(
            state.weights, deltas, means[:, 0], means[:, 1], s["top_directions"], s["step_size"]
        )
        episodes = [e for r in results for e in r]
        steps = sum(e.steps for e in episodes)
        record = _episode_record(episodes)
        record.update(
            {
                "ars/return_std": sigma,
                "ars/update_norm": float(np.linalg.norm(weights - state.weights)),
                "ars/weights_norm": float(np.linalg.norm(weights)),
            }
        )
        drone_steps = state.num_timesteps + steps * self.num_drones
        self.state = SearchState(weights, drone_steps, state.iteration + 1, state.harmonics)
        return record


def search_env(cfg: TrainConfig) -> dict[str, Any]:
    """The env the search scores directions in: ``train.env`` with ``ars.reward_weights``
    over its reward weights (a training objective, e.g. a price on disturbing the payload,
    that the task's reward, and so every evaluation, leaves out)."""
    env = dict(cfg.env)
    extra = cfg.ars.get("reward_weights")
    if extra:
        env["reward_weights"] = {**dict(env.get("reward_weights", {})), **dict(extra)}
    return env


def _episode_record(episodes: Sequence[EpisodeResult]) -> dict[str, float]:
    """SB3-style rollout keys over an iteration's episodes: mean return and length, each
    reward term's mean per env step, the count of each way they ended."""
    steps = sum(e.steps for e in episodes)
    record: dict[str, float] = {
        "rollout/ep_rew_mean": float(np.mean([e.total_reward for e in episodes])),
        "rollout/ep_len_mean": float(np.mean([e.steps for e in episodes])),
    }
    for name in REWARD_TERMS:
        if any(name in e.term_sums for e in episodes):
            record[f"reward_terms/{name}"] = (
                sum(e.term_sums.get(name, 0.0) for e in episodes) / steps
            )
    for reason, count in Counter(e.termination for e in episodes).items():
        record[f"termination/{reason}"] = count
    return record


def _processes(cfg: TrainConfig) -> int:
    return int(cfg.n_envs) if cfg.vec_env == "subproc" else 1


def _next_multiple(step: int, every: int) -> int:
    return (step // every + 1) * every


def _loop(search: Search) -> bool:
    """Iterate to ``total_timesteps``; False if interrupted. Checkpoints and evaluations
    when their counts are crossed, the final policy (``model.npz``) either way."""
    from rcdpr_train.checkpoints import atomic_write, save_checkpoint
    from rcdpr_train.engines.ppo import training_logger
    from rcdpr_train.report.evaluate import evaluation_during_training

    cfg, run_dir = search.cfg, search.run_dir
    evaluate = evaluation_during_training(cfg, run_dir, None) if cfg.eval_episodes > 0 else None
    next_checkpoint = _next_multiple(search.state.num_timesteps, cfg.checkpoint_every)
    next_eval = _next_multiple(search.state.num_timesteps, cfg.eval_every)
    logger = training_logger(run_dir)
    start = time.perf_counter()
    try:
        with rollout_runner(_processes(cfg)) as run:
            while search.state.num_timesteps < cfg.total_timesteps and not stop_requested():
                record = search.iterate(run)
                step = search.state.num_timesteps
                for key, value in record.items():
                    logger.record(key, value)
                if evaluate is not None and step >= next_eval:
                    for policy, summary in evaluate(search.state.model()).items():
                        for key, value in summary.items():
                            if isinstance(value, (int, float)):
                                logger.record(f"eval/{policy}/{key}", value)
                    next_eval = _next_multiple(step, cfg.eval_every)
                elapsed = time.perf_counter() - start
                logger.record("time/iterations", search.state.iteration)
                logger.record("time/total_timesteps", step)
                logger.record("time/time_elapsed", int(elapsed))
                logger.dump(step=step)
                if step >= next_checkpoint:
                    save_checkpoint(run_dir, search.state, None, cfg, ".npz")
                    next_checkpoint = _next_multiple(step, cfg.checkpoint_every)
    except (StopRequestError, KeyboardInterrupt, SystemError) as err:
        # a stop request, or a second signal: the state is the last whole iteration's
        if not (isinstance(err, StopRequestError) or is_interrupt(err)):
            raise
    finally:
        logger.close()
    completed = search.state.num_timesteps >= cfg.total_timesteps
    save_checkpoint(run_dir, search.state, None, cfg, ".npz")
    atomic_write(run_dir / "model.npz", search.state.model().save)
    return completed


def initial_weights(cfg: TrainConfig, obs_dim: int, harmonics: int) -> NDArray[np.float64]:
    """``init_from``'s weights (a run folder's ``model.npz`` or an ``.npz``) as a start for
    ``cfg``: the same observation, residual law and env settings, at most ``harmonics``
    harmonics (the features it lacks start at weight 0, so the first policy acts as it)."""
    from rcdpr_agents.learned import resolve_run_path

    path = resolve_run_path(str(cfg.init_from))
    model_path = path / "model.npz" if path.is_dir() else path
    try:
        source = LinearModel.load(model_path)
    except ValueError as err:
        raise ConfigError("train.init_from", f"{cfg.init_from}: {err}") from None
    config = path / "config.yaml"
    if path.is_dir() and config.is_file():
        trained = (yaml.safe_load(config.read_text()) or {}).get("train", {})
        for key, wanted in (("task", cfg.task), ("residual", cfg.residual), ("env", dict(cfg.env))):
            if trained.get(key, {} if key == "env" else None) != wanted:
                raise ConfigError(
                    "train.init_from",
                    f"{cfg.init_from} was trained with {key} {trained.get(key)!r}, "
                    f"this run has {wanted!r}",
                )
    if source.observation_space.shape != (obs_dim,) or source.harmonics > harmonics:
        raise ConfigError(
            "train.init_from",
            f"{cfg.init_from}: weights {source.weights.shape} with {source.harmonics} "
            f"harmonics do not fit observations of {obs_dim} with {harmonics} harmonics",
        )
    return source.widened(harmonics).weights


def start(cfg: TrainConfig, run_dir: Path) -> bool:
    """Train ``cfg`` from ``W = 0`` (the residual law's actions, or eq. (29)'s without one)
    or from ``init_from``'s weights in ``run_dir``, writing or rewriting its config;
    :func:`rcdpr_train.engines.ppo.train` and ``resume`` (of a run with no checkpoint yet)
    call it."""
    from rcdpr_train.checkpoints import atomic_write_text

    obs_dim = _core(cfg.task, dict(cfg.env)).obs_dim
    harmonics = int({**DEFAULT_ARS, **dict(cfg.ars)}["harmonics"])
    weights = np.zeros((ACTION_DIM, feature_count(obs_dim, harmonics)))
    if cfg.init_from is not None:
        weights = initial_weights(cfg, obs_dim, harmonics)
    search = Search(cfg, run_dir, SearchState(weights, harmonics=harmonics))
    run_dir.mkdir(parents=True, exist_ok=True)
    config = yaml.safe_dump({"train": cfg.to_dict()}, sort_keys=False)
    atomic_write_text(run_dir / "config.yaml", config)
    return _loop(search)


def resume(cfg: TrainConfig, run_dir: Path) -> bool:
    """Continue the ARS run ``cfg`` in ``run_dir`` from its latest checkpoint up to its
    ``total_timesteps`` (:func:`rcdpr_train.engines.ppo.resume` calls it once there is one)."""
    from rcdpr_train.checkpoints import CheckpointError, latest_checkpoint

    path, _, step = latest_checkpoint(run_dir, ".npz")
    try:
        state = SearchState.load(path)
    except ValueError as err:
        raise CheckpointError(f"{path}: cannot load checkpoint ({err})") from None
    if state.num_timesteps != step:
        raise CheckpointError(
            f"{run_dir}: latest.json says step {step}, its checkpoint has "
            f"{state.num_timesteps}; the checkpoint index is corrupt"
        )
    return _loop(Search(cfg, run_dir, state))
