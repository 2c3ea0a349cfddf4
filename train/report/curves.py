"""Learning curves from ``rcdpr-train`` run folders: figures per task and a table of finals.

Usage::

    .venv/bin/rcdpr-curves runs/curves --out docs/figures [--label-from config_name]

Every argument is a run folder (``config.yaml`` + ``tb/progress.csv``) or a folder searched
recursively for them. Runs are grouped by a label and told apart by their ``train.seed``:

* ``--label-from task`` (default): ``<task>-<algo>-<mode>`` from ``config.yaml``
  (``algo`` is ``ppo`` when absent);
* ``--label-from config_name``: the run folder's name without a trailing timestamp
  (``-YYYYmmdd-HHMMSS``, as ``rcdpr-train`` names runs) and seed (``-seedN``, ``_seedN``,
  ``-sN``, ``_sN``), e.g. ``balance_shared-seed1`` -> ``balance_shared``.

Two runs of a group with the same seed are both kept (a warning says so).

Curves (from ``tb/progress.csv``, one row per rollout):

* task cost, unweighted from the logged weighted reward term: ``balance`` and ``gap``:
  tension-balance cost = −``reward_terms/tension_balance`` / w; ``formation``: formation
  error [m] = −``reward_terms/formation`` / w × 0.1 (the term is −error / 0.1 m, see
  ``rcdpr_env/envs/rewards.py``); w is the weight the log was written with (the run's
  ``train.env`` overrides on the task defaults, :func:`rcdpr_env.envs.tasks.make_task_config`,
  and an ARS run's ``ars.reward_weights`` on top: its search scores with those).
  ``config.yaml`` records the overrides only, so a default weight changed in
  ``configs/tasks/`` after training rescales a run's logged cost: a warning names runs
  whose logged cost and evaluated cost differ by more than 2× at the same steps;
* episode length ``rollout/ep_len_mean`` (SB3's mean over the last 100 episodes);

against env steps (``time/total_timesteps``, divided by the number of drones in ``shared``
mode, where it counts drone steps) and wall time (``time/time_elapsed`` in minutes, summed
over resumes). Each run is interpolated linearly onto a common grid spanning the range that
all seeds of the group cover; the line is the mean across seeds, the band the min–max
across seeds. Points of ``eval.json`` (deterministic evaluation during training) are drawn
as markers (mean across seeds, min–max error bars; wall time read off the run's log), its
baselines as dashed lines.

``--metric reward`` draws the episode reward instead of the task cost: the log's
``rollout/ep_rew_mean`` and the evaluations' ``episode_reward_mean``, written as
``learning_<task>_reward.png`` and ``learning_curves_reward.md``. An ARS run with
``ars.reward_weights`` logs the search's objective there, not the task's reward (its
evaluations are the task's).

Outputs in ``--out``: ``learning_<task>.png`` (2×2: cost and episode length against env
steps and wall minutes) and ``learning_curves.md``, one row per group: seeds, env steps and
wall minutes (means), final cost and episode length as mean ± std across seeds (population
std, as ``rcdpr-eval``), both from the last 10 % of the log rows and from the last
evaluation; the baselines' last evaluation is listed under each task's table.
Bad input (no run folder found, unreadable config) ends with a one-line message on stderr
and exit status 2, as for the other console scripts.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import re
import sys
import warnings
from collections import defaultdict
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
import yaml

matplotlib.use("Agg")

import matplotlib.pyplot as plt

from rcdpr_env.envs.scenes import DEFAULT_TASK, task_names, task_spec
from rcdpr_env.envs.tasks import make_task_config, task_system
from rcdpr_env.validation import ConfigError
from rcdpr_train.errors import fail
from rcdpr_train.report.plots import DPI, _colors

__all__ = [
    "COSTS",
    "EPISODE_REWARD",
    "METRICS",
    "Curve",
    "GroupResult",
    "Run",
    "aggregate",
    "final_results",
    "find_runs",
    "group_runs",
    "load_run",
    "main",
    "make_curves",
    "markdown_table",
    "metric_spec",
    "run_label",
    "unique_baselines",
]

LABEL_FROM = ("task", "config_name")
GRID_POINTS = 200
FINAL_FRACTION = 0.1


@dataclass(frozen=True)
class TaskCost:
    """How a curve's quantity is read: reward term, scale, eval.json key, axis label; a
    ``log_key`` is a ``progress.csv`` column read as it is (no term, no weight)."""

    term: str
    scale: float  # cost = -term / weight * scale
    eval_key: str
    label: str
    log_key: str | None = None


COSTS: dict[str, TaskCost] = {
    "tension_balance": TaskCost(
        "tension_balance", 1.0, "tension_balance_cost_mean", "tension-balance cost"
    ),
    "formation": TaskCost("formation", 0.1, "formation_err_mean", "formation error [m]"),
}
"""How a task cost is read, by the reward term it is (a task's scene names its term:
:attr:`rcdpr_env.envs.scenes.Scene.cost_term`)."""

EPISODE_REWARD = TaskCost("", 1.0, "episode_reward_mean", "episode reward", "rollout/ep_rew_mean")
"""``--metric reward``: the episode reward (the training log's, as stable-baselines3's
Monitor and the ARS trainer record it, and the deterministic evaluation's)."""

METRICS = ("cost", "reward")


def metric_spec(task: str, metric: str) -> TaskCost:
    """What ``metric`` (one of :data:`METRICS`) reads for ``task``."""
    if metric not in METRICS:
        raise ValueError(f"metric must be one of {METRICS}, got {metric!r}")
    return COSTS[task_spec(task).scene.cost_term] if metric == "cost" else EPISODE_REWARD


@dataclass
class EvalPoint:
    """One deterministic evaluation of the learned policy during training."""

    num_timesteps: int  # as logged (drone steps in shared mode)
    env_steps: float
    wall_min: float
    cost: float
    steps: float


@dataclass
class Run:
    """One run folder, read and converted: arrays per log row, evaluations, baselines."""

    path: Path
    label: str
    seed: int
    task: str
    mode: str
    algo: str
    num_drones: int
    weight: float
    spec: TaskCost  # the quantity in ``cost`` and the evaluations' ``cost``
    env_steps: np.ndarray
    wall_min: np.ndarray
    cost: np.ndarray
    ep_len: np.ndarray
    evals: list[EvalPoint] = field(default_factory=list)
    baselines: dict[str, tuple[float, float]] = field(default_factory=dict)  # (cost, steps)


@dataclass(frozen=True)
class Curve:
    """A group's curve on a common grid: mean, min and max across seeds."""

    x: np.ndarray
    mean: np.ndarray
    lo: np.ndarray
    hi: np.ndarray


# ----------------------------------------------------------------------------- reading


def _is_run(path: Path) -> bool:
    return (path / "config.yaml").is_file() and (path / "tb" / "progress.csv").is_file()


def find_runs(paths: Iterable[str | Path]) -> list[Path]:
    """Run folders among ``paths`` and below them, sorted; ValueError when there is none."""
    found: set[Path] = set()
    for raw in paths:
        path = Path(raw)
        if not path.exists():
            raise ValueError(f"{path} does not exist")
        if _is_run(path):
            found.add(path)
            continue
        below = {c.parent for c in path.rglob("config.yaml") if _is_run(c.parent)}
        if not below:
            raise ValueError(f"no run folders (config.yaml and tb/progress.csv) in or below {path}")
        found |= below
    if not found:
        raise ValueError("no run folders given")
    return sorted(found)


_STAMP = re.compile(r"-\d{8}-\d{6}$")
_SEED = re.compile(r"[-_](?:seed|s)\d+$")


def run_label(path: Path, train: Mapping[str, Any], label_from: str) -> str:
    """A run's group label (see the module docstring)."""
    if label_from == "task":
        parts = (
            train.get("task", DEFAULT_TASK),
            train.get("algo", "ppo"),
            train.get("mode", "single"),
        )
        return "-".join(str(p) for p in parts)
    if label_from == "config_name":
        name = path.resolve().name
        while True:
            stripped = _SEED.sub("", _STAMP.sub("", name))
            if stripped == name or not stripped:
                return name
            name = stripped
    raise ValueError(f"label_from must be one of {LABEL_FROM}, got {label_from!r}")


def _read_csv(path: Path) -> dict[str, np.ndarray]:
    """Columns of an SB3 ``progress.csv`` as float arrays (empty cells: NaN)."""
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))

    def number(text: str | None) -> float:
        try:
            return float(text) if text not in (None, "") else math.nan
        except ValueError:
            return math.nan

    keys = {k for row in rows for k in row if k is not None}
    return {k: np.array([number(row.get(k)) for row in rows], dtype=float) for k in keys}


