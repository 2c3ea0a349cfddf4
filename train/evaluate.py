"""Seeded evaluation of policies (baselines or trained) and its tables (Markdown, JSON, CSV).

Every policy is run on the same seeds ``seed, seed + 1, ...`` of the same task, so the
numbers side by side are paired comparisons.
"""

from __future__ import annotations

import csv
import io
import json
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from agents.base import EpisodeStats, Policy, run_episode
from agents.baselines import BASELINES, make_baseline
from agents.learned import LearnedPolicy, norm_from_vecnormalize
from rcdpr_env.envs.core import TransportCore
from train.checkpoints import atomic_write_text

METRICS = (
    ("episode_reward", "total_reward"),
    ("tension_balance_cost", "tension_balance_cost"),
    ("min_tension_margin", "min_tension_margin"),
    ("payload_pos_err", "mean_position_error"),
    ("formation_err", "mean_formation_error"),
    ("steps", "steps"),
)
"""(column name, EpisodeStats field) of the summary table."""


def resolve_policy(name: str, task: str) -> Policy:
    """A baseline by name, or a trained policy from a run folder or ``.zip``."""
    if name in BASELINES:
        return make_baseline(name, task)
    return LearnedPolicy.load(name)


def evaluate(
    policy: Policy,
    task: str,
    env_overrides: Mapping[str, Any],
    episodes: int,
    seed: int,
    record: bool = False,
    on_step: Callable[..., None] | None = None,
) -> list[EpisodeStats]:
    """Run ``episodes`` seeded episodes of ``policy`` on a fresh core of ``task``."""
    core = TransportCore(task, **dict(env_overrides))
    try:
        return [
            run_episode(
                core,
                policy,
                seed + k,
                record=record and k == 0,
                on_step=on_step if k == 0 else None,
            )
            for k in range(episodes)
        ]
    finally:
        core.close()


def summarize(stats: Sequence[EpisodeStats]) -> dict[str, Any]:
    """Mean and standard deviation of every metric, and termination counts by reason."""
    out: dict[str, Any] = {"episodes": len(stats)}
    for column, attr in METRICS:
        values = np.array([getattr(s, attr) for s in stats], dtype=float)
        out[f"{column}_mean"] = float(values.mean())
        out[f"{column}_std"] = float(values.std())
    out["terminations"] = dict(Counter(s.termination_reason or "time_limit" for s in stats))
    return out


def markdown_table(results: Mapping[str, Mapping[str, Any]]) -> str:
    """One row per policy: mean ± std of every metric, then termination counts."""
    header = "| policy | " + " | ".join(c for c, _ in METRICS) + " | terminations |"
    rule = "|---" * (len(METRICS) + 2) + "|"
    rows = []
    for name, s in results.items():
        cells = [f"{s[f'{c}_mean']:.4g} ± {s[f'{c}_std']:.2g}" for c, _ in METRICS]
        ends = ", ".join(f"{k}: {v}" for k, v in sorted(s["terminations"].items()))
        rows.append(f"| {name} | " + " | ".join(cells) + f" | {ends} |")
    return "\n".join([header, rule, *rows]) + "\n"


