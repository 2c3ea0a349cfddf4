"""``rcdpr-bench``: train recipes over several seeds, evaluate them beside the baselines, and
aggregate with rliable (Agarwal et al., 2021, *Deep RL at the edge of the statistical
precipice*).

For each recipe (a committed ``configs/train/NAME.yaml``) and training seed ``K`` the run
folder ``RUNS/RECIPE-seedK`` is trained with the train machinery, or continued, or reused
when it has finished (its checkpoints say which; a folder holding another recipe's or
task's run is refused). Every seed's final policy (the run folder's ``model.zip`` /
``model.npz``), or with ``--checkpoint best`` its ``best/`` (the checkpoint that scored
best on the recipe's tuning seeds, what the robust-transport recipes ship), and every
baseline that applies to the task (:func:`rcdpr_agents.baselines.baselines_for`,
``open-loop`` included) is evaluated on the evaluation seeds with ``rcdpr-eval``'s
machinery: the trained policies in their training configuration, the baselines in the
same task through the rate interface.

Aggregates, per policy: the interquartile mean (IQM) of the episode reward and of the
task's cost (its scene's :attr:`~rcdpr_env.envs.scenes.Scene.cost_term`, read as
``rcdpr-curves`` reads it: :data:`rcdpr_train.report.curves.COSTS`), each with a 95 %
stratified-bootstrap confidence interval, and the probability that the recipe improves
on each baseline (on the reward, and on the cost: lower is better). The score matrix of
a policy is training seeds × evaluation seeds (a baseline has one row); the bootstrap
resamples both (``task_bootstrap``), so an interval counts the spread over evaluation
episodes as well as over training seeds, and a baseline's is not zero.

Outputs in ``--out``: ``benchmark.json`` (per recipe its training seeds' run folders, the
hashes of their final models and per-episode results, the baselines' per-episode results
and every policy's aggregates: the one source of the tables), ``benchmark.md`` and
``profile_RECIPE.png`` (performance profiles: the fraction of episodes above a reward /
below a cost, with 95 % bands); with ``--ship DIR``, each seed's policy folder (the files
of a shipped one) in ``DIR/RECIPE-seedK``. Recipes not named on the command line are kept
from an existing ``benchmark.json``, so adding a recipe is one command. Each evaluated
policy's episodes are cached in ``OUT/cache/`` (atomically, keyed by what they depend on:
the model file's hash, the task settings as resolved from its YAML and system file, the
seeds), so a stopped run (Ctrl-C) keeps what finished and the same command picks up
from there. ``rcdpr-bench --tables`` writes
the tables of a ``benchmark.json`` into README.md and docs/benchmark.md between the
markers :data:`START` and :data:`END`.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import hashlib
import importlib.util
import json
import math
import re
import time
from collections import Counter
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from functools import partial
from importlib.metadata import version
from itertools import pairwise
from pathlib import Path
from typing import Any

import numpy as np

from rcdpr_agents.base import EpisodeStats, Policy
from rcdpr_agents.baselines import baselines_for
from rcdpr_agents.learned import LearnedPolicy, model_file
from rcdpr_agents.open_loop import schedule_path
from rcdpr_env.envs.scenes import task_spec
from rcdpr_env.envs.tasks import make_task_config, task_system
from rcdpr_train.checkpoints import (
    CheckpointError,
    RunState,
    atomic_write,
    atomic_write_text,
    latest_checkpoint,
    load_run_config,
    run_state,
    setting_differences,
)
from rcdpr_train.config import (
    MAX_SEED,
    TRAINING_SEED_BASE,
    TUNING_SEEDS,
    TrainConfig,
    load_train_config,
    resolve_path,
)
from rcdpr_train.engines.interrupt import stop_requested
from rcdpr_train.report.curves import COSTS
from rcdpr_train.report.evaluate import (
    METRICS,
    baseline_overrides,
    episode_bar,
    evaluate,
    resolve_policy,
)

START = "<!-- benchmark:start -->"
END = "<!-- benchmark:end -->"
FORMAT = 1
"""Version of ``benchmark.json``'s layout."""

CONFIDENCE = 0.95
REWARD = "episode_reward"


CHECKPOINTS = ("final", "best")
"""Which policy of each training seed is evaluated and shipped: the run folder's final
one, or ``best/``."""


class BenchError(ValueError):
    """Bad input to ``rcdpr-bench``, found before anything is trained or written."""


class BenchInterruptError(Exception):
    """A stop request (Ctrl-C, SIGTERM) between two episodes or during training."""


# ---------------------------------------------------------------- seeds
def parse_seeds(text: str, option: str) -> list[int]:
    """``"1000-1019"``, ``"100000,100004"`` or ``"100000-100016:4"`` (a range, inclusive,
    with a step) as a sorted list of distinct seeds in 0..MAX_SEED."""
    seeds: list[int] = []
    for part in text.split(","):
        match = re.fullmatch(r"\s*(\d+)\s*(?:-\s*(\d+)\s*(?::\s*(\d+)\s*)?)?", part)
        if not match:
            raise BenchError(f"{option} {text!r}: expected seeds like 1000-1019 or 7,9 or 0-8:4")
        first = int(match[1])
        last = int(match[2]) if match[2] else first
        step = int(match[3]) if match[3] else 1
        if last < first or step < 1:
            raise BenchError(f"{option} {text!r}: {part.strip()} is an empty range")
        seeds.extend(range(first, last + 1, step))
    if max(seeds) > MAX_SEED:
        raise BenchError(f"{option} {text!r}: seeds must be at most {MAX_SEED}")
    if len(set(seeds)) != len(seeds):
        raise BenchError(f"{option} {text!r}: a seed is given twice")
    return sorted(seeds)