def _resume_clean(steps: np.ndarray, elapsed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rows to keep and cumulative wall seconds, for a log continued after resumes.

    ``time_elapsed`` restarts at each resume: wall time adds the segments. A resume from a
    checkpoint before the last logged step repeats steps: the earlier rows of those steps
    are dropped (their time still counts, it was spent).
    """
    wall = elapsed.copy()
    offset = 0.0
    for i in range(1, len(elapsed)):
        if elapsed[i] < elapsed[i - 1]:
            offset += elapsed[i - 1]
        wall[i] = elapsed[i] + offset
    keep = np.ones(len(steps), dtype=bool)
    later = math.inf
    for i in range(len(steps) - 1, -1, -1):
        if not steps[i] < later:
            keep[i] = False
        else:
            later = steps[i]
    return keep, wall


def _weight(task: str, env: Mapping[str, Any], term: str) -> float:
    """The run's weight of reward term ``term``: its env overrides on the task defaults."""
    try:
        return make_task_config(task, env).weight(term)
    except ConfigError:
        given = (env.get("reward_weights") or {}).get(term)
        return float(given) if given is not None else make_task_config(task).weight(term)


def _logged_env(train: Mapping[str, Any], env: Mapping[str, Any]) -> dict[str, Any]:
    """``env`` with the reward weights the run's log was written with: an ARS search's
    ``ars.reward_weights`` over its own (:func:`rcdpr_train.engines.ars.search_env`)."""
    search = (train.get("ars") or {}).get("reward_weights") if train.get("algo") == "ars" else None
    if not search:
        return dict(env)
    return {**env, "reward_weights": {**dict(env.get("reward_weights") or {}), **dict(search)}}


def _num_drones(task: str, env: Mapping[str, Any]) -> int:
    """The team size of a run's env (its system's, where the env does not set one)."""
    return task_system(make_task_config(task, env)).num_drones


def _learned_key(policies: Mapping[str, Any], algo: str) -> str | None:
    """The learned policy's name in eval.json (``ppo``, whatever the algorithm)."""
    for key in ("ppo", algo):
        if key in policies:
            return key
    return None


def load_run(path: str | Path, label_from: str = "task", metric: str = "cost") -> Run:
    """Read a run folder and convert its log to env steps, wall minutes and task cost
    (``metric="reward"``: the episode reward)."""
    path = Path(path)
    raw = yaml.safe_load((path / "config.yaml").read_text()) or {}
    train = raw.get("train", raw)
    if not isinstance(train, Mapping):
        raise ValueError(f"{path / 'config.yaml'}: no train: mapping")
    task = str(train.get("task", DEFAULT_TASK))
    if task not in task_names():
        raise ValueError(f"{path}: unknown task {task!r} (tasks: {task_names()})")
    if task_spec(task).scene.cost_term not in COSTS:
        term = task_spec(task).scene.cost_term
        raise ValueError(f"{path}: task {task!r}'s cost term {term!r} has no reading ({COSTS})")
    mode = str(train.get("mode", "single"))
    algo = str(train.get("algo", "ppo"))
    env = dict(train.get("env") or {})
    spec = metric_spec(task, metric)
    weight = _weight(task, _logged_env(train, env), spec.term) if spec.log_key is None else 1.0
    n_drones = _num_drones(task, env)
    per_step = n_drones if mode == "shared" else 1

    log = _read_csv(path / "tb" / "progress.csv")
    for key in ("time/total_timesteps", "time/time_elapsed"):
        if key not in log:
            raise ValueError(f"{path / 'tb' / 'progress.csv'} has no column {key}")
    keep, wall_s = _resume_clean(log["time/total_timesteps"], log["time/time_elapsed"])
    n = len(keep)
    missing = np.full(n, math.nan)
    if spec.log_key is not None:
        cost = log.get(spec.log_key, missing)
    elif weight == 0.0:
        warnings.warn(f"{path}: {spec.term} has weight 0, no task cost", stacklevel=2)
        cost = missing
    else:
        cost = -log.get(f"reward_terms/{spec.term}", missing) / weight * spec.scale
    env_steps = log["time/total_timesteps"] / per_step
    wall_min = wall_s / 60.0
    run = Run(
        path=path,
        label=run_label(path, train, label_from),
        seed=int(train.get("seed", 0)),
        task=task,
        mode=mode,
        algo=algo,
        num_drones=n_drones,
        weight=weight,
        spec=spec,
        env_steps=env_steps[keep],
        wall_min=wall_min[keep],
        cost=cost[keep],
        ep_len=log.get("rollout/ep_len_mean", np.full(n, math.nan))[keep],
    )
    _read_evals(run, path / "eval.json", spec, per_step)
    if spec.log_key is None:
        _check_scale(run, spec)
    return run


SCALE_WARNING = 2.0
"""Warn when logged and evaluated costs differ by more than this factor (median)."""


def _check_scale(run: Run, spec: TaskCost) -> None:
    """Warn when the logged cost and the evaluated one disagree by more than a factor
    :data:`SCALE_WARNING`: ``config.yaml`` records the env overrides, not the task's
    defaults, so a reward weight changed in ``configs/tasks/`` since the run was trained
    rescales its logged cost (the evaluation's is unweighted)."""
    x, y = _series(run.env_steps, run.cost)
    if x.size < 2:
        return
    ratios = [
        float(np.interp(e.env_steps, x, y)) / e.cost
        for e in run.evals
        if x[0] <= e.env_steps <= x[-1] and math.isfinite(e.cost) and e.cost > 0.0
    ]
    if not ratios:
        return
    ratio = float(np.median(ratios))
    if not 1.0 / SCALE_WARNING <= ratio <= SCALE_WARNING:
        warnings.warn(
            f"{run.path}: the logged {spec.label} is {ratio:.2g}x the evaluated one at the "
            f"same steps; was the run trained with a {spec.term} weight other than "
            f"{run.weight:g} (its env overrides on the current task defaults)?",
            stacklevel=3,
        )


def _read_evals(run: Run, path: Path, spec: TaskCost, per_step: int) -> None:
    """Fill ``run.evals`` and ``run.baselines`` (last evaluation) from ``eval.json``."""
    if not path.is_file():
        return
    history = json.loads(path.read_text() or "[]")
    for entry in history:
        policies = entry.get("policies", {})
        learned = _learned_key(policies, run.algo)
        num = int(entry["num_timesteps"])
        env_steps = num / per_step
        if learned is not None:
            s = policies[learned]
            run.evals.append(
                EvalPoint(
                    num_timesteps=num,
                    env_steps=env_steps,
                    wall_min=float(np.interp(env_steps, run.env_steps, run.wall_min))
                    if run.env_steps.size
                    else math.nan,
                    cost=float(s.get(spec.eval_key, math.nan)),
                    steps=float(s.get("steps_mean", math.nan)),
                )
            )
        for name, s in policies.items():
            if name != learned:
                run.baselines[name] = (
                    float(s.get(spec.eval_key, math.nan)),
                    float(s.get("steps_mean", math.nan)),
                )


def group_runs(runs: Iterable[Run]) -> dict[str, list[Run]]:
    """Runs by label (sorted), each group sorted by seed; warns of a repeated seed."""
    groups: dict[str, list[Run]] = defaultdict(list)
    for run in runs:
        groups[run.label].append(run)
    out: dict[str, list[Run]] = {}
    for label in sorted(groups):
        members = sorted(groups[label], key=lambda r: (r.seed, str(r.path)))
        seeds = [r.seed for r in members]
        repeated = sorted({s for s in seeds if seeds.count(s) > 1})
        if repeated:
            warnings.warn(
                f"group {label!r} has several runs with seed(s) {repeated}; all are averaged "
                "(--label-from config_name tells runs apart by folder name)",
                stacklevel=2,
            )
        tasks = {r.task for r in members}
        if len(tasks) > 1:
            raise ValueError(f"group {label!r} mixes tasks {sorted(tasks)}")
        if len({r.spec for r in members}) > 1:
            raise ValueError(f"group {label!r} mixes metrics")
        out[label] = members
    return out


# ----------------------------------------------------------------------------- aggregation


def _series(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Finite points sorted by x, repeated x values averaged (np.interp needs increasing x)."""
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    ux, inverse = np.unique(x, return_inverse=True)
    sums = np.bincount(inverse, weights=y, minlength=ux.size)
    counts = np.bincount(inverse, minlength=ux.size)
    return ux, sums / np.maximum(counts, 1)


def aggregate(
    series: Sequence[tuple[np.ndarray, np.ndarray]], points: int = GRID_POINTS
) -> Curve | None:
    """Mean, min and max across ``(x, y)`` series, each interpolated linearly onto a grid of
    ``points`` over the x range all series cover; None when they share no range."""
    clean = [_series(np.asarray(x, float), np.asarray(y, float)) for x, y in series]
    clean = [(x, y) for x, y in clean if x.size]
    if not clean:
        return None
    start = max(float(x[0]) for x, _ in clean)
    stop = min(float(x[-1]) for x, _ in clean)
    if start > stop:
        return None
    grid = np.linspace(start, stop, points if stop > start else 1)
    ys = np.stack([np.interp(grid, x, y) for x, y in clean])
    return Curve(grid, ys.mean(axis=0), ys.min(axis=0), ys.max(axis=0))


def _eval_by_step(runs: Sequence[Run]) -> list[tuple[float, float, np.ndarray, np.ndarray]]:
    """Evaluation points grouped by logged step: (env steps, mean wall min, costs, lengths)."""
    by_step: dict[int, list[EvalPoint]] = defaultdict(list)
    for run in runs:
        for point in run.evals:
            by_step[point.num_timesteps].append(point)
    return [
        (
            pts[0].env_steps,
            float(np.mean([p.wall_min for p in pts])),
            np.array([p.cost for p in pts]),
            np.array([p.steps for p in pts]),
        )
        for _, pts in sorted(by_step.items())
    ]


def _spread(groups: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean, min and max of the finite values of each array (NaN where none is finite)."""
    stats = []
    for values in groups:
        a = values[np.isfinite(values)]
        stats.append((a.mean(), a.min(), a.max()) if a.size else (math.nan,) * 3)
    mean, lo, hi = (np.array(c, dtype=float) for c in zip(*stats, strict=True))
    return mean, lo, hi


def _mean_std(values: Sequence[float]) -> tuple[float, float, int]:
    """Mean, population std and count of the finite ``values`` (NaN, NaN, 0 if none)."""
    a = np.asarray(values, dtype=float)
    a = a[np.isfinite(a)]
    if not a.size:
        return math.nan, math.nan, 0
    return float(a.mean()), float(a.std()), int(a.size)


def _tail_mean(y: np.ndarray, fraction: float = FINAL_FRACTION) -> float:
    """Mean of the last ``fraction`` of the finite values (at least one), NaN if none."""
    y = y[np.isfinite(y)]
    if not y.size:
        return math.nan
    k = max(1, math.ceil(fraction * y.size))
    return float(y[-k:].mean())


@dataclass(frozen=True)
class GroupResult:
    """Final numbers of a group; ``(mean, std, count)`` across seeds where a triple."""

    label: str
    task: str
    spec: TaskCost
    seeds: tuple[int, ...]
    env_steps: float
    wall_min: float
    cost: tuple[float, float, int]
    ep_len: tuple[float, float, int]
    eval_cost: tuple[float, float, int]
    eval_steps: tuple[float, float, int]
    baselines: dict[str, tuple[float, float]]  # name -> mean (cost, steps) across seeds


def final_results(groups: Mapping[str, Sequence[Run]]) -> list[GroupResult]:
    """Per group: final log values (last 10 % of rows) and last evaluation, across seeds."""
    out = []
    for label, runs in groups.items():
        last_evals = [r.evals[-1] for r in runs if r.evals]
        out.append(
            GroupResult(
                label=label,
                task=runs[0].task,
                spec=runs[0].spec,
                seeds=tuple(r.seed for r in runs),
                env_steps=_mean_std([r.env_steps[-1] for r in runs if r.env_steps.size])[0],
                wall_min=_mean_std([r.wall_min[-1] for r in runs if r.wall_min.size])[0],
                cost=_mean_std([_tail_mean(r.cost) for r in runs]),
                ep_len=_mean_std([_tail_mean(r.ep_len) for r in runs]),
                eval_cost=_mean_std([e.cost for e in last_evals]),
                eval_steps=_mean_std([e.steps for e in last_evals]),
                baselines=_group_baselines(runs),
            )
        )
    return out


# ----------------------------------------------------------------------------- output


def _fmt(x: float, digits: int) -> str:
    """``x`` to ``digits`` significant digits, without an exponent from 1 to 10⁶."""
    if math.isfinite(x) and 10**digits <= abs(x) < 1e6:
        return f"{x:.0f}"
    return f"{x:.{digits}g}"


def _pm(stat: tuple[float, float, int], seeds: int) -> str:
    """``mean ± std`` (4 and 2 significant digits), the count when fewer than ``seeds``;
    the mean alone for one seed; ``–`` for none."""
    mean, std, n = stat
    if n == 0:
        return "–"
    text = _fmt(mean, 4) if n == 1 else f"{_fmt(mean, 4)} ± {_fmt(std, 2)}"
    return text if n == seeds else f"{text} ({n} of {seeds} seeds)"


def markdown_table(results: Sequence[GroupResult]) -> str:
    """Markdown: one table per task, then the baselines' last evaluation under it."""
    parts = [
        "# Learning curves: final results\n",
        f"Final log values: mean of the last {FINAL_FRACTION:.0%} of `tb/progress.csv` rows "
        "per seed; eval: the last deterministic evaluation (`eval.json`); mean ± std "
        "(population) across seeds. Env steps and wall minutes: means over seeds.\n",
    ]
    for task in sorted({r.task for r in results}):
        rows = [r for r in results if r.task == task]
        spec = rows[0].spec
        word = "cost" if spec.log_key is None else "reward"
        parts.append(f"## {task} ({word}: {spec.label})\n")
        parts.append(
            f"| group | seeds | env steps | wall min | final {word} (log) | final {word} (eval) "
            "| final episode length (log) | final episode length (eval) |\n"
            "|---|---|---|---|---|---|---|---|"
        )
        for r in rows:
            n = len(r.seeds)
            parts.append(
                f"| {r.label} | {n} | {r.env_steps:,.0f} | {r.wall_min:.1f} | {_pm(r.cost, n)} "
                f"| {_pm(r.eval_cost, n)} | {_pm(r.ep_len, n)} | {_pm(r.eval_steps, n)} |"
            )
        notes = [
            f"{name}: {word} {cost:.4g}, episode length {steps:.4g}"
            for name, cost, steps in unique_baselines({r.label: r.baselines for r in rows})
        ]
        parts.append("")
        if notes:
            parts.append("Baselines, last evaluation: " + "; ".join(notes) + ".\n")
    return "\n".join(parts).rstrip("\n") + "\n"


_PANELS = (
    ("cost", "env_steps", "env steps"),
    ("cost", "wall_min", "wall time [min]"),
    ("ep_len", "env_steps", "env steps"),
    ("ep_len", "wall_min", "wall time [min]"),
)


BASELINE_RTOL = 1e-3
"""Baselines of several groups within this relative difference are shown once (mean)."""


def _group_baselines(runs: Sequence[Run]) -> dict[str, tuple[float, float]]:
    """Baseline name -> (cost, episode length) of the last evaluation, mean across seeds."""
    names = sorted({n for r in runs for n in r.baselines})
    return {
        n: (
            _mean_std([r.baselines[n][0] for r in runs if n in r.baselines])[0],
            _mean_std([r.baselines[n][1] for r in runs if n in r.baselines])[0],
        )
        for n in names
    }


def unique_baselines(
    per_group: Mapping[str, Mapping[str, tuple[float, float]]],
) -> list[tuple[str, float, float]]:
    """(label, cost, steps) per baseline name: once (the mean) when every group's values
    agree within :data:`BASELINE_RTOL`, else once per group as ``name (group)``."""
    by_name: dict[str, dict[str, tuple[float, float]]] = defaultdict(dict)
    for group, baselines in per_group.items():
        for name, value in baselines.items():
            by_name[name][group] = value
    out = []
    for name in sorted(by_name):
        values = np.array(list(by_name[name].values()), dtype=float)  # (groups, 2)
        mean = values.mean(axis=0)
        spread = values.max(axis=0) - values.min(axis=0)
        agree = bool(np.all(~np.isfinite(spread) | (spread <= BASELINE_RTOL * np.abs(mean))))
        if agree:
            out.append((name, float(mean[0]), float(mean[1])))
        else:
            out.extend((f"{name} ({g})", c, st) for g, (c, st) in by_name[name].items())
    return out


def plot_task(
    task: str, groups: Mapping[str, Sequence[Run]], out_dir: Path, points: int = GRID_POINTS
) -> Path:
    """``learning_<task>.png`` (``learning_<task>_reward.png`` for the episode reward): 2×2
    panels, every group's mean and min–max band, eval markers, baselines dashed; returns
    its path."""
    spec = next(iter(groups.values()))[0].spec
    suffix = "_reward" if spec == EPISODE_REWARD else ""
    path = out_dir / f"learning_{task}{suffix}.png"
    fig, axes = plt.subplots(2, 2, figsize=(12.0, 8.0), layout="constrained")
    try:
        colors = _colors(len(groups))
        any_eval = False
        for color, (label, runs) in zip(colors, groups.items(), strict=True):
            evals = _eval_by_step(runs)
            any_eval = any_eval or bool(evals)
            for k, (ax, (what, xkey, _)) in enumerate(zip(axes.flat, _PANELS, strict=True)):
                curve = aggregate(
                    [(getattr(r, xkey), getattr(r, what)) for r in runs], points=points
                )
                name = f"{label} (n={len(runs)})" if k == 0 else None
                if curve is not None:
                    ax.plot(curve.x, curve.mean, color=color, lw=1.5, label=name)
                    ax.fill_between(curve.x, curve.lo, curve.hi, color=color, alpha=0.2, lw=0)
                if evals:
                    ex = np.array([e[0] if xkey == "env_steps" else e[1] for e in evals])
                    mean, lo, hi = _spread([e[2] if what == "cost" else e[3] for e in evals])
                    ax.errorbar(
                        ex,
                        mean,
                        yerr=np.stack([mean - lo, hi - mean]),
                        fmt="o",
                        color=color,
                        ms=5,
                        mfc="white",
                        capsize=3,
                    )
        shades = ("0.15", "0.45", "0.65", "tab:brown", "tab:olive", "tab:gray")
        lines = unique_baselines({label: _group_baselines(runs) for label, runs in groups.items()})
        for k, (name, cost, steps) in enumerate(lines):
            for j, (ax, (what, _, _)) in enumerate(zip(axes.flat, _PANELS, strict=True)):
                value = cost if what == "cost" else steps
                if math.isfinite(value):
                    ax.axhline(
                        value,
                        color=shades[k % len(shades)],
                        ls="--",
                        lw=1.1,
                        label=f"{name} (baseline, eval)" if j == 0 else None,
                    )
        if any_eval:
            axes[0, 0].errorbar(
                [],
                [],
                fmt="o",
                color="0.3",
                mfc="white",
                label="learned policy, deterministic eval",
            )
        for ax, (what, _, xlabel) in zip(axes.flat, _PANELS, strict=True):
            ax.set_xlabel(xlabel)
            ax.set_ylabel(spec.label if what == "cost" else "episode length [steps]")
            ax.grid(True, alpha=0.3)
        handles, labels = axes[0, 0].get_legend_handles_labels()
        fig.legend(
            handles,
            labels,
            loc="outside lower center",
            ncol=min(4, max(1, len(labels))),
            fontsize=8,
            framealpha=0.85,
        )
        fig.suptitle(
            f"{task}: learning curves (line: mean across seeds, band: min–max across seeds; "
            "markers: eval mean, bars: min–max)",
            fontsize=11,
        )
        fig.savefig(path, dpi=DPI)
    finally:
        plt.close(fig)
    return path


def make_curves(
    paths: Iterable[str | Path],
    out_dir: str | Path,
    label_from: str = "task",
    points: int = GRID_POINTS,
    metric: str = "cost",
) -> list[Path]:
    """Find, read and group the runs; write the figures and the table
    (``learning_curves.md``, ``learning_curves_reward.md`` for the reward); return the
    paths."""
    if label_from not in LABEL_FROM:
        raise ValueError(f"label_from must be one of {LABEL_FROM}, got {label_from!r}")
    runs = [load_run(p, label_from, metric) for p in find_runs(paths)]
    groups = group_runs(runs)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for task in sorted({r.task for r in runs}):
        of_task = {label: rs for label, rs in groups.items() if rs[0].task == task}
        written.append(plot_task(task, of_task, out, points))
    table = out / ("learning_curves.md" if metric == "cost" else "learning_curves_reward.md")
    table.write_text(markdown_table(final_results(groups)))
    written.append(table)
    return written


def main(argv: Sequence[str] | None = None) -> int:
    """``rcdpr-curves``: learning curves and a final-results table from run folders."""
    parser = argparse.ArgumentParser(
        prog="rcdpr-curves",
        description="Learning curves (task cost, episode length vs env steps and wall time, "
        "mean and min-max band across seeds) and a Markdown table of final results.",
    )
    parser.add_argument("paths", nargs="+", type=Path, help="run folders or folders above them")
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    parser.add_argument(
        "--label-from",
        choices=LABEL_FROM,
        default="task",
        help="group by config task-algo-mode (default) or by run folder name without "
        "timestamp and -seedN/_sN suffix",
    )
    parser.add_argument(
        "--points", type=int, default=GRID_POINTS, help="grid points of the aggregated curves"
    )
    parser.add_argument(
        "--metric",
        choices=METRICS,
        default="cost",
        help="the task cost (default) or the episode reward",
    )
    args = parser.parse_args(argv)
    if args.points < 1:
        parser.error("--points must be >= 1")
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            written = make_curves(args.paths, args.out, args.label_from, args.points, args.metric)
    except (ConfigError, FileNotFoundError, ValueError, yaml.YAMLError) as err:
        return fail("rcdpr-curves", err)
    for w in caught:
        print(f"rcdpr-curves: warning: {w.message}", file=sys.stderr)
    for path in written:
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
