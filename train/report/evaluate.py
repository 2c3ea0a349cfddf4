"""Seeded evaluation of policies (baselines or trained) and its tables (Markdown, JSON, CSV).

Every policy is run on the same seeds ``seed, seed + 1, ...`` of the same task, so the
numbers side by side are paired comparisons. A trained policy runs in its training
configuration (the env overrides of its run's ``config.yaml``) with the caller's overrides
on top, and the baselines beside it run in that same configuration; an override that
changes a policy's training configuration is reported under the table.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from rcdpr_agents.base import EpisodeStats, Policy, run_episode
from rcdpr_agents.baselines import BASELINES, make_baseline
from rcdpr_agents.learned import (
    LearnedPolicy,
    PolicyLoadError,
    model_file,
    norm_from_vecnormalize,
)
from rcdpr_agents.oracle import ORACLE, oracle_for
from rcdpr_env.envs.core import TransportCore
from rcdpr_env.envs.tasks import ACTION_INTERFACE_KEYS, make_task_config
from rcdpr_train.checkpoints import atomic_write, atomic_write_text, save_obs_norm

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
    if name == ORACLE:
        return oracle_for(task)
    if not Path(name).exists():
        raise PolicyLoadError(
            f"{name}: neither a baseline ({', '.join(BASELINES)}), the privileged {ORACLE} "
            "nor a run folder or .zip"
        )
    return LearnedPolicy.load(name)


def _system_items(items: Any) -> dict[str, str]:
    """``["key=value", ...]`` by key, the last one of a key winning (at its position)."""
    out: dict[str, str] = {}
    for item in [items] if isinstance(items, str) else list(items or ()):
        key = str(item).split("=", 1)[0].strip()
        out.pop(key, None)
        out[key] = str(item)
    return out


def merge_overrides(base: Mapping[str, Any], top: Mapping[str, Any]) -> dict[str, Any]:
    """Env overrides ``top`` on top of ``base``: mappings merge key by key (as overrides
    merge onto a task's defaults), ``system_overrides`` entries by their key (so
    ``backend=python`` replaces ``backend=numba`` and keeps the others), the rest replaces."""
    out = dict(base)
    for key, value in top.items():
        if key == "system_overrides" and key in out:
            merged = _system_items(out[key])
            for sub, item in _system_items(value).items():
                merged.pop(sub, None)
                merged[sub] = item
            out[key] = list(merged.values())
        elif isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = merge_overrides(out[key], value)
        else:
            out[key] = value
    return out


def _flatten(data: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Dotted keys for nested mappings; ``system_overrides`` as ``system_overrides.KEY``."""
    out: dict[str, Any] = {}
    for key, value in data.items():
        name = f"{prefix}{key}"
        if name == "system_overrides":
            for sub, item in _system_items(value).items():
                out[f"{name}.{sub}"] = item.split("=", 1)[1].strip() if "=" in item else item
        elif isinstance(value, Mapping):
            out.update(_flatten(value, f"{name}."))
        else:
            out[name] = value
    return out


def config_differences(
    task: str, trained: Mapping[str, Any], evaluated: Mapping[str, Any]
) -> dict[str, dict[str, Any]]:
    """Settings of ``task`` that differ between two sets of env overrides, by dotted key:
    ``{"max_rate": {"evaluated": 0.5, "trained": 0.3}}`` (None: a system setting's default)."""
    a = _flatten(asdict(make_task_config(task, evaluated)))
    b = _flatten(asdict(make_task_config(task, trained)))
    return {
        key: {"evaluated": a.get(key), "trained": b.get(key)}
        for key in sorted(a.keys() | b.keys())
        if a.get(key) != b.get(key)
    }


def has_training_config(policy: Policy) -> bool:
    """A trained policy whose run config is known (a run folder, not a bare ``.zip``)."""
    return isinstance(policy, LearnedPolicy) and policy.task is not None


def evaluation_overrides(policy: Policy, env_overrides: Mapping[str, Any]) -> dict[str, Any]:
    """The env overrides ``policy`` runs with: a trained policy's own (its training
    configuration) with ``env_overrides`` on top; ``env_overrides`` for anything else."""
    if isinstance(policy, LearnedPolicy):
        return merge_overrides(policy.env_overrides, env_overrides)
    return dict(env_overrides)


