"""The documentation's generated parts, built from the code that defines them.

* At build time (the Sphinx extension, :func:`setup`): a page per registered task
  (``docs/tasks/NAME.md``: its env card tables, its merged settings, its terminations, its
  baselines, its clip) and the env card (``docs/env-card.md``, the docstring of
  :class:`rcdpr_env.envs.gym_env.CableTransportEnv`). Both are git-ignored.
* On request (``python docs/_ext/rcdpr_docs.py blocks``, ``make docs-blocks``): the
  blocks between ``<!-- NAME:start -->`` and ``<!-- NAME:end -->`` in README.md and
  docs/*.md (the task table, the benchmark results), committed; a test fails while one
  is stale.
* ``python docs/_ext/rcdpr_docs.py results`` (``make docs-results``): the ``rcdpr-eval``
  runs behind the held-out results, into ``docs/results/TASK.json``; ``results --robust``
  those of the robust-transport tasks, with the privileged shape oracle, into
  ``docs/results/robust/TASK.json``.
"""

from __future__ import annotations

import argparse
import csv
import inspect
import json
import re
import shutil
import sys
import tempfile
import textwrap
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"
RESULTS_DIR = DOCS / "results"
MEDIA_DIR = DOCS / "media"

EVAL_EPISODES, EVAL_SEED = 5, 1000
"""The held-out evaluation of the results: seeds 1000-1004, never used in training or
tuning (``docs/learning.md``)."""

ROBUST_DIR = RESULTS_DIR / "robust"
MARGIN_DIR = RESULTS_DIR / "formation_margin"
"""``rcdpr-eval`` of ``formation`` at each ``goal.target_tension_margin`` measured."""
ROBUST_TASKS = ("unknown_load", "drone_fault", "gusts")
ROBUST_EPISODES, ROBUST_SEED = 20, 6000
"""The robust-transport tasks' evaluation: 20 episodes on seeds 6000-6019, never used in
training, tuning or choosing the ranges (those were chosen on study seeds 30000 and up;
``docs/learning.md`` says why 5000-5019, the first evaluation, no longer count)."""

SHIPPED: dict[str, tuple[str, ...]] = {
    "balance": ("policies/balance_shared", "policies/balance_mappo"),
    "gap": ("policies/gap_mappo",),
    "formation": (
        "policies/formation_shared",
        "policies/formation_mappo",
        "policies/formation_ars",
        "policies/formation_mappo_radius",
        "policies/formation_ars_mappo",
        "policies/formation_ars_radius",
        "policies/formation_ars_gentle",
    ),
}
"""The trained policies evaluated beside every baseline of each task, the shipped one last
(``docs/policies.md`` says how each was made)."""

RESULT_COLUMNS = (
    ("episode reward", "episode_reward", 1.0, "{:.1f}", True),
    ("tension-balance cost", "tension_balance_cost", 1.0, "{:.3f}", True),
    ("formation err (m)", "formation_err", 1.0, "{:.4f}", True),
    ("min tension margin (N)", "min_tension_margin", 1.0, "{:.2f}", False),
    ("payload pos err (mm)", "payload_pos_err", 1e3, "{:.2f}", False),
    ("steps", "steps", 1.0, "{:.0f}", True),
)
"""Columns of a results table: header, ``results.json`` metric, its scale, format (of the
mean and of the standard deviation), whether the standard deviation is shown (where it
does not round to 0)."""


# ---------------------------------------------------------------------------- helpers
def markdown_table(header: Sequence[str], rows: Iterable[Sequence[str]]) -> str:
    """A Markdown table (a ``|`` in a cell escaped, unless it is already)."""

    def line(cells: Sequence[str]) -> str:
        return "| " + " | ".join(re.sub(r"(?<!\\)\|", r"\\|", str(c)) for c in cells) + " |"

    return "\n".join([line(header), "|" + "---|" * len(header), *(line(r) for r in rows)])


def roles_to_myst(text: str) -> str:
    """reST roles (``:class:`x```) as MyST's (``{class}`x```), for reST docstrings shown
    on a Markdown page."""
    return re.sub(r":(py:)?(class|func|mod|meth|data|attr|obj|exc):`", r"{\2}`", text)