def _span(seeds: Sequence[int]) -> str:
    """``1000-1019`` for a contiguous range, else the list."""
    if len(seeds) > 1 and list(seeds) == list(range(seeds[0], seeds[-1] + 1)):
        return f"{seeds[0]}-{seeds[-1]}"
    return ", ".join(map(str, seeds))


def env_seeds(cfg: TrainConfig) -> range:
    """The seeds a run's training envs start from: ``seed`` to ``seed + n_envs - 1`` (the vector
    env seeds env i with ``seed + i``; ARS draws its episodes' seeds at or above
    :data:`TRAINING_SEED_BASE` from ``seed`` instead)."""
    return range(cfg.seed, cfg.seed + (1 if cfg.algo == "ars" else cfg.n_envs))


def check_seeds(recipe: str, configs: Mapping[int, TrainConfig], eval_seeds: Sequence[int]) -> None:
    """The seed conventions of docs/learning.md: training seeds at or above
    :data:`TRAINING_SEED_BASE`, no two runs sharing a training env seed, evaluation seeds
    below the tuning range and apart from the seeds the recipe tunes on (``eval_seed``,
    which picks ``best/``)."""
    tuning = [s for s in eval_seeds if s in TUNING_SEEDS]
    if tuning:
        raise BenchError(
            f"evaluation seeds {_span(tuning)} fall in the tuning range "
            f"{TUNING_SEEDS.start}-{TUNING_SEEDS.stop - 1}: evaluate on seeds used for nothing "
            "else (e.g. 1000-1019)"
        )
    trained = [s for s in eval_seeds if s >= TRAINING_SEED_BASE]
    if trained:
        raise BenchError(
            f"evaluation seeds {_span(trained)} overlap the training seeds "
            f"({TRAINING_SEED_BASE}+): evaluate below {TUNING_SEEDS.start}"
        )
    taken: dict[int, int] = {}
    for seed, cfg in configs.items():
        if seed < TRAINING_SEED_BASE:
            raise BenchError(
                f"training seed {seed} is below {TRAINING_SEED_BASE}: training seeds are "
                f"{TRAINING_SEED_BASE}+, apart from the evaluation and tuning seeds"
            )
        for s in env_seeds(cfg):
            if s in taken:
                first, n = min(configs), cfg.n_envs
                raise BenchError(
                    f"{recipe}: training seeds {taken[s]} and {seed} share the env seed {s} "
                    f"(a run seeds its {n} envs SEED..SEED+{n - 1}): space them at least {n} "
                    f"apart, e.g. --train-seeds {first}-{first + 4 * n}:{n}"
                )
            taken[s] = seed
        tunes = range(cfg.eval_seed, cfg.eval_seed + cfg.eval_episodes)
        overlap = [s for s in eval_seeds if s in tunes]
        if overlap:
            raise BenchError(
                f"{recipe} tunes on seeds {_span(list(tunes))} (eval_seed, which picks best/), "
                f"and the evaluation seeds {_span(overlap)} are among them"
            )


# ---------------------------------------------------------------- recipes and run folders
@dataclass(frozen=True)
class Recipe:
    """A committed training config over training seeds, with the bench's overrides."""

    name: str
    overrides: tuple[str, ...]
    configs: Mapping[int, TrainConfig]  # by training seed

    @property
    def task(self) -> str:
        """The task every seed trains on."""
        return next(iter(self.configs.values())).task

    @property
    def env(self) -> Mapping[str, Any]:
        """The env overrides every seed trains with."""
        return next(iter(self.configs.values())).env


def load_recipe(name: str, overrides: Sequence[str], seeds: Sequence[int]) -> Recipe:
    """``configs/train/NAME.yaml`` with ``overrides``, once per training seed."""
    if Path(name).name != name or Path(name).suffix:
        raise BenchError(f"recipe {name!r}: a recipe is the name of a config in configs/train/")
    resolve_path(name)  # FileNotFoundError naming the available ones
    configs = {seed: load_train_config(name, [*overrides, f"seed={seed}"]) for seed in seeds}
    cfg = configs[seeds[0]]
    if cfg.engine != "sb3":
        raise BenchError(f"recipe {name!r} trains with engine: {cfg.engine}; rcdpr-bench runs sb3")
    return Recipe(name, tuple(overrides), configs)


def run_dir_of(runs: Path, recipe: str, seed: int) -> Path:
    """The run folder of a recipe's training seed."""
    return runs / f"{recipe}-seed{seed}"


def _shaping(cfg: TrainConfig) -> dict[str, Any]:
    """What makes two runs the same recipe: the settings that shape training, and how long."""
    return {**cfg.training_settings(), "total_timesteps": cfg.total_timesteps}