def _reward(entry: Mapping[str, Any]) -> float:
    """The learned policy's mean episode reward in an ``eval.json`` entry (-inf if absent)."""
    value = entry.get("policies", {}).get("ppo", {}).get("episode_reward_mean")
    return float(value) if isinstance(value, (int, float)) else -math.inf


def may_be_best(entry: Mapping[str, Any], ratio: float | None, reference: float | None) -> bool:
    """Whether an ``eval.json`` entry may become ``best/``: always without a bar
    (``ratio`` None); with one, only if the learned policy's mean payload position error is
    at most ``ratio`` times ``reference``, the reference baseline's on the same tuning
    episodes (the run's own, not what an entry recorded before a resume)."""
    if ratio is None:
        return True
    try:
        ours = float(entry["policies"]["ppo"]["payload_pos_err_mean"])
    except (KeyError, TypeError, ValueError):
        return False
    return reference is not None and ours <= ratio * reference


def _reference_err(cfg: Any, baseline_results: Mapping[str, Mapping[str, Any]]) -> float | None:
    """The payload error the bar of ``best_payload_err_ratio`` multiplies: that of the first
    of ``eval_baselines`` (None without a bar)."""
    if cfg.best_payload_err_ratio is None:
        return None
    return float(baseline_results[cfg.eval_baselines[0]]["payload_pos_err_mean"])


def _save_best(
    run_dir: Path, model: Any, vecnorm: Any, step: int, reward: float, algo: str
) -> None:
    """``run_dir/best/``: the policy, its normalisation and the run config, then best.json."""
    best = run_dir / "best"
    atomic_write(best / model_file(algo), lambda p: model.save(p))
    save_obs_norm(best / "obs_norm.npz", vecnorm)
    config = run_dir / "config.yaml"
    if config.is_file():
        atomic_write_text(best / "config.yaml", config.read_text())
    record = {"num_timesteps": step, "episode_reward_mean": reward}
    atomic_write_text(best / "best.json", json.dumps(record, indent=2) + "\n")


def _previous_evaluations(path: Path) -> list[dict[str, Any]]:
    """The entries of an existing ``eval.json`` (none when absent or unreadable)."""
    try:
        entries = json.loads(path.read_text())
    except (OSError, ValueError):
        return []
    if not isinstance(entries, list):
        return []
    return [e for e in entries if isinstance(e, dict) and isinstance(e.get("num_timesteps"), int)]


def baseline_overrides(env_overrides: Mapping[str, Any]) -> dict[str, Any]:
    """A trained policy's env overrides without the action-interface keys: the task the
    baselines (which act through the default rate interface) are compared on."""
    return {k: v for k, v in env_overrides.items() if k not in ACTION_INTERFACE_KEYS}


def evaluate(
    policy: Policy,
    task: str,
    env_overrides: Mapping[str, Any],
    episodes: int,
    seed: int,
    record: bool = False,
    on_step: Callable[..., None] | None = None,
    on_episode: Callable[[EpisodeStats], None] | None = None,
) -> list[EpisodeStats]:
    """Run ``episodes`` seeded episodes of ``policy`` on a fresh core of ``task``.

    A trained policy runs with its recorded ``env_overrides`` and ``env_overrides`` on top
    (:func:`evaluation_overrides`), so that it sees the env it was trained on.
    ``on_episode(stats)`` is called after each episode (progress bars, stop requests).
    """
    core = TransportCore(task, **evaluation_overrides(policy, env_overrides))
    stats: list[EpisodeStats] = []
    try:
        for k in range(episodes):
            first = k == 0
            stats.append(
                run_episode(
                    core,
                    policy,
                    seed + k,
                    record=record and first,
                    on_step=on_step if first else None,
                )
            )
            if on_episode is not None:
                on_episode(stats[-1])
        return stats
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
    """One row per policy: mean ± std of every metric, then termination counts; the
    privileged oracle is marked (an upper reference, not a competitor)."""
    header = "| policy | " + " | ".join(c for c, _ in METRICS) + " | terminations |"
    rule = "|---" * (len(METRICS) + 2) + "|"
    rows = []
    for name, s in results.items():
        cells = [f"{s[f'{c}_mean']:.4g} ± {s[f'{c}_std']:.2g}" for c, _ in METRICS]
        ends = ", ".join(f"{k}: {v}" for k, v in sorted(s["terminations"].items()))
        label = f"{name} (privileged)" if name == ORACLE else name
        rows.append(f"| {label} | " + " | ".join(cells) + f" | {ends} |")
    return "\n".join([header, rule, *rows]) + "\n"