def yaml_value(value: Any) -> str:
    """A setting as it reads in a table: JSON-like, ``[low, high]`` pairs as they are."""
    return "null" if value is None else json.dumps(value, ensure_ascii=False)


def flatten(settings: Mapping[str, Any], prefix: str = "") -> list[tuple[str, Any]]:
    """``(dotted key, value)`` of nested settings, in their order; empty mappings kept."""
    out: list[tuple[str, Any]] = []
    for key, value in settings.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping) and value:
            out.extend(flatten(value, f"{name}."))
        else:
            out.append((name, value))
    return out


def doc_summary(obj: object) -> str:
    """The first paragraph of an object's docstring, on one line."""
    doc = inspect.cleandoc(getattr(obj, "__doc__", None) or "")
    return " ".join(doc.split("\n\n")[0].split())


# ---------------------------------------------------------------------------- task pages
def scene_summary(scene: type) -> str:
    """A scene's ``summary`` as a sentence (its docstring's first paragraph if it has
    none)."""
    text = str(getattr(scene, "summary", "") or doc_summary(scene)).strip()
    return text[:1].upper() + text[1:]


def shipped_for(task: str) -> tuple[str, ...]:
    """The shipped policies trained on ``task`` (``policies/*/config.yaml``)."""
    import yaml

    names = []
    for config in sorted((ROOT / "policies").glob("*/config.yaml")):
        train = (yaml.safe_load(config.read_text()) or {}).get("train", {})
        if train.get("task") == task:
            names.append(config.parent.name)
    return tuple(names)


def clip_for(task: str) -> tuple[str, str] | None:
    """``(file name, caption)`` of the task's clip in ``docs/media``, if made."""
    gif, about = MEDIA_DIR / f"{task}.gif", MEDIA_DIR / f"{task}.json"
    if not gif.is_file() or not about.is_file():
        return None
    return gif.name, json.loads(about.read_text())["caption"]