def check_run_dir(run_dir: Path, cfg: TrainConfig, recipe: str) -> RunState:
    """What ``run_dir`` holds, refusing a folder ``recipe`` cannot train or reuse: another
    recipe's or task's run, a trained run without checkpoints, or files that are no run."""
    state = run_state(run_dir)
    if state is RunState.FOREIGN:
        raise BenchError(f"{run_dir} holds files that are no run; move them, or choose --runs")
    if state is RunState.ORPHANED:
        raise BenchError(f"{run_dir} holds a trained run without checkpoints; move it away")
    if state is RunState.NEW:
        return state
    try:
        held = load_run_config(run_dir)
    except (CheckpointError, ValueError) as err:
        raise BenchError(f"{run_dir}: {err}") from None
    if held.task != cfg.task:
        raise BenchError(
            f"{run_dir} holds a run on task {held.task}, not {recipe}'s {cfg.task}; move it, "
            "or choose another --runs"
        )
    differences = setting_differences(_shaping(held), _shaping(cfg))
    if differences:
        raise BenchError(
            f"{run_dir} holds a run of another recipe than {recipe} with seed {cfg.seed} "
            f"(as the recipe: {'; '.join(differences)}); move it, or choose another --runs"
        )
    return state


def finished(run_dir: Path, cfg: TrainConfig) -> bool:
    """Whether the run has trained to its ``total_timesteps`` and saved its final policy."""
    if run_state(run_dir) is not RunState.CHECKPOINTED:
        return False
    suffix = ".npz" if cfg.algo == "ars" else ".zip"
    try:
        step = latest_checkpoint(run_dir, suffix)[2]
    except CheckpointError:
        return False
    return step >= cfg.total_timesteps and (run_dir / model_file(cfg.algo)).is_file()


def train_run(run_dir: Path, cfg: TrainConfig, progress: bool) -> bool:
    """Train or continue the run (the train machinery; its log table stays in ``tb/``);
    False when a stop request interrupted it (its checkpoint is saved)."""
    from rcdpr_train.engines.ppo import resume, train

    if run_state(run_dir) is RunState.NEW:
        return train(cfg, run_dir, progress, echo=False)
    return resume(run_dir, progress, echo=False)


# ---------------------------------------------------------------- evaluation and its cache
def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _plain(value: Any) -> Any:
    """A numpy value as JSON; any other type is refused, so that no object's default
    text (its memory address) can make the key differ from run to run."""
    if isinstance(value, np.ndarray | np.generic):
        return value.tolist()
    raise TypeError(f"task settings hold a {type(value).__name__}, which the cache key cannot hash")


def task_fingerprint(task: str, env: Mapping[str, Any]) -> str:
    """A hash of the settings the task's episodes are drawn and run from: its YAML (with
    the defaults and what it extends) under ``env``, and the system those build. A changed
    task YAML or system file gives another key, so the cache never serves its old
    episodes; a change to the code does not (delete the cache then)."""
    config = make_task_config(task, env)
    settings = {
        "task": dataclasses.asdict(config),
        "system": dataclasses.asdict(task_system(config)),
    }
    text = json.dumps(settings, sort_keys=True, default=_plain)
    return hashlib.sha256(text.encode()).hexdigest()


def episode_row(seed: int, stats: EpisodeStats) -> dict[str, Any]:
    """One episode's metrics (:data:`~rcdpr_train.report.evaluate.METRICS`) and its end."""
    row: dict[str, Any] = {"seed": seed}
    for column, attr in METRICS:
        value = getattr(stats, attr)
        row[column] = int(value) if column == "steps" else float(value)
    row["termination"] = stats.termination_reason or "time_limit"
    return row


@dataclass
class Evaluator:
    """Evaluates policies on the evaluation seeds, cached in ``cache`` (a folder)."""

    cache: Path
    seeds: Sequence[int]
    bar: Any = None

    def key(self, task: str, env: Mapping[str, Any], identity: Mapping[str, Any]) -> str:
        """The cache file name of a policy's episodes: a hash of what they depend on."""
        data = {"task": task, "env": env, "seeds": list(self.seeds), **identity}
        data["settings"] = task_fingerprint(task, env)
        text = json.dumps(data, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:20] + ".json"

    def episodes(
        self,
        task: str,
        env: Mapping[str, Any],
        identity: Mapping[str, Any],
        make: Callable[[], Policy],
    ) -> list[dict[str, Any]]:
        """The policy's per-episode rows on the seeds: from the cache, else evaluated (one
        episode after another, a stop request honoured between two) and cached."""
        path = self.cache / self.key(task, env, identity)
        if path.is_file():
            rows: list[dict[str, Any]] = json.loads(path.read_text())["episodes"]
            if self.bar is not None:
                self.bar.update(len(rows))
            return rows
        policy = make()

        def tick(_: EpisodeStats) -> None:
            if self.bar is not None:
                self.bar.update()
            if stop_requested():
                raise BenchInterruptError

        first = self.seeds[0]
        stats = evaluate(policy, task, env, len(self.seeds), first, on_episode=tick)
        rows = [episode_row(first + k, s) for k, s in enumerate(stats)]
        record = {"task": task, "env": dict(env), **identity, "episodes": rows}
        atomic_write_text(path, json.dumps(record, indent=1, default=str) + "\n")
        return rows