def _value(value: Any) -> str:
    """A setting as it reads in a note: strings bare, None as ``default``, else JSON."""
    if value is None:
        return "default"
    return value if isinstance(value, str) else json.dumps(value)


def overrides_note(
    overrides: Mapping[str, Mapping[str, Any]],
    differences: Mapping[str, Mapping[str, Mapping[str, Any]]],
    unknown: Sequence[str] = (),
) -> str:
    """One line under the table: the env overrides every policy was evaluated with, and
    for a trained policy the settings that differ from its training configuration.

    ``overrides``: label -> effective overrides; ``differences``: label ->
    :func:`config_differences` for the policies with a known training configuration;
    ``unknown``: trained policies without one (bare ``.zip``). Empty when there is
    nothing to say (no overrides, nothing unknown).
    """
    if not any(overrides.values()) and not any(differences.values()) and not unknown:
        return ""
    groups: dict[str, list[str]] = {}
    for label, given in overrides.items():
        flat = _flatten(given)
        text = ", ".join(f"{k}={_value(v)}" for k, v in flat.items()) or "none"
        changed = differences.get(label)
        if changed:
            text += (
                " (differs from training: "
                + "; ".join(
                    f"evaluated at {k}={_value(d['evaluated'])}, trained at {_value(d['trained'])}"
                    for k, d in changed.items()
                )
                + ")"
            )
        elif label in differences:
            text += " (as trained)"
        elif label in unknown:
            text += " (training configuration unknown)"
        groups.setdefault(text, []).append(label)
    return (
        "Env overrides per policy: "
        + ". ".join(f"{', '.join(labels)}: {text}" for text, labels in groups.items())
        + ".\n"
    )


def write_results(
    results: Mapping[str, Mapping[str, Any]],
    out_dir: Path,
    meta: Mapping[str, Any],
    note: str = "",
) -> None:
    """``results.json``, ``results.csv`` and ``results.md`` in ``out_dir`` (atomically);
    ``note`` goes under the Markdown table."""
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
    atomic_write_text(out_dir / "results.md", _with_note(markdown_table(results), note))


def write_episodes(
    episodes: Mapping[str, Sequence[EpisodeStats]], seed: int, out_dir: Path
) -> None:
    """``episodes.csv``: one row per policy and episode (its seed, every metric, how it
    ended), for paired comparisons across policies on the same seeds."""
    buf = io.StringIO()
    writer = csv.writer(buf)
    writer.writerow(["policy", "seed", *(c for c, _ in METRICS), "termination"])
    for name, stats in episodes.items():
        for k, s in enumerate(stats):
            values = [getattr(s, attr) for _, attr in METRICS]
            writer.writerow([name, seed + k, *values, s.termination_reason or "time_limit"])
    atomic_write_text(out_dir / "episodes.csv", buf.getvalue())


def _with_note(table: str, note: str) -> str:
    """The table, then a blank line and the note (so Markdown keeps it out of the table)."""
    return f"{table}\n{note}" if note else table