def task_page(task: str) -> str:
    """The Markdown page of a registered task, from its scene, settings and baselines."""
    import gymnasium

    import rcdpr_env
    from rcdpr_agents.baselines import baselines_for, make_baseline
    from rcdpr_env.envs.card import observation_table, reward_table, termination_table
    from rcdpr_env.envs.scenes import task_spec
    from rcdpr_env.envs.tasks import default_task_dict

    spec = task_spec(task)
    scene = spec.scene
    settings = default_task_dict(task)
    env = gymnasium.make(rcdpr_env.ENV_ID, task=task)
    try:
        core = env.unwrapped.core  # type: ignore[attr-defined]
        m, obs_dim, step_dt = core.num_agents, core.obs_dim, core.step_dt
        action_space, observation_space = env.action_space, env.observation_space
    finally:
        env.close()
    weights = settings.get("reward_weights", {})
    own = spec.config.read_text().strip()
    try:
        shown = spec.config.relative_to(ROOT / "configs")
        config_name = f"configs/{shown}"
    except ValueError:
        config_name = spec.config.name
    module = sys.modules[scene.__module__]

    parts = [
        f"# `{task}`",
        "",
        scene_summary(scene),
        "",
    ]
    clip = clip_for(task)
    if clip is not None:
        parts += [f"![{task}: {clip[1]}](../media/{clip[0]})", "", f"*{clip[1]}*", ""]
    else:
        parts += ["(No clip yet: `make docs-media` renders one.)", ""]
    parts += [
        "```python",
        "import gymnasium",
        "import rcdpr_env",
        "",
        f'env = gymnasium.make("{rcdpr_env.ENV_ID}", task="{task}")',
        f'par = rcdpr_env.parallel_env(task="{task}")  # one agent per drone',
        "```",
        "",
        markdown_table(
            ("", "default"),
            [
                ("team", f"{m} drones (`num_drones`)"),
                ("Gymnasium action space", f"`{action_space}`"),
                ("Gymnasium observation space", f"`{observation_space}`"),
                ("PettingZoo agents", f"`drone_0` … `drone_{m - 1}`, `Box(-1, 1, (2,))` each"),
                ("per-agent observation", f"{obs_dim} entries"),
                ("env step", f"{step_dt:g} s; {rcdpr_env.MAX_EPISODE_STEPS} steps per episode"),
            ],
        ),
        "",
        "## The scene",
        "",
        f"`{scene.__module__}` ({{class}}`{scene.__module__}.{scene.__name__}`):",
        "",
        "```{eval-rst}",
        inspect.cleandoc(module.__doc__ or ""),
        "```",
        "",
        "## Settings",
        "",
        f"Its own file, `{config_name}`, over "
        + (
            f"the settings of the task it extends, `{own_extends(own)}`:"
            if own_extends(own)
            else "`configs/tasks/defaults.yaml`, the defaults every task shares:"
        ),
        "",
        "```yaml",
        own,
        "```",
        "",
        "All of its settings, merged ({func}`rcdpr_env.envs.tasks.default_task_dict`); each is "
        "a keyword of `gymnasium.make` / `rcdpr_env.parallel_env` (nested ones as mappings). "
        "A `[low, high]` pair in `reference`, `goal` or `disturbance` is drawn per episode, "
        "a number is fixed:",
        "",
        markdown_table(
            ("setting", "value"), [(f"`{k}`", f"`{yaml_value(v)}`") for k, v in flatten(settings)]
        ),
        "",
        "## Observation",
        "",
        "Each drone's row (the Gymnasium observation is the rows of every drone, drone 0 "
        "first; `k` = `neighbours`):",
        "",
        textwrap.dedent(observation_table()),
        "",
        f"The goal entries of `{task}`: {roles_to_myst(doc_summary(scene.goal_vector))}",
        "",
        "## Reward",
        "",
        'A weighted sum of the terms below; `info["reward_<term>"]` is each weighted '
        "term. This task's weights:",
        "",
        markdown_table(
            ("term", "weight", "unweighted value (per env step)"),
            _reward_rows(textwrap.dedent(reward_table()), weights),
        ),
        "",
        "## Terminations",
        "",
        "An episode ends early (`terminated`) for the first of these; "
        '`info["termination_code"]` is its row (1–7), and it is truncated after '
        f"{rcdpr_env.MAX_EPISODE_STEPS} steps otherwise.",
        "",
        textwrap.dedent(termination_table()),
        "",
        "This task's thresholds (`termination`):",
        "",
        markdown_table(
            ("setting", "value"),
            [(f"`{k}`", f"`{yaml_value(v)}`") for k, v in settings["termination"].items()],
        ),
        "",
        "## Baselines",
        "",
        f"What runs on `{task}` ({{func}}`rcdpr_agents.baselines.baselines_for`), with the "
        "options this task gives it (its scene's `baseline_options`):",
        "",
        markdown_table(
            ("baseline", "class", "options on this task", "what it does"),
            _baseline_rows(task, baselines_for(task), make_baseline, scene.baseline_options),
        ),
        "",
    ]
    shipped = shipped_for(task)
    robust = task in ROBUST_TASKS
    scores = (
        f"[the research log](../learning.md#{task})"
        if robust
        else "[Held-out results](../results.md)"
    )
    parts += ["## Trained policies", ""]
    if shipped:
        parts += [
            "Shipped in `policies/` (how each was made: [Shipped policies](../policies.md); "
            f"how they score: {scores}): " + ", ".join(f"`{name}`" for name in shipped) + ".",
            "",
        ]
    else:
        parts += ["None shipped yet ([docs/learning.md](../learning.md) has what was tried).", ""]
    seed, episodes = (ROBUST_SEED, ROBUST_EPISODES) if robust else (EVAL_SEED, EVAL_EPISODES)
    policies = [*baselines_for(task), *(f"policies/{name}" for name in shipped)]
    parts += [
        "```sh",
        f".venv/bin/rcdpr-eval --task {task} --episodes {episodes} --seed {seed} "
        + " ".join(f"--policy {name}" for name in policies),
        "```",
        "",
    ]
    return "\n".join(parts)


def own_extends(text: str) -> str | None:
    """The task a task YAML extends (``extends: NAME``), if any."""
    import yaml

    data = yaml.safe_load(text) or {}
    section = data.get("task", data) if isinstance(data, Mapping) else {}
    base = section.get("extends") if isinstance(section, Mapping) else None
    return str(base) if base else None


def _reward_rows(table: str, weights: Mapping[str, float]) -> list[tuple[str, str, str]]:
    rows = []
    for line in table.splitlines()[2:]:
        term, value = (cell.strip() for cell in line.strip().strip("|").split("|", 1))
        rows.append((f"`{term}`", f"{weights.get(term, 0.0):g}", value))
    return rows