def policy_dir(run_dir: Path, checkpoint: str) -> Path:
    """The folder of a run's evaluated policy: the run folder (final) or its ``best/``."""
    return run_dir if checkpoint == "final" else run_dir / "best"


def writes_best(cfg: TrainConfig) -> bool:
    """Whether a run of ``cfg`` evaluates checkpoints on its tuning seeds (and so keeps
    ``best/``)."""
    return cfg.eval_episodes > 0 and cfg.eval_every <= cfg.total_timesteps


def trained_identity(folder: Path, cfg: TrainConfig) -> dict[str, Any]:
    """What a trained policy's episodes depend on: its model file's content."""
    model = folder / model_file(cfg.algo)
    if not model.is_file():
        raise BenchError(
            f"{model} is missing: the run evaluated no checkpoint to keep (or none within "
            "its best_payload_err_ratio)"
        )
    return {"policy": "trained", "model_sha256": _sha256(model)}


def baseline_identity(name: str, task: str) -> dict[str, Any]:
    """What a baseline's episodes depend on: its name (and the open-loop schedule's file)."""
    identity: dict[str, Any] = {"policy": name}
    if name == "open-loop":
        identity["schedule_sha256"] = _sha256(schedule_path(task))
    return identity


# ---------------------------------------------------------------- aggregates (rliable)
@dataclass(frozen=True)
class Cost:
    """How a task's cost is read from an episode row."""

    column: str
    label: str

    @classmethod
    def of(cls, task: str) -> Cost:
        """The cost of ``task``'s scene, as :data:`~rcdpr_train.report.curves.COSTS` reads it."""
        spec = COSTS[task_spec(task).scene.cost_term]
        return cls(spec.eval_key.removesuffix("_mean"), spec.label)


def score_matrix(runs: Sequence[Sequence[Mapping[str, Any]]], column: str) -> np.ndarray:
    """Runs × evaluation seeds of one metric (every run on the same seeds, in order)."""
    return np.array([[float(row[column]) for row in rows] for rows in runs])


def _interval(point: float, ci: np.ndarray) -> dict[str, Any]:
    return {"value": float(point), "ci": [float(ci[0]), float(ci[1])]}


@contextlib.contextmanager
def _seeded(seed: int) -> Iterator[None]:
    """numpy's global generator seeded, and restored after: rliable's bootstrap draws its
    indices from it (its ``random_state`` does not reach them), and the intervals of a
    ``benchmark.json`` should not change from one run to the next."""
    state = np.random.get_state()  # noqa: NPY002
    np.random.seed(seed)  # noqa: NPY002 - the generator rliable draws from
    try:
        yield
    finally:
        np.random.set_state(state)  # noqa: NPY002


def improvement_interval(
    x: np.ndarray, y: np.ndarray, reps: int, rng: np.random.Generator
) -> np.ndarray:
    """95 % percentile interval of rliable's probability of improvement of ``x`` over ``y``
    (runs × evaluation seeds each) under a two-level bootstrap: the evaluation seeds
    resampled (the same for both), then each one's runs. (rliable's own interval for a
    pair resamples the runs only, which for a baseline of one run leaves out the spread
    over evaluation seeds.) Vectorised over the samples."""
    tasks = rng.integers(0, x.shape[1], size=(reps, 1, x.shape[1]))
    xs = x[rng.integers(0, x.shape[0], size=(reps, x.shape[0], x.shape[1])), tasks]
    ys = y[rng.integers(0, y.shape[0], size=(reps, y.shape[0], y.shape[1])), tasks]
    wins = (xs[:, :, None, :] > ys[:, None, :, :]) + 0.5 * (xs[:, :, None, :] == ys[:, None, :, :])
    p = wins.mean(axis=(1, 2, 3))
    alpha = 100 * (1 - CONFIDENCE) / 2
    return np.percentile(p, [alpha, 100 - alpha])