def episode_timeseries(
    stats: EpisodeStats, core_t_min: float, core_t_max: float
) -> dict[str, np.ndarray]:
    """The recorded traces of an episode in the layout
    ``rcdpr_train.report.plots.plot_episode`` reads."""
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
    """A callable for :class:`rcdpr_train.engines.callbacks.PeriodicEvaluation`: evaluates
    the live model (with the current normalisation) and, once, the configured baselines, on
    held-out seeds; every call rewrites ``run_dir/eval.json`` atomically. A resumed run keeps the
    evaluations of the steps before its checkpoint (later ones belong to the lost part).

    The policy with the highest mean episode reward so far on these (tuning) seeds, among
    those :func:`may_be_best` admits, is kept in ``run_dir/best/`` (``model.zip``,
    ``obs_norm.npz``, ``config.yaml``, ``best.json``), a run folder of its own for
    ``rcdpr-eval --policy RUN/best``: training can lose what it learned (a policy that
    passed the gap window, then stopped passing it), and choosing by the tuning seeds
    leaves the evaluation seeds untouched."""
    from stable_baselines3.common.vec_env import VecNormalize

    baseline_results: dict[str, dict[str, Any]] = {}
    history = _previous_evaluations(run_dir / "eval.json")

    def run(model: Any) -> dict[str, dict[str, Any]]:
        vecnorm = venv if isinstance(venv, VecNormalize) else None
        norm = norm_from_vecnormalize(vecnorm)
        policy = LearnedPolicy(model, norm, "ppo", cfg.task, residual=cfg.residual)
        results = {
            "ppo": summarize(evaluate(policy, cfg.task, cfg.env, cfg.eval_episodes, cfg.eval_seed))
        }
        if not baseline_results:
            task_only = baseline_overrides(cfg.env)
            for name in cfg.eval_baselines:
                baseline = resolve_policy(name, cfg.task)
                baseline_results[name] = summarize(
                    evaluate(baseline, cfg.task, task_only, cfg.eval_episodes, cfg.eval_seed)
                )
        results.update(baseline_results)
        step = int(model.num_timesteps)
        history[:] = [entry for entry in history if entry["num_timesteps"] < step]
        ratio, reference = cfg.best_payload_err_ratio, _reference_err(cfg, baseline_results)
        eligible = [entry for entry in history if may_be_best(entry, ratio, reference)]
        best = max((_reward(entry) for entry in eligible), default=-math.inf)
        history.append({"num_timesteps": step, "policies": results})
        if may_be_best(history[-1], ratio, reference) and _reward(history[-1]) > best:
            _save_best(run_dir, model, vecnorm, step, _reward(history[-1]), cfg.algo)
        atomic_write_text(run_dir / "eval.json", json.dumps(history, indent=2) + "\n")
        return results

    return run


def episode_bar(total: int, desc: str, enabled: bool) -> Any:
    """A tqdm bar over ``total`` episodes on stderr (a silent one when not ``enabled``)."""
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="episode", disable=not enabled, dynamic_ncols=True)


def _frame_recorder(frames: list[np.ndarray]) -> Callable[..., None]:
    """An ``on_step`` callback appending one rendered frame per env step (20 Hz)."""

    def record(core: TransportCore, actions: Any, outcome: Any) -> None:
        frame = core.render()
        if frame is not None:
            frames.append(frame)

    return record


def _unique_labels(names: Sequence[str]) -> list[str]:
    """Short labels (a run folder's name), made unique with ``-2``, ``-3`` ... suffixes, also
    when case is ignored: each names its policy's files (``episode_LABEL.png``, ``.mp4``),
    which labels differing only in case would share on a case-insensitive file system."""
    labels: list[str] = []
    taken: set[str] = set()
    for name in names:
        base = name if name in (*BASELINES, ORACLE) else Path(name).name
        label, k = base, 2
        while label.casefold() in taken:
            label, k = f"{base}-{k}", k + 1
        labels.append(label)
        taken.add(label.casefold())
    return labels


def evaluation_plan(
    policies: Sequence[tuple[str, Policy]], task: str, env_overrides: Mapping[str, Any]
) -> dict[str, dict[str, Any]]:
    """Label -> the env overrides each policy is evaluated with.

    A trained policy with a run config gets its training overrides with ``env_overrides``
    on top; everything else (baselines, bare ``.zip``) the configuration those share, so
    the comparison stays paired, or ``env_overrides`` when there is no trained policy.
    The action-interface keys (:data:`~rcdpr_env.envs.tasks.ACTION_INTERFACE_KEYS`, e.g.
    ``action_mode``) change how a policy's output is read, not the task: trained policies
    may differ in them, and the baselines keep the default rate interface.
    Raises ValueError when trained policies would run in different configurations.
    """
    own = {
        label: evaluation_overrides(p, env_overrides)
        for label, p in policies
        if has_training_config(p)
    }
    shared = dict(env_overrides)
    if own:
        flat = {label: _flatten(asdict(make_task_config(task, o))) for label, o in own.items()}
        keys = sorted(set().union(*flat.values()))

        def values(key: str) -> set[str]:
            return {json.dumps(f.get(key), sort_keys=True, default=str) for f in flat.values()}

        differ = [k for k in keys if k not in ACTION_INTERFACE_KEYS and len(values(k)) > 1]
        if differ:
            details = "; ".join(
                f"{key}: " + ", ".join(f"{label}={_value(f.get(key))}" for label, f in flat.items())
                for key in differ
            )
            raise ValueError(
                "the trained policies would be evaluated in different env configurations, "
                f"as their training overrides differ ({details}): evaluate them in separate "
                "calls, or set the differing keys explicitly (rcdpr-eval -e KEY=VALUE)"
            )
        # Baselines act through the default action interface (rotation rates): the
        # policy interface keys are not part of the task they are compared on.
        shared = baseline_overrides(next(iter(own.values())))
    return {label: dict(own.get(label, shared)) for label, _ in policies}