def _baseline_rows(
    task: str,
    names: Sequence[str],
    make: Callable[[str, str], object],
    options: Mapping[str, Any],
) -> list[tuple[str, str, str, str]]:
    rows = []
    for name in names:
        cls = type(make(name, task))
        given = options.get(name)
        rows.append(
            (
                f"`{name}`",
                f"{{class}}`~{cls.__module__}.{cls.__qualname__}`",
                f"`{json.dumps(given)}`" if given else "defaults",
                roles_to_myst(doc_summary(cls)),
            )
        )
    return rows


def tasks_index() -> str:
    """``docs/tasks/index.md``: the task table and a toctree of the task pages."""
    from rcdpr_env.envs.scenes import task_names

    return "\n".join(
        [
            "# Tasks",
            "",
            "Every task registered in {mod}`rcdpr_env.envs.scenes`, each page generated from "
            "its code when the site is built (its scene, its settings file, the env card's "
            "tables, its baselines). A task of your own: "
            "[Add a task of your own](../tutorials/custom_task.md).",
            "",
            task_table(lambda name: f"{name}.md"),
            "",
            "```{toctree}",
            ":hidden:",
            "",
            *task_names(),
            "```",
            "",
        ]
    )


def task_table(link: Callable[[str], str]) -> str:
    """One row per registered task: its name (linked to ``link(name)``), its summary, its
    baselines."""
    from rcdpr_agents.baselines import baselines_for
    from rcdpr_env.envs.scenes import task_names, task_spec

    rows = []
    for name in task_names():
        rows.append(
            (
                f"[`{name}`]({link(name)})",
                scene_summary(task_spec(name).scene),
                ", ".join(f"`{b}`" for b in baselines_for(name)),
            )
        )
    return markdown_table(("task", "what the team does", "baselines"), rows)


ENV_CARDS = {
    "env-card": ("rcdpr_env.envs.gym_env", "CableTransportEnv", "Gymnasium"),
    "env-card-pettingzoo": (
        "rcdpr_env.envs.parallel_env",
        "CableTransportParallelEnv",
        "PettingZoo",
    ),
}
"""Page name -> (module, class, face) of each env card: the docstrings of the two faces."""


def env_card_page(page: str) -> str:
    """``docs/PAGE.md``: an env card, the docstring of its face's class, tables filled."""
    import importlib

    from rcdpr_env import ENV_ID

    module, name, face = ENV_CARDS[page]
    card = inspect.cleandoc(getattr(importlib.import_module(module), name).__doc__ or "")
    card = card.replace("## Version History", "## Version history ([in full](versions.md))")
    other = [f"[{f}]({p}.md)" for p, (_, _, f) in ENV_CARDS.items() if p != page]
    return "\n".join(
        [
            f"# Env card: `{ENV_ID}`, {face}",
            "",
            f"The docstring of {{class}}`{module}.{name}`, its tables built from the code "
            f"({{mod}}`rcdpr_env.envs.card`). The other face: {', '.join(other)}.",
            "",
            roles_to_myst(card),
            "",
        ]
    )


def write_pages(docs: Path = DOCS) -> list[Path]:
    """Write the generated pages (the env card, the task pages) under ``docs``; only
    files whose text changed are written, so that Sphinx rebuilds only those."""
    from rcdpr_env.envs.scenes import task_names

    pages = {docs / f"{page}.md": env_card_page(page) for page in ENV_CARDS}
    pages[docs / "tasks" / "index.md"] = tasks_index()
    for name in task_names():
        pages[docs / "tasks" / f"{name}.md"] = task_page(name)
    folder = docs / "tasks"
    folder.mkdir(exist_ok=True)
    for stale in set(folder.glob("*.md")) - set(pages):
        stale.unlink()  # a task no longer registered
    for path, text in pages.items():
        if not path.is_file() or path.read_text() != text:
            path.write_text(text)
    return list(pages)


# ---------------------------------------------------------------------------- results
ROBUST_SHIPPED: dict[str, tuple[str, ...]] = {
    "unknown_load": ("policies/unknown_load_mappo",),
    "gusts": ("policies/gusts_mappo",),
}
"""The shipped policies of the robust-transport tasks, evaluated beside their baselines."""