def aggregate(
    policies: Mapping[str, Sequence[Sequence[Mapping[str, Any]]]],
    recipe: str,
    cost: Cost,
    reps: int,
    seed: int = 0,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Per policy the IQM of the reward and of the cost with 95 % intervals; per baseline
    the probability that ``recipe`` improves on it (reward higher, cost lower)."""
    from rliable import library as rly
    from rliable import metrics

    def iqm(scores: np.ndarray) -> np.ndarray:
        return np.array([metrics.aggregate_iqm(scores)])

    out: dict[str, Any] = {}
    with _seeded(seed):
        for name, runs in policies.items():
            entry: dict[str, Any] = {"runs": len(runs), "episodes": len(runs[0])}
            for key, column in ((REWARD, REWARD), ("cost", cost.column)):
                point, ci = rly.get_interval_estimates(
                    {name: score_matrix(runs, column)},
                    iqm,
                    reps=reps,
                    task_bootstrap=True,
                    confidence_interval_size=CONFIDENCE,
                )
                entry[key] = _interval(point[name][0], ci[name][:, 0])
            out[name] = entry
    rng = np.random.default_rng(seed)
    improvement: dict[str, Any] = {}
    mine = policies[recipe]
    for name, runs in policies.items():
        if name == recipe:
            continue
        improvement[name] = {}
        for key, column, sign in ((REWARD, REWARD, 1.0), ("cost", cost.column, -1.0)):
            x, y = sign * score_matrix(mine, column), sign * score_matrix(runs, column)
            p = float(metrics.probability_of_improvement(x, y))
            improvement[name][key] = _interval(p, improvement_interval(x, y, reps, rng))
    return out, improvement


PROFILE_REPS = 2000
"""Bootstrap samples of a performance profile's bands (rliable's default; each sample
evaluates the whole profile)."""


def plot_profiles(
    policies: Mapping[str, Sequence[Sequence[Mapping[str, Any]]]],
    recipe: str,
    cost: Cost,
    path: Path,
    reps: int,
) -> None:
    """Performance profiles of every policy: the fraction of episodes with a reward above
    τ, and with a cost below τ, with 95 % bootstrap bands (rliable)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from rliable import library as rly

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for ax, column, sign, label in (
        (axes[0], REWARD, 1.0, "episode reward τ"),
        (axes[1], cost.column, -1.0, f"{cost.label} τ"),
    ):
        scores = {n: sign * score_matrix(runs, column) for n, runs in policies.items()}
        values = np.concatenate([s.ravel() for s in scores.values()])
        taus = np.linspace(values.min(), values.max(), 81)
        with _seeded(0):
            profiles, bands = rly.create_performance_profile(
                scores, taus, reps=min(reps, PROFILE_REPS), task_bootstrap=True
            )
        for name in policies:
            x = sign * taus
            (line,) = ax.plot(x, profiles[name], lw=2.5 if name == recipe else 1.2, label=name)
            ax.fill_between(x, bands[name][0], bands[name][1], color=line.get_color(), alpha=0.2)
        ax.set_xlabel(label)
        ax.set_ylabel("fraction of episodes " + ("> τ" if sign > 0 else "< τ"))
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(f"{recipe}: performance profiles (95 % stratified-bootstrap bands)")
    fig.tight_layout()
    atomic_write(path, lambda p: fig.savefig(p, format="png", dpi=110))
    plt.close(fig)


def require_rliable() -> None:
    """``BenchError`` where rliable is missing (it comes with the ``bench`` extra)."""
    if importlib.util.find_spec("rliable") is None:
        raise BenchError(
            "rcdpr-bench needs rliable: pip install -e '.[train,bench]' (make install has it)"
        )


# ---------------------------------------------------------------- the benchmark
@dataclass(frozen=True)
class Plan:
    """What one ``rcdpr-bench`` call does, checked before anything runs."""

    recipes: Sequence[Recipe]
    eval_seeds: Sequence[int]
    runs: Path
    out: Path
    reps: int
    progress: bool
    ship: Path | None = None  # copy each seed's policy folder to SHIP/RECIPE-seedK
    checkpoint: str = "final"  # one of CHECKPOINTS


def check_plan(plan: Plan) -> None:
    """Every check that needs no training: seeds and run folders (nothing is written)."""
    if plan.checkpoint not in CHECKPOINTS:
        raise BenchError(f"--checkpoint {plan.checkpoint!r}: one of {', '.join(CHECKPOINTS)}")
    for recipe in plan.recipes:
        check_seeds(recipe.name, recipe.configs, plan.eval_seeds)
        cfg = next(iter(recipe.configs.values()))
        if plan.checkpoint == "best" and not writes_best(cfg):
            raise BenchError(
                f"--checkpoint best: {recipe.name} evaluates no checkpoint on its tuning seeds "
                f"(eval_episodes {cfg.eval_episodes}, eval_every {cfg.eval_every:,} of "
                f"total_timesteps {cfg.total_timesteps:,}), so it keeps no best/; use "
                "--checkpoint final"
            )
        for seed, cfg in recipe.configs.items():
            check_run_dir(run_dir_of(plan.runs, recipe.name, seed), cfg, recipe.name)


def _say(message: str) -> None:
    print(f"rcdpr-bench: {message}", flush=True)


def _train_wall(cache: Path, run_dir: Path) -> Path:
    """Where the bench keeps the wall time it spent training a run folder."""
    return cache / f"train-{hashlib.sha256(str(run_dir.resolve()).encode()).hexdigest()[:16]}.json"


POLICY_FILES = ("config.yaml", "model.zip", "model.npz", "obs_norm.npz", "best.json")
"""A shipped folder's files from the evaluated policy's folder (:func:`policy_dir`; a
``best/`` adds its record of when it was chosen), where it has them."""

RUN_RECORD_FILES = ("eval.json", "tb/progress.csv")
"""A shipped folder's files from the run folder: its evaluations and its training log."""


def ship(run_dir: Path, target: Path, checkpoint: str = "final") -> None:
    """Copy a run's evaluated policy and the run's record into ``target`` (flat, each
    atomically): what a shipped policy folder holds (README, "Shipped policies"). A file
    the source lacks is removed from ``target``, so no earlier ship's file outlives it."""
    folder = policy_dir(run_dir, checkpoint)
    sources = [folder / n for n in POLICY_FILES] + [run_dir / n for n in RUN_RECORD_FILES]
    for source in sources:
        if source.is_file():
            atomic_write(target / source.name, partial(_copy, source))
        else:
            (target / source.name).unlink(missing_ok=True)