def write_results(
    results: Mapping[str, Mapping[str, Any]], out_dir: Path, meta: Mapping[str, Any]
) -> None:
    """``results.json``, ``results.csv`` and ``results.md`` in ``out_dir`` (atomically)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    atomic_write_text(
        out_dir / "results.json",
        json.dumps({"meta": dict(meta), "policies": results}, indent=2) + "\n",
    )
    buf = io.StringIO()
    columns = [f"{c}_{k}" for c, _ in METRICS for k in ("mean", "std")]
    writer = csv.writer(buf)
    writer.writerow(["policy", "episodes", *columns, "terminations"])
    for name, s in results.items():
        ends = ";".join(f"{k}={v}" for k, v in sorted(s["terminations"].items()))
        writer.writerow([name, s["episodes"], *(s[c] for c in columns), ends])
    atomic_write_text(out_dir / "results.csv", buf.getvalue())
    atomic_write_text(out_dir / "results.md", markdown_table(results))


def episode_timeseries(
    stats: EpisodeStats, core_t_min: float, core_t_max: float
) -> dict[str, np.ndarray]:
    """The recorded traces of an episode in the layout ``train.plots.plot_episode`` reads."""
    assert stats.tension_cmd is not None and stats.time is not None
    ts: dict[str, np.ndarray] = {
        "t": stats.time,
        "tension_cmd": stats.tension_cmd,
        "t_min": np.array(core_t_min),
        "t_max": np.array(core_t_max),
    }
    if stats.formation_radius is not None:
        ts["formation_radius"] = stats.formation_radius
    return ts


def evaluation_during_training(
    cfg: Any, run_dir: Path, venv: Any
) -> Callable[[Any], dict[str, dict[str, Any]]]:
    """A callable for :class:`train.callbacks.PeriodicEvaluation`: evaluates the live model
    (with the current normalisation) and, once, the configured baselines, on held-out
    seeds; every call rewrites ``run_dir/eval.json`` atomically."""
    from stable_baselines3.common.vec_env import VecNormalize

    baseline_results: dict[str, dict[str, Any]] = {}
    history: list[dict[str, Any]] = []

    def run(model: Any) -> dict[str, dict[str, Any]]:
        vecnorm = venv if isinstance(venv, VecNormalize) else None
        policy = LearnedPolicy(model, norm_from_vecnormalize(vecnorm), "ppo", cfg.task)
        results = {
            "ppo": summarize(evaluate(policy, cfg.task, cfg.env, cfg.eval_episodes, cfg.eval_seed))
        }
        if not baseline_results:
            for name in cfg.eval_baselines:
                baseline = resolve_policy(name, cfg.task)
                baseline_results[name] = summarize(
                    evaluate(baseline, cfg.task, cfg.env, cfg.eval_episodes, cfg.eval_seed)
                )
        results.update(baseline_results)
        history.append({"num_timesteps": int(model.num_timesteps), "policies": results})
        atomic_write_text(run_dir / "eval.json", json.dumps(history, indent=2) + "\n")
        return results

    return run


def _frame_recorder(frames: list[np.ndarray]) -> Callable[..., None]:
    """An ``on_step`` callback appending one rendered frame per env step (20 Hz)."""

    def record(core: TransportCore, actions: Any, outcome: Any) -> None:
        frame = core.render()
        if frame is not None:
            frames.append(frame)

    return record


def _unique_labels(names: Sequence[str]) -> list[str]:
    """Short labels (a run folder's name), made unique with ``-2``, ``-3`` ... suffixes."""
    labels: list[str] = []
    for name in names:
        base = name if name in BASELINES else Path(name).name
        label, k = base, 2
        while label in labels:
            label, k = f"{base}-{k}", k + 1
        labels.append(label)
    return labels


def run_evaluation(
    policies: Sequence[str],
    task: str,
    env_overrides: Mapping[str, Any],
    episodes: int,
    seed: int,
    out_dir: Path,
    video: bool | Sequence[str] = False,
) -> str:
    """``rcdpr-eval``: evaluate every policy, write tables and per-policy episode plots.

    ``video``: True renders the first episode of every policy to MP4, a sequence of
    policy labels only those (rendering costs about 0.1 s a frame).

    Trained policies are checked against the task's spaces before any episode runs, and
    a policy trained on another task is refused.
    """
    from train.plots import plot_episode

    resolved = [
        (label, resolve_policy(name, task))
        for label, name in zip(_unique_labels(policies), policies, strict=True)
    ]
    probe = TransportCore(task, **dict(env_overrides))
    for label, policy in resolved:
        if isinstance(policy, LearnedPolicy):
            if policy.task is not None and policy.task != task:
                raise ValueError(
                    f"policy {label} was trained on task {policy.task!r}, not {task!r}"
                )
            policy.check_spaces(probe.num_agents, probe.obs_dim)
    t_min, t_max = probe.system.tension.t_min, probe.system.tension.t_max
    probe.close()
    results: dict[str, dict[str, Any]] = {}
    for label, policy in resolved:
        frames: list[np.ndarray] = []
        filmed = video is True or (not isinstance(video, bool) and label in video)
        overrides = {**dict(env_overrides), **({"render_mode": "rgb_array"} if filmed else {})}
        stats = evaluate(
            policy,
            task,
            overrides,
            episodes,
            seed,
            record=True,
            on_step=_frame_recorder(frames) if filmed else None,
        )
        results[label] = summarize(stats)
        plot_episode(
            episode_timeseries(stats[0], t_min, t_max),
            out_dir / f"episode_{label}.png",
            f"{task}: {label}, seed {seed}",
        )
        if frames:
            from rcdpr_env.sim.render import write_video

            write_video(frames, out_dir / f"episode_{label}.mp4", fps=20.0)
    write_results(
        results,
        out_dir,
        {"task": task, "episodes": episodes, "seed": seed, "env_overrides": dict(env_overrides)},
    )
    return markdown_table(results)