def run_results(tasks: Sequence[str], robust: bool = False) -> None:
    """``rcdpr-eval`` of every baseline and the shipped policies of each task (with
    ``robust``, the shape oracle too, on the robust-transport seeds); ``results.json`` of
    each into ``docs/results/TASK.json`` (``docs/results/robust/TASK.json``)."""
    from rcdpr_agents.baselines import baselines_for
    from rcdpr_agents.oracle import ORACLE
    from rcdpr_train.cli import eval_main

    folder, seed, episodes = (
        (ROBUST_DIR, ROBUST_SEED, ROBUST_EPISODES)
        if robust
        else (RESULTS_DIR, EVAL_SEED, EVAL_EPISODES)
    )
    folder.mkdir(parents=True, exist_ok=True)
    for task in tasks:
        shipped = (ROBUST_SHIPPED if robust else SHIPPED).get(task, ())
        policies = [*baselines_for(task), *shipped, *([ORACLE] if robust else [])]
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / task
            args = [f"--policy={p}" for p in policies]
            args += ["--task", task, "--episodes", str(episodes), "--seed", str(seed)]
            if eval_main([*args, "--out", str(out), "--no-progress"]) != 0:
                raise SystemExit(f"rcdpr-eval failed on {task}")
            results = json.loads((out / "results.json").read_text())
            results["meta"]["command"] = "rcdpr-eval " + " ".join(args)
            (folder / f"{task}.json").write_text(json.dumps(results, indent=2) + "\n")
            shutil.copy(out / "episodes.csv", folder / f"{task}.episodes.csv")


def result_tasks() -> list[str]:
    """The tasks with committed results, in the registry's order."""
    from rcdpr_env.envs.scenes import task_names

    return [t for t in task_names() if (RESULTS_DIR / f"{t}.json").is_file()]


def _cell(stats: Mapping[str, Any], metric: str, scale: float, fmt: str, std: bool) -> str:
    text = fmt.format(scale * stats[f"{metric}_mean"])
    spread = fmt.format(scale * stats[f"{metric}_std"])
    return f"{text} ± {spread}" if std and float(spread) > 0 else text


def results_table(task: str, best: bool = True) -> str:
    """The results of ``task`` (``docs/results/TASK.json``): one row per policy, the best
    episode reward in bold, the shipped policy marked."""
    data = json.loads((RESULTS_DIR / f"{task}.json").read_text())
    policies: Mapping[str, Mapping[str, Any]] = data["policies"]
    top = max(policies, key=lambda p: policies[p]["episode_reward_mean"])
    shipped = shipped_policy(task)
    columns = [c for c in RESULT_COLUMNS if f"{c[1]}_mean" in policies[top]]
    rows = []
    for name, stats in policies.items():
        cells = [_cell(stats, *column[1:]) for column in columns]
        ends = ", ".join(f"{k}: {v}" for k, v in sorted(stats["terminations"].items()))
        label = f"`{name}`" + (" (shipped)" if name == shipped else "")
        if best and name == top:
            label, cells[0] = f"**{label}**", f"**{cells[0]}**"
        rows.append((label, *cells, ends))
    return markdown_table(("policy", *(c[0] for c in columns), "terminations"), rows)


def headline_rows() -> list[tuple[str, str, str, str]]:
    """Per task with results: its shipped policy (the last of :data:`SHIPPED`), its episode
    reward and the best baseline's."""
    from rcdpr_agents.baselines import BASELINES

    rows = []
    for task in result_tasks():
        policies = json.loads((RESULTS_DIR / f"{task}.json").read_text())["policies"]
        reward = {name: stats["episode_reward_mean"] for name, stats in policies.items()}
        shipped = shipped_policy(task)
        baseline = max((n for n in reward if n in BASELINES), key=reward.__getitem__)
        rows.append(
            (
                f"`{task}`",
                f"`{shipped}`" if shipped else "none",
                f"{reward[shipped]:.1f}" if shipped else "",
                f"{reward[baseline]:.1f} (`{baseline}`)",
            )
        )
    return rows