def _copy(source: Path, to: Path) -> None:
    to.write_bytes(source.read_bytes())


ELAPSED = "time/time_elapsed"
"""The ``progress.csv`` column of seconds since training (or its latest resume) began."""


def logged_train_wall(run_dir: Path) -> float | None:
    """A run's training wall seconds as its own log says (``tb/progress.csv``): the last
    ``time/time_elapsed`` of each stretch, summed, since the column restarts at each
    resume. None without a log. For run folders the bench reused rather than trained."""
    log = run_dir / "tb" / "progress.csv"
    if not log.is_file():
        return None
    with log.open(newline="") as handle:
        elapsed = [float(row[ELAPSED]) for row in csv.DictReader(handle) if row.get(ELAPSED)]
    if not elapsed:
        return None
    ends = [a for a, b in pairwise(elapsed) if b < a]
    return sum(ends) + elapsed[-1]


TrainWall = tuple[float | None, str]
"""Seconds of a seed's training and where they come from: ``bench`` (timed by the bench
as it trained) or ``log`` (a reused run's own log, :func:`logged_train_wall`)."""


def train_recipe(plan: Plan, recipe: Recipe) -> dict[int, TrainWall]:
    """Train (or finish) every seed's run; the wall seconds each took, and their source."""
    cache = plan.out / "cache"
    walls: dict[int, TrainWall] = {}
    for k, (seed, cfg) in enumerate(recipe.configs.items(), 1):
        run_dir = run_dir_of(plan.runs, recipe.name, seed)
        record = _train_wall(cache, run_dir)
        spent = json.loads(record.read_text())["wall_s"] if record.is_file() else None
        if not finished(run_dir, cfg):
            _say(f"{recipe.name} seed {seed} ({k}/{len(recipe.configs)}): training {run_dir}")
            started = time.monotonic()
            done = train_run(run_dir, cfg, plan.progress)
            spent = (spent or 0.0) + time.monotonic() - started
            atomic_write_text(record, json.dumps({"run_dir": str(run_dir), "wall_s": spent}) + "\n")
            if not done or not finished(run_dir, cfg):
                raise BenchInterruptError
        if spent is None:
            logged = logged_train_wall(run_dir)
            walls[seed] = (None if logged is None else round(logged, 1), "log")
        else:
            walls[seed] = (round(float(spent), 1), "bench")
    return walls


def evaluate_recipe(plan: Plan, recipe: Recipe) -> dict[str, Any]:
    """Every seed's policy (final or ``best/``) and every baseline of the task on the
    evaluation seeds."""
    task, n = recipe.task, len(plan.eval_seeds)
    names = baselines_for(task)
    bar = episode_bar(
        (len(recipe.configs) + len(names)) * n, f"evaluate {recipe.name}", plan.progress
    )
    evaluator = Evaluator(plan.out / "cache", plan.eval_seeds, bar)
    seeds: dict[str, Any] = {}
    try:
        for seed, cfg in recipe.configs.items():
            run_dir = run_dir_of(plan.runs, recipe.name, seed)
            folder = policy_dir(run_dir, plan.checkpoint)
            bar.set_postfix_str(f"seed {seed}")
            identity = trained_identity(folder, cfg)
            rows = evaluator.episodes(
                task,
                dict(cfg.env),  # its training configuration, as rcdpr-eval runs it
                identity,
                partial(LearnedPolicy.load, folder),
            )
            seeds[str(seed)] = {
                "run_dir": str(run_dir),
                "model_sha256": identity["model_sha256"],
                "episodes": rows,
            }
        baselines: dict[str, Any] = {}
        shared = baseline_overrides(recipe.env)
        for name in names:
            bar.set_postfix_str(name)
            rows = evaluator.episodes(
                task, shared, baseline_identity(name, task), partial(resolve_policy, name, task)
            )
            baselines[name] = {"env": shared, "episodes": rows}
    finally:
        bar.close()
    return {"seeds": seeds, "baselines": baselines}


def recipe_entry(plan: Plan, recipe: Recipe) -> dict[str, Any]:
    """A recipe's part of ``benchmark.json``: trained, evaluated, aggregated, profiled."""
    walls = train_recipe(plan, recipe)
    evaluated = evaluate_recipe(plan, recipe)
    for seed, (wall, source) in walls.items():
        evaluated["seeds"][str(seed)]["train_wall_s"] = wall
        evaluated["seeds"][str(seed)]["train_wall_from"] = source
        if plan.ship is not None:
            target = plan.ship / f"{recipe.name}-seed{seed}"
            ship(run_dir_of(plan.runs, recipe.name, seed), target, plan.checkpoint)
            evaluated["seeds"][str(seed)]["shipped"] = str(target)
    cost = Cost.of(recipe.task)
    policies = {recipe.name: [s["episodes"] for s in evaluated["seeds"].values()]}
    policies.update({n: [b["episodes"]] for n, b in evaluated["baselines"].items()})
    aggregates, improvement = aggregate(policies, recipe.name, cost, plan.reps)
    plot_profiles(policies, recipe.name, cost, plan.out / f"profile_{recipe.name}.png", plan.reps)
    cfg = next(iter(recipe.configs.values()))
    return {
        "task": recipe.task,
        "config": f"configs/train/{recipe.name}.yaml",
        "overrides": list(recipe.overrides),
        "checkpoint": plan.checkpoint,
        "algo": cfg.algo,
        "total_timesteps": cfg.total_timesteps,
        "cost": {"column": cost.column, "label": cost.label},
        "training_seeds": [int(s) for s in recipe.configs],
        "eval_seeds": [plan.eval_seeds[0], plan.eval_seeds[-1]],
        **evaluated,
        "aggregates": aggregates,
        "probability_of_improvement": improvement,
        "figure": f"profile_{recipe.name}.png",
    }


