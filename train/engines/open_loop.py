"""The search behind the ``open-loop`` baseline: cross-entropy method over time schedules.

A candidate is a :class:`~rcdpr_agents.open_loop.Schedule` of ``knots`` equally spaced
knot times over the episode (0 to ``MAX_EPISODE_STEPS`` env steps), per drone, in the rate
interface: ``knots * m * 2`` numbers in [−1, 1]. Each iteration draws ``population - 1``
candidates from a diagonal Gaussian (clipped to [−1, 1]) and scores them, with the mean
itself, by the mean episode reward of the task on ``seeds_per_iteration`` tuning seeds
(the same ones for every candidate of the iteration, new ones each iteration, from
:data:`SEED_BASE`: in the tuning range 10000+, away from the evaluation seeds and from
the 10000–10009 that the training configs tune on); the ``elites`` best set the next mean
and spread (with a floor, so that the search does not freeze early). The mean starts at
zero (the task's zero action: eq. (29) in the payload action frame, cables held still in
the world one), so the search starts from a baseline and keeps it among its candidates.
The result is whichever of the final mean, the iteration's mean that scored best and the
start does best on :data:`FINAL_SEEDS` further tuning seeds (its score there is kept for
the record): a search whose noisy scores walk it below its start returns the start.

Run (writes ``configs/open_loop/<task>.yaml``, the file the baseline loads)::

    python -m rcdpr_train.engines.open_loop --task balance
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rcdpr_agents.base import run_episode
from rcdpr_agents.open_loop import OpenLoop, Schedule, schedule_path
from rcdpr_env import MAX_EPISODE_STEPS
from rcdpr_env.envs.core import TransportCore
from rcdpr_env.envs.spaces import ACTION_DIM
from rcdpr_train.checkpoints import atomic_write_text

SEED_BASE = 11_000
"""First tuning seed of the search (iteration i uses the next ``seeds_per_iteration``)."""

FINAL_SEEDS = 5
"""Tuning seeds the result is scored on after the search (the ones after its last)."""


@dataclass(frozen=True)
class SearchSettings:
    """The budget of a search (defaults: about 10 minutes per task on 2 shared cores)."""

    knots: int = 6
    population: int = 12
    elites: int = 4
    iterations: int = 8
    seeds_per_iteration: int = 2
    init_std: float = 0.03
    min_std: float = 0.005
    seed: int = 0


_CORES: dict[str, TransportCore] = {}


def episode_reward(
    task: str, times: NDArray[np.float64], actions: NDArray[np.float64], seed: int
) -> float:
    """The episode reward of one schedule on one seed (in a worker: its core is kept)."""
    if task not in _CORES:
        _CORES[task] = TransportCore(task)
    stats = run_episode(_CORES[task], OpenLoop(Schedule(times, actions)), seed, MAX_EPISODE_STEPS)
    return stats.total_reward


def finalists(
    final: NDArray[np.float64], means: Sequence[NDArray[np.float64]], history: Sequence[float]
) -> dict[str, NDArray[np.float64]]:
    """What the search's result is chosen from on the final seeds, by name: the final
    mean, the iteration mean that scored best on its own seeds (the iterations' seeds
    differ, so scores are noisy) and the start ``means[0]``, each once."""
    best = int(np.argmax(history))
    named = {"final mean": final, f"mean of iteration {best}": means[best], "start": means[0]}
    chosen: dict[str, NDArray[np.float64]] = {}
    for name, candidate in named.items():
        if not any(np.array_equal(candidate, c) for c in chosen.values()):
            chosen[name] = candidate
    return chosen


def search(
    task: str, settings: SearchSettings, processes: int = 2, progress: bool = True
) -> Schedule:
    """The cross-entropy search of the module docstring; its record in ``Schedule.search``."""
    from tqdm import tqdm

    probe = TransportCore(task)
    m, step_dt = probe.num_agents, probe.step_dt
    probe.close()
    times = np.linspace(0.0, MAX_EPISODE_STEPS * step_dt, settings.knots)
    shape = (settings.knots, m, ACTION_DIM)
    rng = np.random.default_rng(settings.seed)
    mean, std = np.zeros(shape), np.full(shape, settings.init_std)
    history: list[float] = []
    means: list[NDArray[np.float64]] = []
    started = time.monotonic()
    pool = ProcessPoolExecutor(processes, mp_context=get_context("spawn"))
    try:

        def scores(
            candidates: Sequence[NDArray[np.float64]], seeds: Sequence[int]
        ) -> NDArray[np.float64]:
            jobs = [(task, times, c, s) for c in candidates for s in seeds]
            rewards = list(pool.map(episode_reward, *zip(*jobs, strict=True)))
            return np.asarray(rewards).reshape(len(candidates), len(seeds)).mean(axis=1)

        bar = tqdm(
            range(settings.iterations), desc=f"open-loop search ({task})", disable=not progress
        )
        for i in bar:
            seeds = [
                SEED_BASE + i * settings.seeds_per_iteration + j
                for j in range(settings.seeds_per_iteration)
            ]
            drawn = np.clip(
                mean + std * rng.standard_normal((settings.population - 1, *shape)), -1, 1
            )
            candidates = [mean, *drawn]
            score = scores(candidates, seeds)
            history.append(float(score[0]))
            means.append(mean)
            elite = np.array(candidates)[np.argsort(score)[::-1][: settings.elites]]
            mean = elite.mean(axis=0)
            std = np.maximum(elite.std(axis=0), settings.min_std)
            bar.set_postfix(mean_reward=f"{score[0]:.1f}", best=f"{score.max():.1f}")
        first_final = SEED_BASE + settings.iterations * settings.seeds_per_iteration
        final_seeds = list(range(first_final, first_final + FINAL_SEEDS))
        chosen_from = finalists(mean, means, history)
        final_scores = scores(list(chosen_from.values()), final_seeds)
        result = list(chosen_from)[int(np.argmax(final_scores))]
        mean, final = chosen_from[result], float(final_scores.max())
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
    record: dict[str, Any] = {
        "method": "cross-entropy method (rcdpr_train.engines.open_loop)",
        **{k: v for k, v in vars(settings).items()},
        "episodes": settings.iterations * settings.population * settings.seeds_per_iteration
        + len(chosen_from) * FINAL_SEEDS,
        "seeds": f"{SEED_BASE}-{first_final - 1} (tuning)",
        "mean_reward_per_iteration": [round(h, 2) for h in history],
        "final_seeds": f"{final_seeds[0]}-{final_seeds[-1]} (tuning)",
        "final_mean_reward": round(final, 2),
        "result": result,
        "wall_s": round(time.monotonic() - started, 1),
    }
    return Schedule(times, mean, record)


def main(argv: Sequence[str] | None = None) -> int:
    """Search a task's schedule and write it where the baseline loads it (or ``--out``)."""
    from rcdpr_env.envs.scenes import task_names

    parser = argparse.ArgumentParser(
        prog="python -m rcdpr_train.engines.open_loop",
        description="Search the open-loop baseline's schedule of a task on tuning seeds.",
    )
    parser.add_argument("--task", required=True, choices=task_names())
    parser.add_argument("--out", type=Path, default=None, help="default: the committed file")
    parser.add_argument("--processes", type=int, default=2)
    defaults = SearchSettings()
    for name, value in vars(defaults).items():
        parser.add_argument(f"--{name.replace('_', '-')}", type=type(value), default=value)
    args = parser.parse_args(argv)
    settings = SearchSettings(**{k: getattr(args, k) for k in vars(defaults)})
    schedule = search(args.task, settings, args.processes)
    out = args.out or schedule_path(args.task)
    atomic_write_text(out, schedule.to_yaml())
    print(f"{args.task}: final mean reward {schedule.search['final_mean_reward']} -> {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