def results_block(headline: bool) -> str:
    """The results block: the headline table (README) or every task's table (the held-out
    results page), from the committed results files."""
    seeds = f"{EVAL_SEED}–{EVAL_SEED + EVAL_EPISODES - 1}"
    if headline:
        return "\n".join(
            [
                f"Mean episode reward on the held-out seeds {seeds} (`rcdpr-eval`, "
                f"{EVAL_EPISODES} episodes; every policy and metric: [Held-out "
                "results](docs/results.md)):",
                "",
                markdown_table(
                    ("task", "shipped policy", "its episode reward", "best baseline's"),
                    headline_rows(),
                ),
            ]
        )
    parts = []
    for task in result_tasks():
        data = json.loads((RESULTS_DIR / f"{task}.json").read_text())
        parts += [
            f"## `{task}`",
            "",
            results_table(task),
            "",
            f"`{data['meta']['command']}` (`docs/results/{task}.json`; per episode: "
            f"`docs/results/{task}.episodes.csv`)",
            "",
        ]
    return "\n".join(parts).rstrip()


def robust_block() -> str:
    """Per robust-transport task with results: how many episodes each policy keeps whole,
    its reward, cost and tracking, the shipped policy and the privileged oracle's row
    marked (the oracle's not ranked)."""
    from rcdpr_agents.oracle import ORACLE

    parts = []
    for task in ROBUST_TASKS:
        shipped = {Path(p).name for p in ROBUST_SHIPPED.get(task, ())}
        path = results_path(task)
        if not path.is_file():
            continue
        data = json.loads(path.read_text())
        rows = []
        for name, stats in data["policies"].items():
            whole = stats["terminations"].get("time_limit", 0)
            ends = ", ".join(
                f"{k}: {v}" for k, v in sorted(stats["terminations"].items()) if k != "time_limit"
            )
            rows.append(
                (
                    f"*`{name}`* (privileged)"
                    if name == ORACLE
                    else f"`{name}`" + (" (shipped)" if name in shipped else ""),
                    f"{whole}/{stats['episodes']}",
                    _cell(stats, "episode_reward", 1.0, "{:.1f}", True),
                    _cell(stats, "tension_balance_cost", 1.0, "{:.3f}", True),
                    _cell(stats, "payload_pos_err", 1e3, "{:.2f}", False),
                    ends or "none",
                )
            )
        header = ("policy", "whole episodes", "episode reward", "tension-balance cost")
        parts += [
            f"### `{task}`",
            "",
            markdown_table((*header, "payload pos err (mm)", "early ends"), rows),
            "",
            f"`{data['meta']['command']}` (`docs/results/robust/{task}.json`)",
            "",
        ]
    return "\n".join(parts).rstrip()


# ---------------------------------------------------------------------------- open loop
OPEN_LOOP, REFERENCE = "open-loop", "fixed-frame"
"""The time-only baseline of the open-loop table, and eq. (29), the motion it starts from."""


def results_path(task: str) -> Path:
    """Where a task's committed evaluation lives: the robust-transport seeds' for a robust
    task, the held-out seeds' otherwise."""
    return (ROBUST_DIR if task in ROBUST_TASKS else RESULTS_DIR) / f"{task}.json"


def results_of(task: str) -> tuple[Path, dict[str, Any]]:
    """A task's committed evaluation: the path of its ``episodes.csv`` and the parsed
    ``results.json``."""
    path = results_path(task)
    return path.with_suffix(".episodes.csv"), json.loads(path.read_text())


def episode_rewards(episodes_csv: Path) -> dict[str, dict[int, float]]:
    """Policy -> evaluation seed -> episode reward, from an ``rcdpr-eval`` ``episodes.csv``."""
    rewards: dict[str, dict[int, float]] = {}
    with episodes_csv.open(newline="") as file:
        for row in csv.DictReader(file):
            rewards.setdefault(row["policy"], {})[int(row["seed"])] = float(row["episode_reward"])
    return rewards


def paired_gain(ours: Mapping[int, float], theirs: Mapping[int, float]) -> str:
    """On how many of the seeds both played ``ours`` scored more, and by how much at least
    and at most (negative where it scored less); "equal" where it scored the same on each."""
    seeds = sorted(ours.keys() & theirs.keys())
    if not seeds:
        raise ValueError("the two policies share no evaluation seed")
    gains = [ours[s] - theirs[s] for s in seeds]
    if not any(gains):
        return f"equal on all {len(seeds)}"
    return (
        f"more on {sum(g > 0 for g in gains)} of {len(seeds)} "
        f"(by {min(gains):.1f} to {max(gains):.1f})"
    )