def read_benchmark(path: Path) -> dict[str, Any]:
    """A ``benchmark.json`` (``BenchError`` if it is not one)."""
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as err:
        raise BenchError(f"{path}: unreadable ({err})") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT or "recipes" not in data:
        raise BenchError(f"{path}: not a benchmark.json of format {FORMAT}")
    return data


def run_benchmark(plan: Plan) -> dict[str, Any]:
    """Train, evaluate and aggregate every recipe; write ``benchmark.json``, ``.md`` and
    the figures (recipes already in ``benchmark.json`` and not in the plan are kept)."""
    path = plan.out / "benchmark.json"
    data: dict[str, Any] = {"format": FORMAT, "recipes": {}}
    if path.is_file():
        data = read_benchmark(path)
    for recipe in plan.recipes:
        data["recipes"][recipe.name] = recipe_entry(plan, recipe)
    data["meta"] = {
        "bootstrap_reps": plan.reps,
        "confidence": CONFIDENCE,
        "rliable": version("rliable"),
        "written_by": "rcdpr-bench",
    }
    atomic_write_text(path, json.dumps(data, indent=1) + "\n")
    atomic_write_text(plan.out / "benchmark.md", docs_tables(data, figures=""))
    return data


# ---------------------------------------------------------------- tables
def _num(x: float) -> str:
    """Four significant digits (three for small numbers), minus signs as in the README."""
    if not math.isfinite(x):
        return "–"
    text = f"{x:.4g}" if abs(x) >= 1 else f"{x:.3g}"
    return text.replace("-", "−")


def _cell(value: Mapping[str, Any]) -> str:
    lo, hi = value["ci"]
    return f"{_num(value['value'])} [{_num(lo)}, {_num(hi)}]"


def recipe_table(name: str, entry: Mapping[str, Any]) -> str:
    """One recipe's aggregate table: IQM and 95 % CI of reward and cost per policy, and
    the probability that the recipe improves on each baseline."""
    seeds, (first, last) = entry["training_seeds"], entry["eval_seeds"]
    cost = entry["cost"]["label"]
    kept = _checkpoint_kept(entry)
    lines = [
        f"**`{name}`** on `{entry['task']}` ({entry['algo']}, `total_timesteps` "
        f"{entry['total_timesteps']:,}; {len(seeds)} training seeds {_span(seeds)}, {kept}; "
        f"evaluation seeds {first}–{last})",
        "",
        f"| policy | IQM episode reward [95% CI] | IQM {cost} [95% CI] | "
        f"P({name} better): reward | P({name} better): cost |",
        "|---|---|---|---|---|",
    ]
    improvement = entry["probability_of_improvement"]
    for policy, agg in entry["aggregates"].items():
        pair = improvement.get(policy)
        cells = [_cell(pair[REWARD]), _cell(pair["cost"])] if pair else ["–", "–"]
        label = f"**{policy}** ({agg['runs']} seeds)" if policy == name else policy
        lines.append(
            f"| {label} | {_cell(agg[REWARD])} | {_cell(agg['cost'])} | " + " | ".join(cells) + " |"
        )
    return "\n".join(lines) + "\n"


def early_ends(rows: Sequence[Mapping[str, Any]]) -> str:
    """How many episodes ended before the time limit, and why: ``13/20 (drone_collision 9,
    td_infeasible 4)``, the commonest reason first (``0/20`` when none did)."""
    reasons = Counter(r["termination"] for r in rows if r["termination"] != "time_limit")
    count = f"{sum(reasons.values())}/{len(rows)}"
    if not reasons:
        return count
    ranked = sorted(reasons.items(), key=lambda item: (-item[1], item[0]))
    return f"{count} ({', '.join(f'{reason} {n}' for reason, n in ranked)})"


def seeds_table(name: str, entry: Mapping[str, Any]) -> str:
    """Per training seed: mean reward and cost over the evaluation seeds, early ends and
    their reasons, and the wall time of its training."""
    column = entry["cost"]["column"]
    lines = [
        f"| `{name}` seed | mean episode reward | mean {entry['cost']['label']} | early ends "
        "| training wall (s) |",
        "|---|---|---|---|---|",
    ]
    for seed, s in entry["seeds"].items():
        rows = s["episodes"]
        wall = s.get("train_wall_s")
        logged = s.get("train_wall_from") == "log"
        shown = "–" if wall is None else f"{wall:.0f}" + (" (log)" if logged else "")
        lines.append(
            f"| {seed} | {_num(np.mean([r[REWARD] for r in rows]))} | "
            f"{_num(np.mean([r[column] for r in rows]))} | {early_ends(rows)} | {shown} |"
        )
    if any(s.get("train_wall_from") == "log" for s in entry["seeds"].values()):
        lines.append(
            "\n(log): a run the bench reused; its wall time is the run's own log's "
            f"(`tb/progress.csv`, `{ELAPSED}`)."
        )
    return "\n".join(lines) + "\n"