def run_evaluation(
    policies: Sequence[str],
    task: str,
    env_overrides: Mapping[str, Any],
    episodes: int,
    seed: int,
    out_dir: Path,
    video: bool | Sequence[str] = False,
    progress: bool = False,
) -> str:
    """``rcdpr-eval``: evaluate every policy, write tables (``results.*``, the summaries;
    ``episodes.csv``, every episode) and per-policy episode plots; with ``progress``, a
    bar over the episodes on stderr.

    ``video``: True renders the first episode of every policy to MP4, a sequence of
    policy labels only those (rendering costs about 0.1 s a frame).

    Trained policies run in their training configuration with ``env_overrides`` on top,
    the baselines in the same one (:func:`evaluation_plan`); the returned table (and
    ``results.md``) ends with a note of each policy's overrides and of every setting that
    differs from a policy's training configuration, ``results.json``'s meta records them.
    Trained policies are checked against the task's spaces before any episode runs, and
    a policy trained on another task is refused.
    """
    from rcdpr_train.report.plots import plot_episode

    resolved = [
        (label, resolve_policy(name, task))
        for label, name in zip(_unique_labels(policies), policies, strict=True)
    ]
    for label, policy in resolved:
        if isinstance(policy, LearnedPolicy) and policy.task is not None and policy.task != task:
            raise ValueError(f"policy {label} was trained on task {policy.task!r}, not {task!r}")
    plan = evaluation_plan(resolved, task, env_overrides)
    differences = {
        label: config_differences(task, policy.env_overrides, plan[label])
        for label, policy in resolved
        if isinstance(policy, LearnedPolicy) and has_training_config(policy)
    }
    unknown = [
        label
        for label, policy in resolved
        if isinstance(policy, LearnedPolicy) and not has_training_config(policy)
    ]
    bounds: dict[str, tuple[float, float]] = {}
    probes: dict[str, tuple[int, int, float, float]] = {}  # one core per configuration
    for label, policy in resolved:
        key = json.dumps(plan[label], sort_keys=True, default=str)
        if key not in probes:
            probe = TransportCore(task, **plan[label])
            tension = probe.system.tension
            probes[key] = (probe.num_agents, probe.obs_dim, tension.t_min, tension.t_max)
            probe.close()
        num_agents, obs_dim, t_min, t_max = probes[key]
        if isinstance(policy, LearnedPolicy):
            policy.check_spaces(num_agents, obs_dim)
        bounds[label] = (t_min, t_max)
    results: dict[str, dict[str, Any]] = {}
    per_episode: dict[str, list[EpisodeStats]] = {}
    bar = episode_bar(len(resolved) * episodes, f"rcdpr-eval {task}", progress)
    for label, policy in resolved:
        bar.set_postfix_str(label)
        frames: list[np.ndarray] = []
        filmed = video is True or (not isinstance(video, bool) and label in video)
        # evaluate() puts a trained policy's own overrides under these: give it the
        # caller's, anything else the planned configuration (the same result, see plan).
        given = dict(env_overrides) if has_training_config(policy) else plan[label]
        overrides = {**given, **({"render_mode": "rgb_array"} if filmed else {})}
        stats = evaluate(
            policy,
            task,
            overrides,
            episodes,
            seed,
            record=True,
            on_step=_frame_recorder(frames) if filmed else None,
            on_episode=lambda _: bar.update(),
        )
        results[label] = summarize(stats)
        per_episode[label] = stats
        plot_episode(
            episode_timeseries(stats[0], *bounds[label]),
            out_dir / f"episode_{label}.png",
            f"{task}: {label}, seed {seed}",
        )
        if frames:
            from rcdpr_env.sim.render import write_video

            write_video(frames, out_dir / f"episode_{label}.mp4", fps=20.0)
    bar.close()
    note = overrides_note(plan, differences, unknown)
    meta = {
        "task": task,
        "episodes": episodes,
        "seed": seed,
        "env_overrides": dict(env_overrides),
        "policy_env_overrides": plan,
        "env_differences": differences,
    }
    write_results(results, out_dir, meta, note)
    write_episodes(per_episode, seed, out_dir)
    return _with_note(markdown_table(results), note)