def shipped_policy(task: str) -> str | None:
    """The name of a task's shipped policy (the last of :data:`SHIPPED`, or of
    :data:`ROBUST_SHIPPED` for a robust task), None where none is shipped."""
    shipped = (ROBUST_SHIPPED if task in ROBUST_TASKS else SHIPPED).get(task)
    return Path(shipped[-1]).name if shipped else None


def _reward_and_whole(stats: Mapping[str, Any]) -> str:
    """A table cell: mean episode reward ± its standard deviation, and the whole episodes."""
    whole = stats["terminations"].get("time_limit", 0)
    reward = _cell(stats, "episode_reward", 1.0, "{:.1f}", True)
    return f"{reward}, {whole}/{stats['episodes']} whole"


def open_loop_block() -> str:
    """Per task with results: the open-loop search's final score, then, on the task's committed
    evaluation (held-out or robust-transport seeds), the schedule against eq. (29) and the
    shipped policy (or, where none is, the best other baseline) against the schedule,
    episode by episode."""
    from rcdpr_agents.baselines import baselines_for
    from rcdpr_agents.open_loop import Schedule
    from rcdpr_env.envs.scenes import task_names

    rows, final_seeds = [], set()
    for task in [t for t in task_names() if results_path(t).is_file()]:
        record = Schedule.load(task).search
        final_seeds.add(record["final_seeds"])
        episodes_csv, data = results_of(task)
        policies, rewards = data["policies"], episode_rewards(episodes_csv)
        meta = data["meta"]
        rival = shipped_policy(task)
        if rival:
            label = f"`{rival}`"
        else:
            others = [b for b in baselines_for(task) if b not in (OPEN_LOOP, REFERENCE)]
            rival = max(others, key=lambda b: policies[b]["episode_reward_mean"])
            label = f"none shipped; `{rival}`"
        result = record.get("result")
        rows.append(
            (
                f"`{task}`",
                f"{record['final_mean_reward']:.1f}" + (f" ({result})" if result else ""),
                f"{meta['seed']}–{meta['seed'] + meta['episodes'] - 1}",
                _reward_and_whole(policies[OPEN_LOOP]),
                _reward_and_whole(policies[REFERENCE]),
                paired_gain(rewards[OPEN_LOOP], rewards[REFERENCE]),
                f"{label} {_reward_and_whole(policies[rival])}",
                paired_gain(rewards[rival], rewards[OPEN_LOOP]),
            )
        )
    if len(final_seeds) != 1:
        raise ValueError(f"the searches scored their results on different seeds: {final_seeds}")
    header = (
        "task",
        f"search's final score (seeds {final_seeds.pop()})",
        "evaluation seeds",
        "`open-loop`",
        "eq. (29) (`fixed-frame`)",
        "`open-loop` against eq. (29), per episode",
        "the shipped policy",
        "it against `open-loop`, per episode",
    )
    return "\n".join(
        [
            markdown_table(header, rows),
            "",
            "Episode reward (mean ± standard deviation) and whole episodes, from each task's "
            "committed evaluation (`docs/results/TASK.json`, `docs/results/robust/TASK.json`); "
            "the search's score from its record in `configs/open_loop/TASK.yaml`.",
        ]
    )


# ----------------------------------------------------------------- formation's target margin
def margin_of(run: Mapping[str, Any]) -> float:
    """The target tension margin (N) a committed ``formation`` evaluation ran at."""
    return float(run["meta"]["env_overrides"]["goal"]["target_tension_margin"])


def margin_results() -> list[dict[str, Any]]:
    """The committed ``formation`` evaluations at each target tension margin, ordered by
    their seeds, then the margin."""
    runs = [json.loads(path.read_text()) for path in sorted(MARGIN_DIR.glob("*.json"))]
    if not runs:
        raise SystemExit(f"rcdpr_docs: no formation margin evaluations in {MARGIN_DIR}")
    return sorted(runs, key=lambda run: (run["meta"]["seed"], margin_of(run)))