def _checkpoint_kept(entry: Mapping[str, Any]) -> str:
    """How a recipe's evaluated policies were kept, as the tables say it."""
    if entry.get("checkpoint") == "best":
        return "each seed's `best/`, chosen on its tuning seeds"
    return "final policies"


def summary_table(data: Mapping[str, Any]) -> str:
    """One row per recipe: its IQM reward beside that of its task's strongest baseline (the
    highest IQM reward) and the probability that the recipe does better than it."""
    lines = [
        "| recipe | task | training seeds | evaluation seeds | IQM episode reward [95% CI] "
        "| strongest baseline | its IQM episode reward [95% CI] | P(recipe better): reward |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, entry in data["recipes"].items():
        aggregates = entry["aggregates"]
        strongest = max(
            (p for p in aggregates if p != name), key=lambda p: aggregates[p][REWARD]["value"]
        )
        pair = entry["probability_of_improvement"][strongest]
        first, last = entry["eval_seeds"]
        lines.append(
            f"| `{name}` | `{entry['task']}` | {len(entry['training_seeds'])} "
            f"({_checkpoint_kept(entry)}) | {first}–{last} | {_cell(aggregates[name][REWARD])} "
            f"| {strongest} | {_cell(aggregates[strongest][REWARD])} | {_cell(pair[REWARD])} |"
        )
    return "\n".join(lines) + "\n"


def readme_tables(data: Mapping[str, Any]) -> str:
    """The README's block: one summary row per recipe (the full tables are the docs')."""
    if not data.get("recipes"):
        return "*No benchmark yet: `rcdpr-bench RECIPE --out docs/benchmark --tables`.*\n"
    intro = (
        "Benchmark (`rcdpr-bench`; interquartile means over training seeds × evaluation\n"
        "episodes, 95 % stratified-bootstrap intervals, rliable; every baseline, the task\n"
        "costs and per-seed results in `docs/benchmark.md`):\n"
    )
    return intro + "\n" + summary_table(data)


def docs_tables(data: Mapping[str, Any], figures: str = "benchmark/") -> str:
    """docs/benchmark.md's block (and the output's ``benchmark.md``, ``figures`` ""):
    every recipe's aggregate table, its per-seed table and its figure (in ``figures``)."""
    if not data.get("recipes"):
        return readme_tables(data)
    parts = []
    for name, entry in data["recipes"].items():
        parts += [f"### `{name}`\n", recipe_table(name, entry), seeds_table(name, entry)]
        parts.append(f"![{name} performance profiles]({figures}{entry['figure']})\n")
    return "\n".join(parts)


TABLE_FILES: dict[str, Callable[[Mapping[str, Any]], str]] = {
    "README.md": readme_tables,
    "docs/benchmark.md": docs_tables,
}
"""The files holding benchmark tables (relative to the repository) and what each holds."""

DEFAULT_BENCHMARK = Path("docs/benchmark/benchmark.json")
"""The committed benchmark: the one source of the tables."""


def marked_block(text: str, where: str) -> tuple[int, int]:
    """The span between :data:`START` and :data:`END` in ``text`` (exactly one pair)."""
    if text.count(START) != 1 or text.count(END) != 1:
        raise BenchError(f"{where}: needs exactly one {START} and one {END}")
    start, end = text.index(START) + len(START), text.index(END)
    if end < start:
        raise BenchError(f"{where}: {END} comes before {START}")
    return start, end


def with_tables(text: str, tables: str, where: str) -> str:
    """``text`` with its marked block replaced by ``tables``."""
    start, end = marked_block(text, where)
    return f"{text[:start]}\n{tables.rstrip()}\n{text[end:]}"


def check_table_files(root: Path) -> None:
    """``BenchError`` unless every file of :data:`TABLE_FILES` under ``root`` has its block."""
    for name in TABLE_FILES:
        path = root / name
        if not path.is_file():
            raise BenchError(f"{path}: not found (run --tables from the repository's root)")
        marked_block(path.read_text(), str(path))


def write_tables(benchmark: Path, root: Path) -> list[Path]:
    """Write the tables of ``benchmark`` into :data:`TABLE_FILES` under ``root``, and its
    own ``benchmark.md`` beside it anew (so a change of the tables' form reaches all
    three); every file is checked before any is written."""
    data = read_benchmark(benchmark)
    check_table_files(root)
    updates = {
        root / name: with_tables((root / name).read_text(), render(data), name)
        for name, render in TABLE_FILES.items()
    }
    updates[benchmark.with_name("benchmark.md")] = docs_tables(data, figures="")
    for path, text in updates.items():
        atomic_write_text(path, text)
    return list(updates)