def formation_margin_block() -> str:
    """Per ``formation`` evaluation in :data:`MARGIN_DIR`: its margin and seeds, and how
    many episodes each policy keeps whole, with its mean episode reward; then the command
    that wrote them (its policies and episode count read from the files)."""
    runs = margin_results()
    policies = list(runs[0]["policies"])
    rows = []
    for run in runs:
        first, count = run["meta"]["seed"], run["meta"]["episodes"]
        cells = []
        for name in policies:
            stats = run["policies"][name]
            whole = stats["terminations"].get("time_limit", 0)
            cells.append(f"{whole}/{stats['episodes']}, {stats['episode_reward_mean']:.1f}")
        rows.append((f"{margin_of(run):g}", f"{first}–{first + count - 1}", *cells))
    header = ("margin (N)", "seeds", *(f"`{name}`: whole, reward" for name in policies))
    shipped = {Path(p).name: p for paths in SHIPPED.values() for p in paths}
    flags = " ".join(f"--policy {shipped.get(name, name)}" for name in policies)
    command = (
        f"`rcdpr-eval --task formation --episodes {runs[0]['meta']['episodes']} --seed S "
        f"{flags} -e goal.target_tension_margin=M` (`docs/results/formation_margin/`)"
    )
    return markdown_table(header, rows) + "\n\n" + command


# ---------------------------------------------------------------------------- blocks
BLOCKS: dict[str, dict[str, Callable[[], str]]] = {
    "README.md": {
        "tasks": lambda: task_table(_scene_file),
        "results": lambda: results_block(headline=True),
    },
    "docs/results.md": {"results": lambda: results_block(headline=False)},
    "docs/learning.md": {
        "robust": robust_block,
        "open_loop": open_loop_block,
        "formation_margin": formation_margin_block,
    },
}
"""File -> block name -> what goes between its markers."""


def _scene_file(task: str) -> str:
    """The module of a task's scene, as a path from the repository's root."""
    from rcdpr_env.envs.scenes import task_spec

    return Path(inspect.getfile(task_spec(task).scene)).relative_to(ROOT).as_posix()


def fill_blocks(text: str, blocks: Mapping[str, Callable[[], str]], name: str) -> str:
    """``text`` with each ``<!-- NAME:start -->`` … ``<!-- NAME:end -->`` block refilled."""
    for block, make in blocks.items():
        start, end = f"<!-- {block}:start -->", f"<!-- {block}:end -->"
        if text.count(start) != 1 or text.count(end) != 1:
            raise ValueError(f"{name} must hold one {start} and one {end}")
        head, rest = text.split(start)
        _, tail = rest.split(end)
        text = f"{head}{start}\n{make()}\n{end}{tail}"
    return text


def stale_blocks() -> list[str]:
    """The files whose blocks differ from what :data:`BLOCKS` makes."""
    return [
        name
        for name, blocks in BLOCKS.items()
        if fill_blocks((ROOT / name).read_text(), blocks, name) != (ROOT / name).read_text()
    ]


def write_blocks() -> None:
    for name, blocks in BLOCKS.items():
        path = ROOT / name
        path.write_text(fill_blocks(path.read_text(), blocks, name))


# ---------------------------------------------------------------------------- Sphinx
def setup(app: Any) -> dict[str, Any]:
    """The Sphinx extension: the generated pages are written when the builder starts."""
    app.connect("builder-inited", lambda app: write_pages(Path(app.srcdir)))
    return {"parallel_read_safe": True, "parallel_write_safe": True}


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="docs/_ext/rcdpr_docs.py", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("blocks", help="refill the generated blocks of README.md and docs/*.md")
    sub.add_parser("pages", help="write the generated pages (as the docs build does)")
    results = sub.add_parser("results", help="run the evaluations behind the results pages")
    results.add_argument("tasks", nargs="*", help="default: every task with results")
    results.add_argument(
        "--robust", action="store_true", help="the robust-transport tasks, with the oracle"
    )
    args = parser.parse_args(argv)
    if args.command == "blocks":
        write_blocks()
    elif args.command == "pages":
        for path in write_pages():
            print(path.relative_to(ROOT))
    else:
        run_results(args.tasks or (ROBUST_TASKS if args.robust else list(SHIPPED)), args.robust)
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    raise SystemExit(main())
